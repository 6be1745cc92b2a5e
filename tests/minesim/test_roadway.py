"""Route geometry: closed forms, arc length, continuity, curvature bound, maneuver shapes,
fitted and file routes, determinism."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.special import fresnel

from minesim.errors import ScenarioError
from minesim.roadway.build import build_route
from minesim.roadway.compose import (
    Piece,
    Pose2,
    end_pose,
    head_to_pieces,
    integrate_pieces,
    lane_change_pieces,
    turn_pieces,
)
from minesim.roadway.fit import smooth_polyline
from minesim.route_files import RouteFileError, read_trajectory_xy
from minesim.scenario import Scenario, load_scenario, scenario_from_dict

REPO = Path(__file__).parents[2]
SHARED_ROUTES = REPO.parent / "shared" / "data" / "real_routes"
ORIGIN = Pose2(0.0, 0.0, 0.0)
R_MIN_DEFAULT = 3.0 / math.tan(math.radians(35.0))  # default vehicle: 4.28 m


def _scenario(route: dict[str, Any], source: str = "test.yaml", **extra: Any) -> Scenario:
    return scenario_from_dict({"name": "t", "route": route, **extra}, source)


def _segments(*segments: dict[str, Any], heading_deg: float = 0.0) -> Scenario:
    return _scenario(
        {"start": [0.0, 0.0], "start_heading_deg": heading_deg, "segments": list(segments)}
    )


def _heading_change_deg(route, maneuver) -> float:
    """Heading change from the last sample at or before the span to the first at or after
    it (exact when straights or the route's ends bound the span)."""
    c = route.centerline
    i0 = int(np.searchsorted(c.s_m, maneuver.s_start_m + 1e-9, side="right")) - 1
    i1 = int(np.searchsorted(c.s_m, maneuver.s_end_m - 1e-9, side="left"))
    return math.degrees(c.heading_rad[i1] - c.heading_rad[i0])


# --------------------------------------------------------------------------- closed forms


def test_full_circle_closes() -> None:
    end = end_pose(turn_pieces(2 * math.pi, 25.0, 0.0), Pose2(3.0, -2.0, 0.4))
    assert math.hypot(end.x_m - 3.0, end.y_m + 2.0) < 1e-9
    assert end.heading_rad == pytest.approx(0.4 + 2 * math.pi, abs=1e-12)


@pytest.mark.parametrize(("radius_m", "angle_deg"), [(37.0, 73.0), (4.3, -170.0), (900.0, 5.0)])
def test_arc_ends_where_geometry_says(radius_m: float, angle_deg: float) -> None:
    a = math.radians(angle_deg)
    end = end_pose(turn_pieces(a, radius_m, 0.0), ORIGIN)
    side = math.copysign(1.0, a)
    # Centre at (0, side*R); the end lies on that circle at the turned angle.
    assert end.x_m == pytest.approx(radius_m * math.sin(abs(a)), abs=1e-9)
    assert end.y_m == pytest.approx(side * radius_m * (1 - math.cos(a)), abs=1e-9)
    assert end.heading_rad == pytest.approx(a, abs=1e-12)


def test_clothoid_matches_fresnel_integrals() -> None:
    # Curvature 0 -> 1/R over L: heading = s^2 / (2RL); x + iy = a (C + iS)(L/a), a = sqrt(pi R L).
    length, radius = 30.0, 20.0
    end = end_pose([Piece(length, 0.0, 1.0 / radius)], ORIGIN)
    a = math.sqrt(math.pi * radius * length)
    s_fresnel, c_fresnel = fresnel(length / a)
    assert end.x_m == pytest.approx(a * c_fresnel, abs=1e-9)
    assert end.y_m == pytest.approx(a * s_fresnel, abs=1e-9)
    assert end.heading_rad == pytest.approx(length / (2 * radius), abs=1e-12)


def test_kilometres_of_arcs_end_within_a_millimetre_of_the_closed_form() -> None:
    # 40 arcs and straights (about 6 km), chained in closed form, versus the integrator.
    rng = np.random.default_rng(3)
    pieces: list[Piece] = []
    x, y, h = 0.0, 0.0, 0.0
    for _ in range(40):
        radius = float(rng.uniform(5.0, 300.0))
        angle = float(rng.uniform(-2.0, 2.0))
        pieces += turn_pieces(angle, radius, 0.0)
        # Chord of an arc: length 2R sin(|A|/2) along the mean heading.
        chord = 2 * radius * math.sin(abs(angle) / 2)
        x += chord * math.cos(h + angle / 2)
        y += chord * math.sin(h + angle / 2)
        h += angle
        straight = float(rng.uniform(10.0, 200.0))
        pieces.append(Piece(straight, 0.0, 0.0))
        x += straight * math.cos(h)
        y += straight * math.sin(h)
    assert sum(p.length_m for p in pieces) > 3000.0
    end = end_pose(pieces, ORIGIN)
    assert math.hypot(end.x_m - x, end.y_m - y) < 1e-6
    assert end.heading_rad == pytest.approx(h, abs=1e-9)


# --------------------------------------------------------------------------- sampled route


@pytest.fixture(scope="module")
def short_route():
    scenario = load_scenario(REPO / "scenarios" / "short.yaml")
    return scenario, build_route(scenario)


def test_arc_length_is_the_sum_of_segment_lengths(short_route) -> None:
    _, route = short_route
    c = route.centerline
    spans = [m.s_end_m - m.s_start_m for m in route.maneuvers]
    assert c.length_m == pytest.approx(sum(spans), abs=1e-9)
    chords = np.hypot(np.diff(c.x_m), np.diff(c.y_m))
    # Each 0.25 m chord is shorter than its arc by at most ds^3 kappa^2 / 24.
    assert c.length_m - 1e-3 < chords.sum() <= c.length_m + 1e-9
    np.testing.assert_allclose(np.diff(c.s_m), np.diff(c.s_m)[0], rtol=1e-9)
    assert np.diff(c.s_m)[0] <= 0.25


def test_heading_is_continuous_and_agrees_with_positions(short_route) -> None:
    _, route = short_route
    c = route.centerline
    ds = np.diff(c.s_m)
    assert np.max(np.abs(np.diff(c.heading_rad))) <= ds.max() / 12.0 + 1e-12  # R >= 12 m
    # The chord between samples points along the heading at the midpoint (to O(ds^2 dk)).
    chord_heading = np.arctan2(np.diff(c.y_m), np.diff(c.x_m))
    mid = 0.5 * (c.heading_rad[1:] + c.heading_rad[:-1])
    assert np.max(np.abs(np.angle(np.exp(1j * (chord_heading - mid))))) < 1e-3
    # Curvature is d(heading)/ds.
    dh = np.diff(c.heading_rad) / ds
    kmid = 0.5 * (c.curvature_1_m[1:] + c.curvature_1_m[:-1])
    assert np.max(np.abs(dh - kmid)) < 1e-3


def test_clothoid_transitions_make_curvature_continuous(short_route) -> None:
    _, route = short_route
    k = route.centerline.curvature_1_m
    ds = float(np.diff(route.centerline.s_m)[0])
    # Steepest transition in short.yaml: 1/12 per 4 m (right-angle turn).
    assert np.max(np.abs(np.diff(k))) <= ds * (1 / 12.0) / 4.0 + 1e-9


def test_curvature_never_exceeds_the_vehicle_limit(short_route) -> None:
    scenario, route = short_route
    assert np.max(np.abs(route.centerline.curvature_1_m)) <= 1 / scenario.vehicle.min_turn_radius_m


def test_maneuvers_are_in_order_one_per_segment(short_route) -> None:
    scenario, route = short_route
    assert [m.kind for m in route.maneuvers] == [s.type for s in scenario.route.segments]
    assert route.maneuvers[0].s_start_m == 0.0
    for before, after in zip(route.maneuvers[:-1], route.maneuvers[1:], strict=True):
        assert after.s_start_m == pytest.approx(before.s_end_m, abs=1e-9)
    assert route.maneuvers[-1].s_end_m == pytest.approx(route.centerline.length_m)
    assert all(m.label for m in route.maneuvers)


def test_same_scenario_gives_identical_route() -> None:
    path = REPO / "scenarios" / "short.yaml"
    a, b = build_route(load_scenario(path)), build_route(load_scenario(path))
    for name in ("s_m", "x_m", "y_m", "heading_rad", "curvature_1_m"):
        assert np.array_equal(getattr(a.centerline, name), getattr(b.centerline, name))
    assert a.maneuvers == b.maneuvers


# --------------------------------------------------------------------------- maneuver shapes


def _curving_stretches(route, maneuver) -> list[float]:
    """Heading change (deg) of each maximal stretch with non-zero curvature in the span."""
    c = route.centerline
    inside = (c.s_m > maneuver.s_start_m) & (c.s_m < maneuver.s_end_m)
    k = np.where(inside, c.curvature_1_m, 0.0)
    curving = np.abs(k) > 1e-12
    edges = np.flatnonzero(np.diff(curving.astype(int)))
    starts, ends = edges[::2], edges[1::2]
    return [
        math.degrees(c.heading_rad[e + 1] - c.heading_rad[s])
        for s, e in zip(starts, ends, strict=True)
    ]


@pytest.mark.parametrize("direction", ["left", "right"])
def test_right_angle_turn_turns_90_degrees_within_its_span(direction: str) -> None:
    route = build_route(
        _segments(
            {"type": "straight", "length_m": 20},
            {"type": "right_angle_turn", "direction": direction, "radius_m": 10},
            {"type": "straight", "length_m": 20},
        )
    )
    turn = route.maneuvers_of("right_angle_turn")[0]
    expected = 90.0 if direction == "left" else -90.0
    assert _heading_change_deg(route, turn) == pytest.approx(expected, abs=1e-9)
    # Straight before and after: the whole swing happens inside the span.
    c = route.centerline
    outside = (c.s_m < turn.s_start_m - 1e-9) | (c.s_m > turn.s_end_m + 1e-9)
    assert np.all(c.curvature_1_m[outside] == 0.0)
    assert np.max(np.abs(c.curvature_1_m)) == pytest.approx(1 / 10, rel=1e-12)


@pytest.mark.parametrize("offset_m", [3.5, -2.0])
def test_lane_change_ends_parallel_with_the_commanded_offset(offset_m: float) -> None:
    heading = 30.0
    route = build_route(
        _segments(
            {"type": "lane_change", "offset_m": offset_m, "length_m": 40}, heading_deg=heading
        )
    )
    c = route.centerline
    h0 = math.radians(heading)
    dx, dy = c.x_m[-1] - c.x_m[0], c.y_m[-1] - c.y_m[0]
    lateral = -dx * math.sin(h0) + dy * math.cos(h0)
    assert lateral == pytest.approx(offset_m, abs=1e-6)
    assert c.heading_rad[-1] == pytest.approx(h0, abs=1e-12)
    assert c.length_m == pytest.approx(40.0, abs=1e-9)
    assert np.max(np.abs(c.curvature_1_m)) <= 1 / (1.2 * R_MIN_DEFAULT)
    assert np.max(np.abs(np.diff(c.curvature_1_m))) < 0.01  # clothoids: no curvature jumps


def test_lane_change_too_short_is_an_infeasible_curvature_error() -> None:
    with pytest.raises(ScenarioError) as info:
        build_route(
            _segments(
                {"type": "straight", "length_m": 5},
                {"type": "lane_change", "offset_m": 12, "length_m": 20},
            )
        )
    err = info.value
    assert (err.path, err.field) == ("test.yaml", "route.segments[1].length_m")
    assert "make it at least" in err.problem
    shortest = float(err.problem.split("at least ")[1].split(" m")[0])
    # The suggested length works.
    build_route(_segments({"type": "lane_change", "offset_m": 12, "length_m": shortest + 0.1}))


@pytest.mark.parametrize("first", ["left", "right"])
def test_reverse_curve_curvature_changes_sign(first: str) -> None:
    route = build_route(
        _segments(
            {
                "type": "reverse_curve",
                "first_direction": first,
                "angle1_deg": 30,
                "angle2_deg": 20,
                "radius_m": 25,
            }
        )
    )
    stretches = _curving_stretches(route, route.maneuvers[0])
    sign = 1.0 if first == "left" else -1.0
    assert stretches == pytest.approx([sign * 30.0, -sign * 20.0], abs=1e-9)
    k = route.centerline.curvature_1_m
    assert (k.max() > 0) and (k.min() < 0)


def test_double_curve_turns_twice_the_same_way() -> None:
    route = build_route(
        _segments(
            {
                "type": "double_curve",
                "direction": "right",
                "angle1_deg": 40,
                "angle2_deg": 25,
                "radius_m": 30,
                "straight_m": 15,
            }
        )
    )
    assert _curving_stretches(route, route.maneuvers[0]) == pytest.approx([-40.0, -25.0], abs=1e-9)


@pytest.mark.parametrize("steps", [2, 3, 5])
def test_segmented_turn_has_the_requested_steps(steps: int) -> None:
    route = build_route(
        _segments(
            {
                "type": "segmented_turn",
                "direction": "left",
                "total_angle_deg": 75,
                "steps": steps,
                "radius_m": 20,
                "straight_m": 10,
            }
        )
    )
    stretches = _curving_stretches(route, route.maneuvers[0])
    assert stretches == pytest.approx([75.0 / steps] * steps, abs=1e-9)


def test_arc_with_transitions_turns_exactly_its_angle() -> None:
    for angle in (120.0, 10.0, -45.0):  # 10 deg is less than the two transitions alone
        route = build_route(
            _segments({"type": "arc", "radius_m": 30, "angle_deg": angle, "transition_m": 10})
        )
        assert _heading_change_deg(route, route.maneuvers[0]) == pytest.approx(angle, abs=1e-9)
        assert np.max(np.abs(route.centerline.curvature_1_m)) <= 1 / 30 + 1e-15


@pytest.mark.parametrize("target", [(100.0, 80.0), (-60.0, -5.0), (40.0, 0.0), (30.0, -200.0)])
def test_head_to_turns_towards_the_target_and_reaches_it(target: tuple[float, float]) -> None:
    route = build_route(
        _segments(
            {"type": "straight", "length_m": 10},
            {"type": "head_to", "target": list(target), "radius_m": 20},
        )
    )
    c = route.centerline
    assert math.hypot(c.x_m[-1] - target[0], c.y_m[-1] - target[1]) < 1e-6
    # The last stretch is straight and points at the target.
    bearing = math.atan2(target[1] - c.y_m[-40], target[0] - c.x_m[-40])
    assert math.remainder(c.heading_rad[-1] - bearing, 2 * math.pi) == pytest.approx(0, abs=1e-6)
    assert c.curvature_1_m[-1] == 0.0


def test_head_to_a_target_inside_the_turning_circle_is_an_error() -> None:
    with pytest.raises(ScenarioError) as info:
        build_route(_segments({"type": "head_to", "target": [0.0, 15.0], "radius_m": 30}))
    assert info.value.field == "route.segments[0].target"
    assert "inside the turning circle" in info.value.problem


def test_primitives_used_directly() -> None:
    lc = lane_change_pieces(2.0, 30.0, 0.1)
    assert end_pose(lc, ORIGIN).y_m == pytest.approx(2.0, abs=1e-9)
    pieces = head_to_pieces(ORIGIN, (50.0, 50.0), 15.0, 5.0)
    x, y, _, _ = integrate_pieces(pieces, ORIGIN, np.array([sum(p.length_m for p in pieces)]))
    assert (x[0], y[0]) == pytest.approx((50.0, 50.0), abs=1e-9)


# --------------------------------------------------------------------------- waypoints


def test_waypoint_route_passes_through_every_waypoint_with_bounded_curvature() -> None:
    waypoints = [(0.0, 0.0), (60.0, 5.0), (110.0, 40.0), (120.0, 100.0), (90.0, 150.0)]
    route = build_route(_scenario({"waypoints": [list(w) for w in waypoints]}))
    c = route.centerline
    for wx, wy in waypoints:
        _, lateral = c.project(wx, wy)
        assert abs(lateral) < 1e-3
    assert (c.x_m[0], c.y_m[0]) == pytest.approx(waypoints[0])
    assert (c.x_m[-1], c.y_m[-1]) == pytest.approx(waypoints[-1])
    assert np.max(np.abs(c.curvature_1_m)) <= 1 / (1.2 * R_MIN_DEFAULT)
    assert [m.kind for m in route.maneuvers] == ["waypoints"]


def test_waypoints_bending_too_sharply_are_an_error() -> None:
    with pytest.raises(ScenarioError) as info:
        build_route(_scenario({"waypoints": [[0, 0], [4, 0], [4, 4], [0, 4]]}))
    assert info.value.field == "route.waypoints"
    assert "tightest allowed is 5.14 m" in info.value.problem


# --------------------------------------------------------------------------- trajectory files


def _kitti_line(rotation: np.ndarray, t: np.ndarray) -> str:
    return " ".join(f"{v:.9e}" for v in np.hstack([rotation, t[:, None]]).ravel())


def _kitti_left_turn(path: Path) -> None:
    """Camera drives 60 m along +z, turns left (towards -x) on a 30 m radius, then 60 m."""
    lines = []
    for s in np.arange(0.0, 60.0 + 30 * math.pi / 2 + 60.0, 0.8):
        if s <= 60:
            yaw, x, z = 0.0, 0.0, s
        elif s <= 60 + 30 * math.pi / 2:
            yaw = (s - 60) / 30
            x, z = -30 * (1 - math.cos(yaw)), 60 + 30 * math.sin(yaw)
        else:
            yaw = math.pi / 2
            x, z = -30 - (s - 60 - 30 * math.pi / 2), 90.0
        # Camera forward (z axis) in the first camera's frame: (x, z) = (-sin yaw, cos yaw).
        c, s_ = math.cos(yaw), math.sin(yaw)
        rotation = np.array([[c, 0.0, -s_], [0.0, 1.0, 0.0], [s_, 0.0, c]])
        assert np.allclose(rotation[[0, 2], 2], [-s_, c])
        lines.append(_kitti_line(rotation, np.array([x, 0.0, z])))
    path.write_text("\n".join(lines) + "\n")


def test_kitti_left_turn_stays_a_left_turn(tmp_path: Path) -> None:
    traj = tmp_path / "left.txt"
    _kitti_left_turn(traj)
    xy = read_trajectory_xy(traj, "kitti")
    assert xy[-1] == pytest.approx((-90.0, 90.0), abs=1.0)  # map x = t_x, y = t_z
    route = build_route(_scenario({"file": {"path": str(traj), "format": "kitti"}}))
    c = route.centerline
    turned = math.degrees(c.heading_rad[-1] - c.heading_rad[0])
    assert turned == pytest.approx(90.0, abs=1.0)  # north, then west: a LEFT turn
    assert c.curvature_1_m.max() == pytest.approx(1 / 30, rel=0.15)
    assert c.curvature_1_m.min() > -1e-3


def test_tum_and_csv_files_give_the_same_path(tmp_path: Path) -> None:
    s = np.linspace(0.0, 200.0, 201)
    x, y = 100.0 + s, 50.0 + 20.0 * np.sin(s / 40.0)
    tum = tmp_path / "p.tum"
    tum.write_text(
        "# t x y z qx qy qz qw\n"
        + "".join(
            f"{i * 0.1:.1f} {a} {b} 1.5 0 0 0 1\n"
            for i, (a, b) in enumerate(zip(x, y, strict=True))
        )
    )
    csv_header = tmp_path / "p.csv"
    csv_header.write_text("t,y,x\n" + "".join(f"0,{b},{a}\n" for a, b in zip(x, y, strict=True)))
    csv_plain = tmp_path / "q.csv"
    csv_plain.write_text("".join(f"{a},{b}\n" for a, b in zip(x, y, strict=True)))
    expected = np.column_stack([x, y])
    for path, fmt in ((tum, "tum"), (csv_header, "csv"), (csv_plain, "csv")):
        np.testing.assert_allclose(read_trajectory_xy(path, fmt), expected)
    route = build_route(
        _scenario({"file": {"path": str(tum), "format": "tum", "translate_to": [0.0, 0.0]}})
    )
    c = route.centerline
    assert (c.x_m[0], c.y_m[0]) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert (c.x_m[-1], c.y_m[-1]) == pytest.approx((x[-1] - x[0], y[-1] - y[0]), abs=1e-6)


def test_bad_trajectory_line_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tum"
    bad.write_text("0 1 2 3 0 0 0 1\n1 2 3\n")
    with pytest.raises(RouteFileError, match=r"bad.tum: line 2: expected 8 numbers"):
        read_trajectory_xy(bad, "tum")
    scenario_file = tmp_path / "s.yaml"
    scenario_file.write_text("name: s\nroute: {file: {path: bad.tum, format: tum}}\n")
    with pytest.raises(ScenarioError) as info:
        build_route(load_scenario(scenario_file))
    assert (info.value.path, info.value.field) == (str(scenario_file), "route.file.path")
    assert "line 2" in info.value.problem


def test_noisy_recording_is_smoothed_to_drivable_curvature(tmp_path: Path) -> None:
    # A 40 m radius loop recorded with 0.3 m position noise: raw curvature is far too high.
    rng = np.random.default_rng(11)
    a = np.linspace(0.0, 1.5 * math.pi, 400)
    xy = np.column_stack([40 * np.cos(a), 40 * np.sin(a)]) + rng.normal(0, 0.3, (400, 2))
    path = tmp_path / "loop.csv"
    path.write_text("x,y\n" + "".join(f"{p},{q}\n" for p, q in xy))
    route = build_route(_scenario({"file": {"path": str(path), "format": "csv", "smoothing_m": 0}}))
    c = route.centerline
    assert np.max(np.abs(c.curvature_1_m)) <= 1 / (1.2 * R_MIN_DEFAULT)
    radius = np.hypot(c.x_m, c.y_m)
    assert np.max(np.abs(radius - 40.0)) < 2.0  # still the recorded loop
    assert (c.x_m[0], c.y_m[0]) == pytest.approx(tuple(xy[0]), abs=1e-9)  # ends stay put


def test_smoothing_keeps_the_ends_and_straight_lines() -> None:
    line = np.column_stack([np.arange(50.0), 0.5 * np.arange(50.0)])
    np.testing.assert_allclose(smooth_polyline(line, 8.0, 1.0), line, atol=1e-9)


@pytest.mark.skipif(not SHARED_ROUTES.is_dir(), reason="../shared/data/real_routes is absent")
def test_kitti_00_builds_with_bounded_curvature() -> None:
    route = build_route(
        _scenario({"file": {"path": str(SHARED_ROUTES / "KITTI_00_gt.txt"), "format": "kitti"}})
    )
    c = route.centerline
    assert np.max(np.abs(c.curvature_1_m)) <= 1 / (1.2 * R_MIN_DEFAULT)
    assert 3500.0 < c.length_m < 3800.0  # the sequence is 3.72 km
    raw = read_trajectory_xy(SHARED_ROUTES / "KITTI_00_gt.txt", "kitti")
    assert (c.x_m[0], c.y_m[0]) == pytest.approx(tuple(raw[0]), abs=1e-6)
    # Within max_deviation_m (5 m) of the recording everywhere.
    from scipy.spatial import cKDTree

    assert cKDTree(raw).query(c.xy_m[::20])[0].max() < 5.0


@pytest.mark.skipif(not SHARED_ROUTES.is_dir(), reason="../shared/data/real_routes is absent")
def test_georeferenced_tum_is_too_tight_for_the_default_vehicle_but_fits_a_small_one() -> None:
    # A small vehicle's recording with ~2 m hairpins: the mining vehicle cannot follow it.
    file_cfg = {"path": str(SHARED_ROUTES / "georeferenced.tum"), "format": "tum"}
    with pytest.raises(ScenarioError) as info:
        build_route(_scenario({"file": file_cfg}))
    assert info.value.field == "route.file.smoothing_m"
    assert "tightest allowed radius 5.14 m" in info.value.problem
    small = {"wheelbase_m": 1.0, "max_steer_deg": 45.0}
    route = build_route(
        _scenario({"file": {**file_cfg, "translate_to": [0.0, 0.0]}}, vehicle=small)
    )
    c = route.centerline
    assert np.max(np.abs(c.curvature_1_m)) <= 1 / 1.2
    assert (c.x_m[0], c.y_m[0]) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert 900.0 < c.length_m < 1170.0
