"""Per-frame draws of the sign-image generator: camera views, lighting and props.

Pure numpy; every draw comes from the generator passed in. Views keep the camera inside
the roadway (``wall_margin_m`` from the walls, under the roof): a view that a bearing
within ``max_bearing_deg`` cannot give from inside (far plates on a narrow roadway) widens
its bearing, then shortens its range (see :class:`SignSetParams`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from minesim.signs.model import Sign
from minesim.signs.plate import plate_frame
from minesim.signs.synth.params import SignSetParams
from minesim.signs.synth.world import CameraView, Lighting, Prop, look_rotation
from minesim.signs.texture import SIGN_STYLES
from minesim.world.layout import WorldLayout

FloatArray = NDArray[np.float64]
FrameKind = Literal["target", "pair", "negative"]


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Image size and the pinhole's K (OpenCV)."""

    width_px: int
    height_px: int
    K: FloatArray

    @property
    def f_px(self) -> float:
        return float(self.K[0, 0])


@dataclass(frozen=True, slots=True)
class _Anchor:
    """What a view aims at: a point, the plate normal there and the plate's right."""

    point_m: FloatArray
    normal: FloatArray
    right: FloatArray
    extent_m: float  # half the anchor's width (for border-cut framing) [m]


def sign_anchor(sign: Sign) -> _Anchor:
    right, _, normal = plate_frame(sign.normal)
    return _Anchor(np.asarray(sign.center_m, dtype=float), normal, right, sign.width_m / 2)


def inside_roadway(layout: WorldLayout, eye_m: FloatArray, margin_m: float) -> bool:
    """Whether ``eye_m`` lies in the roadway, ``margin_m`` clear of walls, roof and ends."""
    cl = layout.route.centerline
    s, lateral = cl.project(float(eye_m[0]), float(eye_m[1]))
    if not margin_m <= s <= cl.length_m - margin_m:
        return False
    z = float(eye_m[2])
    cross = layout.cross_section
    if not 0.3 <= z <= cross.height_m - margin_m:
        return False
    return abs(lateral) <= cross.half_width_at(z + 0.2) - margin_m  # arch narrows above


def _roll(rng: np.random.Generator, params: SignSetParams) -> float:
    roll = rng.normal(0.0, params.roll_sigma_deg)
    return math.radians(float(np.clip(roll, -params.max_roll_deg, params.max_roll_deg)))


def _aim(
    eye: FloatArray,
    target: FloatArray,
    u_px: float,
    v_px: float,
    roll_rad: float,
    camera: CameraIntrinsics,
) -> FloatArray:
    """R_world_cam putting ``target`` near pixel (u_px, v_px) (exact without roll)."""
    d = target - eye
    yaw0 = math.atan2(d[1], d[0])
    pitch0 = math.atan2(d[2], math.hypot(d[0], d[1]))
    cx, cy = camera.K[0, 2], camera.K[1, 2]
    # A target right of the centre means the camera looks further left (yaw grows), one
    # below the centre that it looks further up.
    yaw = yaw0 + math.atan((u_px - cx) / camera.f_px)
    pitch = pitch0 + math.atan((v_px - cy) / camera.f_px)
    return look_rotation(yaw, pitch, roll_rad)


def _placement(
    rng: np.random.Generator,
    camera: CameraIntrinsics,
    extent_px: float,
    cut_by_border: bool,
) -> tuple[float, float]:
    """Pixel where the anchor should appear: well inside, or on a border (cut plates)."""
    w, h = camera.width_px, camera.height_px
    if not cut_by_border:
        return float(rng.uniform(0.15, 0.85) * w), float(rng.uniform(0.2, 0.8) * h)
    edge = int(rng.integers(4))
    shift = float(rng.uniform(-0.45, 0.45)) * extent_px
    if edge == 0:
        return shift, float(rng.uniform(0.2, 0.8) * h)
    if edge == 1:
        return w - 1 + shift, float(rng.uniform(0.2, 0.8) * h)
    v_shift = float(rng.uniform(-0.45, 0.45)) * 0.3 * extent_px
    return float(rng.uniform(0.2, 0.8) * w), (v_shift if edge == 2 else h - 1 + v_shift)


