"""Compose a centerline from straights, arcs and clothoid transitions; named maneuvers.

Every route built here is a chain of :class:`Piece` s, stretches whose curvature is
linear in arc length (a clothoid; constant curvature is an arc, zero a straight). Heading
is then quadratic in s within a piece, continuous across pieces, and curvature is
continuous and piecewise linear wherever transitions are used.

Positions are the integrals x = ∫cos(heading) ds, y = ∫sin(heading) ds, taken by
Gauss–Legendre quadrature on sub-intervals of at most 1 m that never straddle a piece
boundary: the integrand is then smooth and varies by at most 0.25 rad per interval, so
every interval is exact to rounding and end points are right to far below a millimetre
over kilometres (the tests check closed forms: circles close, arcs end where geometry
says, clothoids match the Fresnel integrals).

Pure numpy/scipy: no file I/O. Segments come from :mod:`minesim.scenario`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from minesim.angles import wrap_angle
from minesim.errors import GeometryError
from minesim.roadway.centerline import Centerline, Maneuver, Route
from minesim.scenario import (
    ArcSegment,
    DoubleCurveSegment,
    HeadToSegment,
    LaneChangeSegment,
    ReverseCurveSegment,
    RightAngleTurnSegment,
    SegmentedTurnSegment,
    StraightSegment,
)

FloatArray = NDArray[np.float64]

AnySegment = (
    StraightSegment
    | ArcSegment
    | RightAngleTurnSegment
    | SegmentedTurnSegment
    | LaneChangeSegment
    | DoubleCurveSegment
    | ReverseCurveSegment
    | HeadToSegment
)

# Quadrature: 6-point Gauss-Legendre on intervals of at most _MAX_STEP_M. With curvature
# below 1/R_min (< 0.3 1/m) the phase varies < 0.3 rad per interval; the rule's error
# term (~phase^12 / 1e9) is far below double rounding.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(6)
_MAX_STEP_M = 1.0
# Relative slack when comparing curvature with its limit (rounding only).
_CURVATURE_SLACK = 1e-9


class SegmentInfeasibleError(GeometryError):
    """A segment cannot be built within the limits; names the segment's field."""

    def __init__(self, index: int, field: str, problem: str) -> None:
        self.index = index
        self.field = field
        self.problem = problem
        super().__init__(f"segments[{index}].{field}: {problem}")


@dataclass(frozen=True, slots=True)
class Piece:
    """A stretch of ``length_m`` whose curvature goes linearly from start to end value."""

    length_m: float
    curvature_start_1_m: float
    curvature_end_1_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0):
            raise GeometryError(f"piece length must be positive and finite, got {self.length_m}")

    @property
    def max_abs_curvature_1_m(self) -> float:
        return max(abs(self.curvature_start_1_m), abs(self.curvature_end_1_m))


@dataclass(frozen=True, slots=True)
class Pose2:
    """A planar pose on the centerline: position (m) and heading (rad, unwrapped)."""

    x_m: float
    y_m: float
    heading_rad: float


# --------------------------------------------------------------------------- integration


def _piece_tables(pieces: Sequence[Piece], start_heading_rad: float) -> tuple[FloatArray, ...]:
    lengths = np.array([p.length_m for p in pieces])
    k0 = np.array([p.curvature_start_1_m for p in pieces])
    k1 = np.array([p.curvature_end_1_m for p in pieces])
    sharpness = (k1 - k0) / lengths  # dκ/ds of each clothoid
    s_start = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    dh = 0.5 * (k0 + k1) * lengths
    h_start = start_heading_rad + np.concatenate([[0.0], np.cumsum(dh)[:-1]])
    return s_start, lengths, k0, sharpness, h_start


