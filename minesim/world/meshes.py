"""Swept roadway geometry as plain numpy arrays (no mujoco): wall/roof and floor meshes,
floor collision strips and the sign plate mesh.

Walls and roof are one open mesh per chunk: the cross-section outline swept along the
centerline, faces wound so their normals point into the roadway (MuJoCo shades the
counter-clockwise side), with texture coordinates ``u = s / tile`` along the route and
``v = perimeter / tile`` up the wall, so a small wall texture tiles seamlessly from chunk to
chunk. Each mesh is expressed relative to an ``origin_m`` rounded to whole metres: MJCF
stores numbers with 6 significant digits, so map-frame coordinates of a kilometre-long
route would lose centimetres, while chunk-local ones keep a tenth of a millimetre.

Meshes are VISUAL ONLY: MuJoCo collides a mesh as its convex hull, which for a tunnel
would fill the roadway. The collision surface is the floor strips (boxes).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from minesim.angles import wrap_angle
from minesim.roadway.centerline import Centerline
from minesim.roadway.cross_section import CrossSection
from minesim.world.layout import FrictionPatch

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int32]

# Vertex density. The classic renderer lights per vertex, so a roadway lamp's pool of
# light needs vertices about a metre apart to show at all.
STATION_STEP_M = 1.0  # largest spacing of cross-sections along s [m]
STATION_TURN_RAD = math.radians(2.0)  # largest heading change between cross-sections
PROFILE_EDGE_M = 0.5  # largest edge of the outline polygon [m]
FLOOR_EDGE_M = 0.625  # largest lateral edge of the visual floor [m]

WALL_TILE_M = 2.0  # the wall texture covers WALL_TILE_M along s and up the wall [m]
FLOOR_TILE_M = 2.0  # the floor texture covers FLOOR_TILE_M square [m]

STRIP_TURN_RAD = math.radians(5.0)  # largest heading change along one floor collision box
STRIP_MARGIN_M = 1.0  # collision floor extends this far beyond each wall [m]
STRIP_THICKNESS_M = 0.5  # collision boxes: top face at z = 0 [m]
STRIP_OVERLAP_M = 0.01  # consecutive boxes overlap by this much, so no seam opens [m]
STRIP_END_EXTENSION_M = 10.0  # collision floor beyond the route's start and end [m]


@dataclass(frozen=True, slots=True, eq=False)
class SweptMesh:
    """A triangle mesh in a local frame translated (not rotated) to ``origin_m``.

    ``faces`` index ``vertices_m`` counter-clockwise seen from the front (lit) side;
    ``texcoords`` are per vertex, (u, v) with v = 0 at the texture image's top row.
    """

    vertices_m: FloatArray  # (n, 3) relative to origin_m [m]
    faces: IntArray  # (m, 3)
    texcoords: FloatArray  # (n, 2)
    origin_m: tuple[float, float, float]  # map frame [m], whole metres

    def world_vertices_m(self) -> FloatArray:
        return self.vertices_m + np.asarray(self.origin_m)


@dataclass(frozen=True, slots=True)
class FloorStrip:
    """One collision box of the floor: top face at z = 0, long axis along the route."""

    s_start_m: float
    s_end_m: float
    center_xy_m: tuple[float, float]  # box centre in the map frame (z = -thickness/2) [m]
    yaw_rad: float  # direction of the box's long (x) axis
    half_length_m: float
    half_width_m: float
    friction: float  # sliding friction of this stretch of floor [-]


def _cumulative_turn(centerline: Centerline) -> FloatArray:
    """Total absolute heading change from the start, at each centerline sample [rad]."""
    return np.concatenate([[0.0], np.cumsum(np.abs(np.diff(centerline.heading_rad)))])


def station_arclengths(
    centerline: Centerline,
    s_start_m: float,
    s_end_m: float,
    max_step_m: float = STATION_STEP_M,
    max_turn_rad: float = STATION_TURN_RAD,
) -> FloatArray:
    """Equally spaced arc lengths from ``s_start_m`` to ``s_end_m`` (both included), close
    enough that neither the step nor the heading change between two exceeds its limit."""
    if not s_end_m > s_start_m:
        raise ValueError(f"need s_end > s_start, got [{s_start_m}, {s_end_m}]")
    turn = _cumulative_turn(centerline)
    chunk_turn = float(np.interp(s_end_m, centerline.s_m, turn)) - float(
        np.interp(s_start_m, centerline.s_m, turn)
    )
    n = max(1, math.ceil((s_end_m - s_start_m) / max_step_m), math.ceil(chunk_turn / max_turn_rad))
    return np.linspace(s_start_m, s_end_m, n + 1)


def profile_points(
    cross_section: CrossSection, max_edge_m: float = PROFILE_EDGE_M
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The wall outline (right floor corner, over the roof, to the left floor corner)
    subdivided into edges no longer than ``max_edge_m``: (lateral, z, perimeter) [m]."""
    outline = cross_section.outline()
    points = [outline[0]]
    for a, b in itertools.pairwise(outline):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / max_edge_m))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        points.extend(a + t * (b - a))
    p = np.asarray(points)
    perimeter = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return p[:, 0], p[:, 1], perimeter