def sample_anchor_view(
    layout: WorldLayout,
    anchor: _Anchor,
    rng: np.random.Generator,
    params: SignSetParams,
    camera: CameraIntrinsics,
    range_m: tuple[float, float] | None = None,
    cut_by_border: bool = False,
) -> CameraView | None:
    """A view of ``anchor`` from range and bearing as drawn (module docstring), or None."""
    if range_m is None:
        lo, hi = params.range_m
        near = rng.random() < params.near_range_share
        range_m = (lo, params.near_range_max_m) if near else (params.near_range_max_m, hi)
    r0 = float(rng.uniform(*range_m))
    bearing0 = math.radians(float(rng.uniform(-params.max_bearing_deg, params.max_bearing_deg)))
    height = float(rng.uniform(*params.camera_height_m))
    hard = math.radians(params.bearing_hard_limit_deg)
    eye = None
    r = r0
    while eye is None and r >= 0.7 * params.range_m[0]:
        for sign in (1.0, -1.0):  # the drawn side first, then the other
            direction = math.copysign(1.0, bearing0) * sign
            for bearing in np.arange(abs(bearing0), hard + 1e-9, math.radians(1.0)):
                candidate = _eye_at(anchor, r, direction * float(bearing), height)
                if inside_roadway(layout, candidate, params.wall_margin_m):
                    eye = candidate
                    break
            if eye is not None:
                break
        r *= 0.9
    if eye is None:
        return None
    r_true = float(np.linalg.norm(anchor.point_m - eye))
    extent_px = camera.f_px * anchor.extent_m / max(r_true, 0.1)
    u, v = _placement(rng, camera, extent_px, cut_by_border)
    return CameraView(eye, _aim(eye, anchor.point_m, u, v, _roll(rng, params), camera))


def _eye_at(anchor: _Anchor, range_m: float, bearing_rad: float, height_m: float) -> FloatArray:
    dz = height_m - float(anchor.point_m[2])
    horizontal = math.sqrt(max(range_m * range_m - dz * dz, 0.01))
    n_xy = anchor.normal[:2] / np.linalg.norm(anchor.normal[:2])
    r_xy = anchor.right[:2] / np.linalg.norm(anchor.right[:2])
    xy = anchor.point_m[:2] + horizontal * (math.cos(bearing_rad) * n_xy
                                            + math.sin(bearing_rad) * r_xy)
    return np.array([xy[0], xy[1], height_m])


def project_center(
    view: CameraView, point_m: FloatArray, camera: CameraIntrinsics
) -> tuple[float, float, float]:
    """(u, v, depth) of one world point (u, v NaN behind the camera)."""
    p = view.to_camera(point_m[None, :])[0]
    if p[2] <= 1e-6:
        return (math.nan, math.nan, float(p[2]))
    uvw = camera.K @ p
    return (float(uvw[0] / uvw[2]), float(uvw[1] / uvw[2]), float(p[2]))


def _in_image(view: CameraView, point_m: FloatArray, camera: CameraIntrinsics) -> bool:
    u, v, z = project_center(view, point_m, camera)
    return z > 0.1 and 0.0 <= u <= camera.width_px - 1 and 0.0 <= v <= camera.height_px - 1


def sample_pair_view(
    layout: WorldLayout,
    pair: tuple[Sign, Sign],
    rng: np.random.Generator,
    params: SignSetParams,
    camera: CameraIntrinsics,
) -> CameraView | None:
    """A view with both plates of ``pair`` in the image (best of a few tries)."""
    a, b = (sign_anchor(s) for s in pair)
    mid = 0.5 * (a.point_m + b.point_m)
    half = 0.5 * float(np.linalg.norm(a.point_m - b.point_m)) + max(a.extent_m, b.extent_m)
    n_sum = a.normal + b.normal
    view = None
    for _ in range(8):
        if np.linalg.norm(n_sum) > 1.0:  # same wall: face it
            normal = n_sum / np.linalg.norm(n_sum)
            right, _, normal = plate_frame(normal)
            anchor = _Anchor(mid, normal, right, half)
            view = sample_anchor_view(layout, anchor, rng, params, camera, range_m=(2.5, 15.0))
        else:  # facing walls: look along the roadway at both
            view = _along_roadway_view(layout, mid, rng, params, camera)
        if view is not None and _in_image(view, a.point_m, camera) and _in_image(
            view, b.point_m, camera
        ):
            return view
    return view


def _along_roadway_view(
    layout: WorldLayout,
    target: FloatArray,
    rng: np.random.Generator,
    params: SignSetParams,
    camera: CameraIntrinsics,
) -> CameraView | None:
    cl = layout.route.centerline
    s_target, _ = cl.project(float(target[0]), float(target[1]))
    for _ in range(10):
        s = s_target + float(rng.uniform(4.0, 14.0)) * (1.0 if rng.random() < 0.5 else -1.0)
        if not 1.0 <= s <= cl.length_m - 1.0:
            continue
        lateral = float(rng.uniform(-1.2, 1.2))
        xy = cl.offset_points(np.array([s]), lateral)[0]
        eye = np.array([xy[0], xy[1], float(rng.uniform(*params.camera_height_m))])
        if not inside_roadway(layout, eye, params.wall_margin_m):
            continue
        u = float(rng.uniform(0.4, 0.6) * camera.width_px)
        v = float(rng.uniform(0.4, 0.6) * camera.height_px)
        return CameraView(eye, _aim(eye, target, u, v, _roll(rng, params), camera))
    return None