def integrate_pieces(
    pieces: Sequence[Piece], start: Pose2, s_eval_m: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(x, y, heading, curvature) at arc lengths ``s_eval_m`` (within [0, total length]).

    heading(s) = h_j + κ0_j t + c_j t²/2 on piece j (t = s − s_j); positions by
    Gauss–Legendre on a grid that contains every evaluation point and piece boundary.
    """
    if not pieces:
        raise GeometryError("cannot integrate an empty list of pieces")
    s_start, lengths, k0, sharp, h_start = _piece_tables(pieces, start.heading_rad)
    total = float(s_start[-1] + lengths[-1])
    s_eval = np.asarray(s_eval_m, dtype=float)
    if s_eval.size and (s_eval.min() < -1e-9 or s_eval.max() > total + 1e-9):
        raise GeometryError(f"evaluation arc lengths outside [0, {total}] m")
    s_eval = np.clip(s_eval, 0.0, total)
    n_fill = max(math.ceil(total / _MAX_STEP_M), 1)
    grid = np.unique(
        np.concatenate([s_eval, s_start, [total], np.linspace(0.0, total, n_fill + 1)])
    )

    def piece_of(s: FloatArray) -> NDArray[np.intp]:
        return np.clip(np.searchsorted(s_start, s, side="right") - 1, 0, len(pieces) - 1)

    def heading_at(s: FloatArray, j: NDArray[np.intp]) -> FloatArray:
        t = s - s_start[j]
        return h_start[j] + k0[j] * t + 0.5 * sharp[j] * t * t

    a, b = grid[:-1], grid[1:]
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    j_mid = piece_of(mid)  # each interval lies inside one piece: boundaries are grid points
    nodes = mid[:, None] + half[:, None] * _GL_NODES[None, :]
    phase = heading_at(nodes, j_mid[:, None])
    dx = half * (np.cos(phase) @ _GL_WEIGHTS)
    dy = half * (np.sin(phase) @ _GL_WEIGHTS)
    x_grid = start.x_m + np.concatenate([[0.0], np.cumsum(dx)])
    y_grid = start.y_m + np.concatenate([[0.0], np.cumsum(dy)])

    idx = np.searchsorted(grid, s_eval)
    j_eval = piece_of(s_eval)
    heading = heading_at(s_eval, j_eval)
    curvature = k0[j_eval] + sharp[j_eval] * (s_eval - s_start[j_eval])
    return x_grid[idx], y_grid[idx], heading, curvature


def total_length_m(pieces: Sequence[Piece]) -> float:
    return float(sum(p.length_m for p in pieces))


def end_pose(pieces: Sequence[Piece], start: Pose2) -> Pose2:
    """Pose after driving ``pieces`` from ``start`` (``start`` itself if there are none)."""
    if not pieces:
        return start
    x, y, h, _ = integrate_pieces(pieces, start, np.array([total_length_m(pieces)]))
    return Pose2(float(x[0]), float(y[0]), float(h[0]))


# --------------------------------------------------------------------------- primitives


def straight_pieces(length_m: float) -> list[Piece]:
    return [Piece(length_m, 0.0, 0.0)] if length_m > 0 else []


def turn_pieces(angle_rad: float, radius_m: float, transition_m: float) -> list[Piece]:
    """A turn by ``angle_rad`` (positive = left): clothoid in, arc of ``radius_m``, clothoid out.

    The total heading change is exactly ``angle_rad``, transitions included. Each full
    transition turns L/(2R); when the angle is smaller than the two together (L/R), the
    transitions keep their length and peak below 1/R instead, with no arc between.
    """
    if radius_m <= 0:
        raise GeometryError(f"turn radius must be positive, got {radius_m}")
    magnitude = abs(angle_rad)
    if magnitude == 0.0:
        return []
    sign = math.copysign(1.0, angle_rad)
    kappa = sign / radius_m
    if transition_m <= 0:
        return [Piece(magnitude * radius_m, kappa, kappa)]
    transitions_turn = transition_m / radius_m
    if magnitude <= transitions_turn:
        peak = sign * magnitude / transition_m
        return [Piece(transition_m, 0.0, peak), Piece(transition_m, peak, 0.0)]
    arc_length = (magnitude - transitions_turn) * radius_m
    pieces = [Piece(transition_m, 0.0, kappa)]
    if arc_length > 1e-12:
        pieces.append(Piece(arc_length, kappa, kappa))
    pieces.append(Piece(transition_m, kappa, 0.0))
    return pieces


def _lane_change_shape(peak_1_m: float, length_m: float) -> list[Piece]:
    # Curvature 0 → +peak → 0 → −peak → 0, four clothoids of length/4: two equal and
    # opposite heading swings, so the heading ends where it began.
    quarter = length_m / 4.0
    return [
        Piece(quarter, 0.0, peak_1_m),
        Piece(quarter, peak_1_m, 0.0),
        Piece(quarter, 0.0, -peak_1_m),
        Piece(quarter, -peak_1_m, 0.0),
    ]


def _lane_change_offset(peak_1_m: float, length_m: float) -> float:
    """Lateral displacement (left positive) of the lane change, starting at heading 0."""
    return end_pose(_lane_change_shape(peak_1_m, length_m), Pose2(0.0, 0.0, 0.0)).y_m


def lane_change_pieces(offset_m: float, length_m: float, max_curvature_1_m: float) -> list[Piece]:
    """A lateral shift by ``offset_m`` (left positive) over ``length_m`` of arc length.

    Heading ends equal to the start heading; the peak curvature is solved for so that the
    shift is exact. Raises GeometryError when the shift needs more than
    ``max_curvature_1_m`` (the message gives the shortest feasible length).
    """
    if offset_m == 0.0:
        return straight_pieces(length_m)
    target = abs(offset_m)
    # The heading swing peaks at peak·length/4; keep it below 80° so the shape stays a
    # lateral shift and the offset is monotonic in the peak curvature.
    peak_cap = min(max_curvature_1_m, math.radians(80.0) / (length_m / 4.0))
    reachable = _lane_change_offset(peak_cap, length_m)
    if reachable < target:
        shortest = _shortest_lane_change(target, max_curvature_1_m, length_m)
        raise GeometryError(
            f"a lateral shift of {offset_m:g} m over {length_m:g} m needs curvature above"
            f" 1/{1.0 / max_curvature_1_m:.2f} m (the most allowed); make it at least"
            f" {shortest:.1f} m long"
        )
    peak = brentq(
        lambda k: _lane_change_offset(k, length_m) - target, 0.0, peak_cap, xtol=1e-15, rtol=1e-14
    )
    return _lane_change_shape(math.copysign(peak, offset_m), length_m)


def _shortest_lane_change(offset_m: float, max_curvature_1_m: float, too_short_m: float) -> float:
    def shortfall(length: float) -> float:
        cap = min(max_curvature_1_m, math.radians(80.0) / (length / 4.0))
        return _lane_change_offset(cap, length) - offset_m

    hi = max(too_short_m, 1.0)
    while shortfall(hi) < 0:
        hi *= 2.0
    return float(brentq(shortfall, too_short_m, hi, xtol=1e-3))


def head_to_pieces(
    start: Pose2, target_xy_m: tuple[float, float], radius_m: float, transition_m: float
) -> list[Piece]:
    """Turn (radius, transitions) until facing ``target_xy_m``, then straight to it.

    Solves for the turn angle Δ with bearing(target − end of turn(Δ)) = heading + Δ. Raises
    GeometryError when no such turn exists (the target lies inside the turning circle).
    """
    tx, ty = target_xy_m
    bearing_error = wrap_angle(math.atan2(ty - start.y_m, tx - start.x_m) - start.heading_rad)
    if math.hypot(tx - start.x_m, ty - start.y_m) < 1e-9:
        raise GeometryError("the target is the current position")

    def miss(delta: float) -> float:
        # Bearing to the target from the end of the turn, minus the heading there.
        end = end_pose(turn_pieces(delta, radius_m, transition_m), start)
        return wrap_angle(math.atan2(ty - end.y_m, tx - end.x_m) - end.heading_rad)

    if abs(bearing_error) < 1e-12:
        delta = 0.0
    else:
        side = math.copysign(1.0, bearing_error)
        # Scan the turn angle in 2° steps for the first continuous sign change of the miss
        # angle (a jump of ~2π is the target passing behind, not a solution).
        delta = None
        d0, m0 = 0.0, bearing_error
        for d1 in side * np.radians(np.arange(2.0, 358.0, 2.0)):
            m1 = miss(float(d1))
            if m1 == 0.0:
                delta = float(d1)
                break
            if m0 * m1 < 0 and abs(m1 - m0) < math.pi / 2:
                delta = float(brentq(miss, d0, float(d1), xtol=1e-14, rtol=1e-14))
                break
            d0, m0 = float(d1), m1
        if delta is None:
            raise GeometryError(
                f"cannot turn towards ({tx:g}, {ty:g}) with radius {radius_m:g} m and"
                f" transitions of {transition_m:g} m: it lies inside the turning circle;"
                " move the target further away or use a smaller radius"
            )
    turn = turn_pieces(delta, radius_m, transition_m)
    end = end_pose(turn, start)
    return turn + straight_pieces(math.hypot(tx - end.x_m, ty - end.y_m))


# --------------------------------------------------------------------------- segments


def _side(direction: str) -> float:
    return 1.0 if direction == "left" else -1.0


def _check_radius(index: int, field: str, radius_m: float, min_radius_m: float) -> None:
    if radius_m < min_radius_m * (1.0 - _CURVATURE_SLACK):
        raise SegmentInfeasibleError(
            index,
            field,
            f"radius {radius_m:g} m is below the vehicle's minimum turning radius"
            f" {min_radius_m:.2f} m",
        )


def segment_pieces(
    index: int,
    segment: AnySegment,
    pose: Pose2,
    min_radius_m: float,
    derived_max_curvature_1_m: float,
) -> list[Piece]:
    """The pieces of one scenario segment, driven from ``pose``.

    Explicit radii must be at least ``min_radius_m``; curvature the user did not state
    (the lane change's) stays below ``derived_max_curvature_1_m``.
    """
    seg = segment
    if isinstance(seg, StraightSegment):
        return straight_pieces(seg.length_m)
    _check_radius(index, "radius_m", getattr(seg, "radius_m", math.inf), min_radius_m)
    if isinstance(seg, ArcSegment):
        return turn_pieces(math.radians(seg.angle_deg), seg.radius_m, seg.transition_m)
    if isinstance(seg, RightAngleTurnSegment):
        angle = _side(seg.direction) * math.radians(seg.angle_deg)
        return turn_pieces(angle, seg.radius_m, seg.transition_m)
    if isinstance(seg, SegmentedTurnSegment):
        step = _side(seg.direction) * math.radians(seg.total_angle_deg) / seg.steps
        pieces: list[Piece] = []
        for i in range(seg.steps):
            if i:
                pieces += straight_pieces(seg.straight_m)
            pieces += turn_pieces(step, seg.radius_m, seg.transition_m)
        return pieces
    if isinstance(seg, LaneChangeSegment):
        try:
            return lane_change_pieces(seg.offset_m, seg.length_m, derived_max_curvature_1_m)
        except GeometryError as err:
            raise SegmentInfeasibleError(index, "length_m", str(err)) from None
    if isinstance(seg, DoubleCurveSegment | ReverseCurveSegment):
        first = seg.direction if isinstance(seg, DoubleCurveSegment) else seg.first_direction
        second_sign = 1.0 if isinstance(seg, DoubleCurveSegment) else -1.0
        a1 = _side(first) * math.radians(seg.angle1_deg)
        a2 = second_sign * _side(first) * math.radians(seg.angle2_deg)
        return (
            turn_pieces(a1, seg.radius_m, seg.transition_m)
            + straight_pieces(seg.straight_m)
            + turn_pieces(a2, seg.radius_m, seg.transition_m)
        )
    if isinstance(seg, HeadToSegment):
        try:
            return head_to_pieces(pose, seg.target, seg.radius_m, seg.transition_m)
        except GeometryError as err:
            raise SegmentInfeasibleError(index, "target", str(err)) from None
    raise GeometryError(f"segment type {type(seg).__name__} is not supported")


def _default_label(segment: AnySegment) -> str:
    seg = segment
    if isinstance(seg, StraightSegment):
        return f"straight {seg.length_m:g} m"
    if isinstance(seg, ArcSegment):
        side = "left" if seg.angle_deg >= 0 else "right"
        return f"arc {side} {abs(seg.angle_deg):g} deg R{seg.radius_m:g}"
    if isinstance(seg, RightAngleTurnSegment):
        return f"right-angle {seg.direction} turn {seg.angle_deg:g} deg"
    if isinstance(seg, SegmentedTurnSegment):
        return f"segmented {seg.direction} turn {seg.total_angle_deg:g} deg in {seg.steps} steps"
    if isinstance(seg, LaneChangeSegment):
        side = "left" if seg.offset_m >= 0 else "right"
        return f"lane change {abs(seg.offset_m):g} m {side}"
    if isinstance(seg, DoubleCurveSegment):
        return f"double {seg.direction} curve {seg.angle1_deg:g}+{seg.angle2_deg:g} deg"
    if isinstance(seg, ReverseCurveSegment):
        return (
            f"reverse curve {seg.first_direction} first {seg.angle1_deg:g}/{seg.angle2_deg:g} deg"
        )
    if isinstance(seg, HeadToSegment):
        return f"head to ({seg.target[0]:g}, {seg.target[1]:g})"
    return type(seg).__name__


def uniform_arc_lengths(length_m: float, spacing_m: float) -> FloatArray:
    """0 … length in equal steps of at most ``spacing_m`` (the end point is a sample)."""
    n = max(math.ceil(length_m / spacing_m - 1e-9), 1)
    return np.linspace(0.0, length_m, n + 1)


def compose_route(
    segments: Sequence[AnySegment],
    start_xy_m: tuple[float, float],
    start_heading_rad: float,
    spacing_m: float,
    min_radius_m: float,
    derived_max_curvature_1_m: float,
) -> Route:
    """Chain the segments into one centerline sampled every ``spacing_m`` (or a hair less).

    Each segment becomes one :class:`Maneuver` (kind = segment type, label = its ``label``
    or a description). Raises :class:`SegmentInfeasibleError` naming the segment.
    """
    pose = Pose2(float(start_xy_m[0]), float(start_xy_m[1]), float(start_heading_rad))
    start = pose
    pieces: list[Piece] = []
    spans: list[tuple[str, float, float, str]] = []
    s_here = 0.0
    for i, seg in enumerate(segments):
        seg_pieces = segment_pieces(i, seg, pose, min_radius_m, derived_max_curvature_1_m)
        length = total_length_m(seg_pieces)
        label = getattr(seg, "label", "") or _default_label(seg)
        spans.append((seg.type, s_here, s_here + length, label))
        pieces += seg_pieces
        pose = end_pose(seg_pieces, pose)
        s_here += length
    if not pieces:
        raise GeometryError("the segments describe a route of zero length")
    total = total_length_m(pieces)
    limit = 1.0 / min_radius_m
    worst = max(p.max_abs_curvature_1_m for p in pieces)
    if worst > limit * (1.0 + _CURVATURE_SLACK):  # defensive: every primitive obeys it
        raise GeometryError(f"composed curvature {worst:.4f} 1/m exceeds 1/R_min = {limit:.4f}")
    s = uniform_arc_lengths(total, spacing_m)
    x, y, h, k = integrate_pieces(pieces, start, s)
    maneuvers = tuple(
        Maneuver(kind, float(a), float(min(b, total)), label)
        for kind, a, b, label in spans
        if b > a
    )
    return Route(Centerline(s, x, y, h, k), maneuvers)