def _origin(centerline: Centerline, s_m: float) -> tuple[float, float, float]:
    pose = centerline.at(s_m)
    return (float(round(pose.x_m)), float(round(pose.y_m)), 0.0)


def _grid_faces(n_rows: int, n_cols: int, flip: bool) -> IntArray:
    """Two triangles per cell of a (rows x cols) vertex grid, index = row * n_cols + col.

    Unflipped, a triangle runs (row, col) -> (row + 1, col) -> (row, col + 1): its normal is
    d(row) x d(col).
    """
    r, c = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols - 1), indexing="ij")
    a = (r * n_cols + c).ravel()
    b = a + n_cols  # next row
    d = a + 1  # next column
    e = b + 1
    if flip:
        tris = np.concatenate([np.stack([a, d, b], 1), np.stack([b, d, e], 1)])
    else:
        tris = np.concatenate([np.stack([a, b, d], 1), np.stack([b, e, d], 1)])
    return tris.astype(np.int32)


def _tile_origin(s_m: float, tile_m: float) -> float:
    """Largest whole number of tiles at or before ``s_m``: keeps u small but seamless."""
    return math.floor(s_m / tile_m) * tile_m


def wall_mesh(
    centerline: Centerline,
    cross_section: CrossSection,
    s_start_m: float,
    s_end_m: float,
    tile_m: float = WALL_TILE_M,
) -> SweptMesh:
    """Walls and roof of one chunk, normals pointing into the roadway."""
    s = station_arclengths(centerline, s_start_m, s_end_m)
    lateral, z, perimeter = profile_points(cross_section)
    x, y, h, _ = centerline.sample(s)
    origin = _origin(centerline, s_start_m)
    # Left normal of the centerline at each station: (-sin h, cos h).
    nx, ny = -np.sin(h), np.cos(h)
    vx = (x - origin[0])[:, None] + lateral[None, :] * nx[:, None]
    vy = (y - origin[1])[:, None] + lateral[None, :] * ny[:, None]
    vz = np.broadcast_to(z[None, :], vx.shape)
    vertices = np.stack([vx, vy, vz], axis=-1).reshape(-1, 3)
    u = (s - _tile_origin(s_start_m, tile_m)) / tile_m
    v = perimeter / tile_m
    uv = np.stack(np.broadcast_arrays(u[:, None], v[None, :]), axis=-1).reshape(-1, 2)
    # Rows run along s (tangent T), columns up the outline (from the right wall over the
    # roof). T x d(outline) points out of the roadway, so the winding is flipped.
    faces = _grid_faces(s.size, lateral.size, flip=True)
    return SweptMesh(vertices, faces, uv, origin)