def sample_negative_view(
    layout: WorldLayout,
    rng: np.random.Generator,
    params: SignSetParams,
    camera: CameraIntrinsics,
    look_m: float = 45.0,
) -> CameraView:
    """A view along the roadway (or at a wall) with no plate centre in the image within
    ``look_m`` (best effort: the last try is kept; the labels say what is in view)."""
    cl = layout.route.centerline
    centres = np.array([s.center_m for s in layout.signs], dtype=float).reshape(-1, 3)
    view = None
    for _ in range(12):
        s = float(rng.uniform(2.0, cl.length_m - 2.0))
        pose = cl.at(s)
        height = float(rng.uniform(*params.camera_height_m))
        half = layout.cross_section.half_width_at(height + 0.2) - params.wall_margin_m
        lateral = float(np.clip(rng.uniform(-1.5, 1.5), -half, half))
        xy = cl.offset_points(np.array([s]), lateral)[0]
        eye = np.array([xy[0], xy[1], height])
        yaw = pose.heading_rad + (math.pi if rng.random() < 0.5 else 0.0)
        if rng.random() < 0.25:  # look at a wall
            yaw += math.copysign(math.pi / 2, rng.random() - 0.5) + rng.normal(0.0, 0.4)
        else:
            yaw += rng.normal(0.0, 0.3)
        pitch = math.radians(float(rng.normal(0.0, 4.0)))
        view = CameraView(eye, look_rotation(yaw, pitch, _roll(rng, params)))
        near = centres[np.linalg.norm(centres - eye, axis=1) < look_m]
        if not any(_in_image(view, c, camera) for c in near):
            return view
    assert view is not None
    return view


def draw_lighting(
    rng: np.random.Generator, params: SignSetParams, n_lamp_lights: int
) -> Lighting:
    """Headlamp power (shared level, small per-lamp spread, dropout) and lamp switches."""
    level = float(rng.uniform(*params.headlamp_power))
    powers = []
    for _ in range(2):
        spread = float(rng.uniform(0.9, 1.1))
        powers.append(0.0 if rng.random() < params.headlamp_dropout else level * spread)
    lamps = tuple(bool(rng.random() >= params.roadway_lamp_dropout) for _ in range(n_lamp_lights))
    return Lighting((powers[0], powers[1]), lamps)


