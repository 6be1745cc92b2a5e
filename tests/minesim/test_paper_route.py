"""The seed paper's route (scenarios/paper_route.yaml; the seed's section 3, Figure 1)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from minesim.roadway.build import build_route
from minesim.scenario import load_scenario

PAPER = Path(__file__).parents[2] / "scenarios" / "paper_route.yaml"
START, TURN, DOUBLE, REVERSE, END = (61, 29), (170, 382), (1130, 40), (1421, 722), (1425, 1003)


@pytest.fixture(scope="module")
def paper():
    scenario = load_scenario(PAPER)
    return scenario, build_route(scenario)


def _nearest_s(route, point) -> tuple[float, float]:
    c = route.centerline
    d = np.hypot(c.x_m - point[0], c.y_m - point[1])
    i = int(np.argmin(d))
    return float(c.s_m[i]), float(d[i])


def _heading_deg(route, s_m: float) -> float:
    return math.degrees(math.remainder(route.centerline.at(s_m).heading_rad, 2 * math.pi))


def test_length_is_2_5_km_within_2_percent(paper) -> None:
    _, route = paper
    assert 2450.0 <= route.centerline.length_m <= 2550.0


def test_starts_and_ends_at_the_surveyed_points(paper) -> None:
    _, route = paper
    c = route.centerline
    assert math.hypot(c.x_m[0] - START[0], c.y_m[0] - START[1]) < 1.0
    assert math.hypot(c.x_m[-1] - END[0], c.y_m[-1] - END[1]) < 1.0


@pytest.mark.parametrize("point", [START, TURN, DOUBLE, REVERSE, END])
def test_passes_within_10_m_of_each_paper_point(paper, point) -> None:
    _, route = paper
    assert _nearest_s(route, point)[1] < 10.0


def _maneuver_near(route, kind: str, point) -> object:
    s, _ = _nearest_s(route, point)
    near = [m for m in route.maneuvers_of(kind) if m.s_start_m - 30 <= s <= m.s_end_m + 30]
    assert near, f"no {kind} near {point}"
    return near[0]


def test_right_angle_right_turn_near_170_382(paper) -> None:
    _, route = paper
    turn = _maneuver_near(route, "right_angle_turn", TURN)
    before, after = _heading_deg(route, turn.s_start_m), _heading_deg(route, turn.s_end_m)
    assert before == pytest.approx(73.0, abs=3.0)
    assert after == pytest.approx(-20.0, abs=3.0)


def test_double_curve_near_1130_40_heads_to_67_degrees(paper) -> None:
    _, route = paper
    curve = _maneuver_near(route, "double_curve", DOUBLE)
    assert _heading_deg(route, curve.s_start_m) == pytest.approx(-20.0, abs=3.0)
    assert _heading_deg(route, curve.s_end_m) == pytest.approx(67.0, abs=3.0)
    k = route.centerline.curvature_1_m[
        (route.centerline.s_m > curve.s_start_m) & (route.centerline.s_m < curve.s_end_m)
    ]
    assert k.min() >= 0.0 and k.max() > 0.0  # both arcs turn left


def test_reverse_curve_near_1421_722_heads_to_89_degrees(paper) -> None:
    _, route = paper
    curve = _maneuver_near(route, "reverse_curve", REVERSE)
    assert _heading_deg(route, curve.s_end_m) == pytest.approx(89.0, abs=3.0)
    c = route.centerline
    k = c.curvature_1_m[(c.s_m > curve.s_start_m) & (c.s_m < curve.s_end_m)]
    assert k.min() < 0.0 < k.max()  # an S: curvature changes sign


def test_contains_the_three_maneuvers_of_the_papers_figures(paper) -> None:
    _, route = paper
    c = route.centerline
    segmented = route.maneuvers_of("segmented_turn")
    assert any(
        c.at(m.s_end_m).heading_rad - c.at(m.s_start_m).heading_rad > math.radians(30)
        for m in segmented
    ), "no segmented LEFT turn"
    lane_changes = route.maneuvers_of("lane_change")
    assert lane_changes
    for m in lane_changes:
        assert c.at(m.s_end_m).heading_rad == pytest.approx(c.at(m.s_start_m).heading_rad)
    right_turns = [
        m
        for m in route.maneuvers_of("right_angle_turn")
        if c.at(m.s_end_m).heading_rad - c.at(m.s_start_m).heading_rad < math.radians(-80)
    ]
    assert right_turns, "no right-angle RIGHT turn"


def test_curvature_stays_within_the_vehicle_limit(paper) -> None:
    scenario, route = paper
    assert np.max(np.abs(route.centerline.curvature_1_m)) <= 1 / scenario.vehicle.min_turn_radius_m


def test_low_adhesion_zones_and_extra_signs_lie_on_straight_roadway(paper) -> None:
    scenario, route = paper
    c = route.centerline
    zones = scenario.roadway.low_adhesion_zones
    assert zones and all(z.friction < 0.6 for z in zones)
    for zone in zones:
        assert zone.s_end_m <= c.length_m
        inside = (c.s_m >= zone.s_start_m) & (c.s_m <= zone.s_end_m)
        assert np.all(c.curvature_1_m[inside] == 0.0)
    kinds = {sign.kind for sign in scenario.signs.extra}
    assert {"refuge", "escape", "junction", "equipment"} <= kinds
    for sign in scenario.signs.extra:
        assert 0.0 < sign.s_m < c.length_m
        assert c.at(sign.s_m).curvature_1_m == 0.0


def test_roadway_never_runs_into_itself(paper) -> None:
    # Parts of the route more than 30 m apart along it stay more than two widths apart.
    scenario, route = paper
    c = route.centerline
    pairs = cKDTree(c.xy_m).query_pairs(2 * scenario.roadway.width_m, output_type="ndarray")
    assert np.all(np.abs(c.s_m[pairs[:, 0]] - c.s_m[pairs[:, 1]]) <= 30.0)