def floor_mesh(
    centerline: Centerline,
    width_m: float,
    s_start_m: float,
    s_end_m: float,
    tile_m: float = FLOOR_TILE_M,
) -> SweptMesh:
    """The visible floor between the walls (z = 0), normals up. It does not collide."""
    s = station_arclengths(centerline, s_start_m, s_end_m)
    n_lat = max(1, math.ceil(width_m / FLOOR_EDGE_M))
    lateral = np.linspace(-width_m / 2, width_m / 2, n_lat + 1)
    x, y, h, _ = centerline.sample(s)
    origin = _origin(centerline, s_start_m)
    nx, ny = -np.sin(h), np.cos(h)
    vx = (x - origin[0])[:, None] + lateral[None, :] * nx[:, None]
    vy = (y - origin[1])[:, None] + lateral[None, :] * ny[:, None]
    vertices = np.stack([vx, vy, np.zeros_like(vx)], axis=-1).reshape(-1, 3)
    u = (s - _tile_origin(s_start_m, tile_m)) / tile_m
    v = (lateral + width_m / 2) / tile_m
    uv = np.stack(np.broadcast_arrays(u[:, None], v[None, :]), axis=-1).reshape(-1, 2)
    # T x (left normal) = up: the unflipped winding.
    faces = _grid_faces(s.size, lateral.size, flip=False)
    return SweptMesh(vertices, faces, uv, origin)


def floor_pieces(
    wall_chunks: tuple[tuple[float, float], ...],
    patches: tuple[FrictionPatch, ...],
    floor_friction: float,
) -> tuple[tuple[float, float, float], ...]:
    """Split the chunks at friction patch ends: (s_start_m, s_end_m, friction) pieces."""
    pieces = []
    for a, b in wall_chunks:
        cuts = {a, b}
        for patch in patches:
            cuts.update(c for c in (patch.s_start_m, patch.s_end_m) if a < c < b)
        edges = sorted(cuts)
        for s0, s1 in itertools.pairwise(edges):
            mid = 0.5 * (s0 + s1)
            mu = next(
                (p.friction for p in patches if p.s_start_m <= mid < p.s_end_m), floor_friction
            )
            pieces.append((s0, s1, mu))
    return tuple(pieces)