def _quat_with_z_axis(axis: FloatArray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) rotating +z onto ``axis``."""
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return _quat_from_matrix(np.column_stack([x, y, z]))


def _quat_from_matrix(R: FloatArray) -> tuple[float, float, float, float]:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(R).as_quat(scalar_first=True)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


_CABLE_RGB = ((0.05, 0.05, 0.05), (0.15, 0.13, 0.12), (0.55, 0.25, 0.05))
_PIPE_RGB = ((0.45, 0.45, 0.45), (0.4, 0.25, 0.15), (0.75, 0.6, 0.1), (0.15, 0.3, 0.6))
_BOX_RGB = ((1.0, 0.45, 0.05), (0.2, 0.2, 0.22), (0.8, 0.65, 0.1), (0.35, 0.35, 0.3))


def _jitter_rgb(
    rng: np.random.Generator, palette: Sequence[tuple[float, float, float]]
) -> tuple[float, float, float, float]:
    base = np.array(palette[int(rng.integers(len(palette)))])
    rgb = np.clip(base * rng.uniform(0.8, 1.15), 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def draw_occluder(
    rng: np.random.Generator, view: CameraView, sign: Sign
) -> Prop:
    """A cable, pipe or box between the camera and ``sign`` that hides part of it."""
    right, up, normal = plate_frame(sign.normal)
    centre = np.asarray(sign.center_m, dtype=float)
    eye = view.eye_m
    # A point on the plate the occluder should cover, and the sight line to it.
    on_plate = centre + right * float(rng.uniform(-0.5, 0.5)) * sign.width_m
    on_plate = on_plate + up * float(rng.uniform(-0.4, 0.4)) * sign.height_m
    sight = on_plate - eye
    distance = float(np.linalg.norm(sight))
    role = ("cable", "pipe", "box")[int(rng.choice(3, p=[0.4, 0.3, 0.3]))]
    if role == "pipe":
        # Along the wall (long enough to leave the view), 0.15-0.6 m proud of the plate,
        # across its upper or lower part.
        gap = float(rng.uniform(0.15, 0.6))
        radius = float(rng.uniform(0.05, 0.12))
        z_off = float(rng.uniform(-0.7, 0.7)) * sign.height_m
        pos = centre + normal * (gap + radius) + up * z_off
        return Prop("pipe", "cylinder", tuple(pos), _quat_with_z_axis(right),
                    (radius, 15.0, 0.0), _jitter_rgb(rng, _PIPE_RGB))
    t = float(rng.uniform(0.4, 0.9)) if role == "cable" else float(rng.uniform(0.3, 0.8))
    # Keep it at least 0.3 m in front of the plate (and of the camera).
    t = min(t, max(0.05, 1.0 - 0.3 / max(distance, 0.31)))
    pos = eye + t * sight
    if role == "cable":
        # Hanging from the roof to the floor (long enough to run into both), tilted up to
        # 30 deg in the plane square to the sight line.
        ahead = sight / distance
        side = np.cross(ahead, np.array([0.0, 0.0, 1.0]))
        side /= max(np.linalg.norm(side), 1e-9)
        vertical = np.cross(side, ahead)
        tilt = math.radians(float(rng.uniform(-30.0, 30.0)))
        axis = math.cos(tilt) * vertical + math.sin(tilt) * side
        radius = float(rng.uniform(0.012, 0.03))
        return Prop("cable", "capsule", tuple(pos), _quat_with_z_axis(axis),
                    (radius, float(rng.uniform(3.0, 5.0)), 0.0), _jitter_rgb(rng, _CABLE_RGB))
    half = (float(rng.uniform(0.15, 0.3)), float(rng.uniform(0.15, 0.3)),
            float(rng.uniform(0.4, 0.9)))
    yaw = float(rng.uniform(-math.pi, math.pi))
    quat = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    # Offset sideways so it covers only part of the plate.
    ahead = sight / distance
    side = np.cross(ahead, np.array([0.0, 0.0, 1.0]))
    side /= max(np.linalg.norm(side), 1e-9)
    pos = pos + side * float(rng.choice([-1.0, 1.0])) * float(rng.uniform(0.3, 1.0)) * half[0]
    return Prop("box", "box", tuple(pos), quat, half, _jitter_rgb(rng, _BOX_RGB))


def draw_board(
    rng: np.random.Generator,
    layout: WorldLayout,
    s_m: float,
    side: Literal["left", "right"],
) -> Prop | None:
    """A blank, plate-like board on the wall near arc length ``s_m`` (a non-plate that
    looks like one), or None where it would touch a sign."""
    cl = layout.route.centerline
    if not 2.0 <= s_m <= cl.length_m - 2.0:
        return None
    width = float(rng.uniform(0.3, 1.2))
    height = float(rng.uniform(0.2, 0.5))
    z = float(rng.uniform(1.0, 2.3))
    cross = layout.cross_section
    half_width = min(cross.half_width_at(z + height / 2), cross.half_width_at(z - height / 2))
    if half_width <= 1.0:
        return None
    sign_of_side = 1.0 if side == "left" else -1.0
    lateral = sign_of_side * (half_width - 0.05)
    xy = cl.offset_points(np.array([s_m]), lateral)[0]
    pos = np.array([xy[0], xy[1], z])
    for sign in layout.signs:
        if np.linalg.norm(np.asarray(sign.center_m) - pos) < sign.width_m / 2 + width / 2 + 0.3:
            return None
    heading = cl.at(s_m).heading_rad
    # Into the roadway: to the right of the route for a left-wall board, and vice versa.
    inward = np.array([math.sin(heading), -math.cos(heading), 0.0]) * sign_of_side
    # Box axes: x along the wall, y up, z into the roadway (x = y cross z).
    R = np.column_stack([np.cross([0.0, 0.0, 1.0], inward), [0.0, 0.0, 1.0], inward])
    kinds = list(SIGN_STYLES)
    style = SIGN_STYLES[kinds[int(rng.integers(len(kinds)))]]
    if rng.random() < 0.7:
        rgb = np.array(style.background_rgb) / 255.0
    else:
        rgb = rng.uniform(0.2, 0.95, 3)
    rgba = (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)
    return Prop("board", "box", tuple(pos), _quat_from_matrix(R),
                (width / 2, height / 2, 0.01), rgba)