def floor_strips(
    centerline: Centerline,
    width_m: float,
    pieces: tuple[tuple[float, float, float], ...],
    margin_m: float = STRIP_MARGIN_M,
    max_turn_rad: float = STRIP_TURN_RAD,
) -> tuple[FloorStrip, ...]:
    """Collision boxes that cover the floor ``margin_m`` beyond each wall, without gaps.

    Each piece is cut so that no box spans more than ``max_turn_rad`` of heading; a box
    lies along the chord of its stretch and is lengthened at each end by
    ``half_width * tan(kink / 2)`` (kink: the angle to the neighbouring box), which closes
    the wedge that would open on the outside of a bend, and widened by the centerline's
    largest distance from its chord. Boxes of different friction meet only at piece ends,
    so friction changes where the configuration says (to within that lengthening).
    """
    turn = _cumulative_turn(centerline)
    half_width = width_m / 2 + margin_m
    spans: list[tuple[float, float, float]] = []
    for s0, s1, mu in pieces:
        t0, t1 = np.interp([s0, s1], centerline.s_m, turn)
        n = max(1, math.ceil((t1 - t0) / max_turn_rad - 1e-9))
        # Cut at equal increments of turned angle (a tiny s term keeps the map invertible).
        key = turn + 1e-9 * centerline.s_m
        k0, k1 = np.interp([s0, s1], centerline.s_m, key)
        cuts = np.interp(np.linspace(k0, k1, n + 1), key, centerline.s_m)
        cuts[0], cuts[-1] = s0, s1
        spans.extend((float(a), float(b), mu) for a, b in itertools.pairwise(cuts))
    ends = np.array([[a, b] for a, b, _ in spans])
    x, y, _, _ = centerline.sample(ends.ravel())
    p = np.column_stack([x, y]).reshape(-1, 2, 2)
    chord = p[:, 1] - p[:, 0]
    yaw = np.arctan2(chord[:, 1], chord[:, 0])
    length = np.linalg.norm(chord, axis=1)
    direction = chord / np.maximum(length, 1e-12)[:, None]
    # Widen each box by how far the centerline strays from its chord (the sagitta of an
    # arc, or more where a strip holds both the end of a bend and a straight).
    widths = np.empty(len(spans))
    for i, (a, b, _) in enumerate(spans):
        inside = (centerline.s_m > a) & (centerline.s_m < b)
        rel = centerline.xy_m[inside] - p[i, 0]
        stray = np.abs(rel[:, 0] * direction[i, 1] - rel[:, 1] * direction[i, 0])
        widths[i] = half_width + (float(stray.max()) if stray.size else 0.0)
    kink = np.abs(wrap_angle(np.diff(yaw)))
    grow_start = widths * np.tan(np.concatenate([[0.0], kink]) / 2) + STRIP_OVERLAP_M
    grow_end = widths * np.tan(np.concatenate([kink, [0.0]]) / 2) + STRIP_OVERLAP_M
    # The floor runs on past both ends of the route, so a vehicle whose rear axle starts at
    # s = 0 (or that overruns the end) keeps all its wheels on it.
    grow_start[0] += STRIP_END_EXTENSION_M
    grow_end[-1] += STRIP_END_EXTENSION_M
    center = 0.5 * (p[:, 0] + p[:, 1]) + direction * (0.5 * (grow_end - grow_start))[:, None]
    half_length = 0.5 * (length + grow_start + grow_end)
    return tuple(
        FloorStrip(a, b, (float(c[0]), float(c[1])), float(w), float(hl), float(hw), mu)
        for (a, b, mu), c, w, hl, hw in zip(spans, center, yaw, half_length, widths, strict=True)
    )


def plate_mesh(
    width_m: float, height_m: float, thickness_m: float, border_uv: tuple[float, float]
) -> tuple[FloatArray, IntArray, FloatArray]:
    """A sign plate as a closed box mesh (vertices, faces, texcoords), 4 vertices per face.

    Local frame: x to the right and y up as seen by someone in the roadway facing the
    plate, z along the plate normal (into the roadway). The front face lies at z = 0 and
    carries the whole texture: image column 0 at the left edge, row 0 at the top edge.
    The back and edges take the single texel ``border_uv`` (the plate's border colour).
    """
    w, hh, t = width_m / 2, height_m / 2, thickness_m
    # Each face: 4 corners counter-clockwise seen from outside the box.
    quads = [
        [(-w, -hh, 0), (w, -hh, 0), (w, hh, 0), (-w, hh, 0)],  # front (+z)
        [(w, -hh, -t), (-w, -hh, -t), (-w, hh, -t), (w, hh, -t)],  # back (-z)
        [(w, -hh, 0), (w, -hh, -t), (w, hh, -t), (w, hh, 0)],  # right (+x)
        [(-w, -hh, -t), (-w, -hh, 0), (-w, hh, 0), (-w, hh, -t)],  # left (-x)
        [(-w, hh, 0), (w, hh, 0), (w, hh, -t), (-w, hh, -t)],  # top (+y)
        [(-w, -hh, -t), (w, -hh, -t), (w, -hh, 0), (-w, -hh, 0)],  # bottom (-y)
    ]
    vertices = np.array(quads, dtype=float).reshape(-1, 3)
    front_uv = [(0.0, 1.0), (1.0, 1.0), (1.0, 0.0), (0.0, 0.0)]
    uv = np.array(front_uv + [border_uv] * 20, dtype=float)
    base = np.arange(6, dtype=np.int32)[:, None] * 4
    first, second = np.array([0, 1, 2]), np.array([0, 2, 3])
    faces = np.concatenate([base + first, base + second]).astype(np.int32)
    return vertices, faces, uv
