"""``build_route(scenario) -> Route``: the one entry point from a scenario to its route.

Segments are composed (:mod:`minesim.roadway.compose`), waypoints fitted and trajectory
files smoothed (:mod:`minesim.roadway.fit`). Whatever the source, curvature never exceeds
1/R_min of the scenario's vehicle; curvature the scenario did not state explicitly
(fitted, smoothed, lane changes) stays below 1/(route.curvature_margin · R_min).

A route that cannot be built as described raises
:class:`~minesim.errors.ScenarioError` naming the scenario file, the field and what is
allowed — the same error (exit status 2 in the CLI) as any other bad scenario, raised
before anything is written.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from minesim.errors import GeometryError, ScenarioError
from minesim.roadway.centerline import Centerline, Maneuver, Route
from minesim.roadway.compose import SegmentInfeasibleError, compose_route
from minesim.roadway.fit import centerline_through_waypoints, smooth_trajectory
from minesim.route_files import RouteFileError, read_trajectory_xy
from minesim.scenario import Scenario, resolve_route_file


def build_route(scenario: Scenario) -> Route:
    """The scenario's route: centerline sampled every ``route.sample_spacing_m`` (or a hair
    less, so that the end is a sample) and its maneuvers in order of arc length."""
    cfg = scenario.route
    source = scenario.source_path or "<scenario>"
    r_min = scenario.vehicle.min_turn_radius_m
    derived_max_curvature = 1.0 / (cfg.curvature_margin * r_min)
    if cfg.segments is not None:
        try:
            route = compose_route(
                cfg.segments,
                cfg.start,
                math.radians(cfg.start_heading_deg),
                cfg.sample_spacing_m,
                r_min,
                derived_max_curvature,
            )
        except SegmentInfeasibleError as err:
            raise ScenarioError(
                source, f"route.segments[{err.index}].{err.field}", err.problem
            ) from None
    elif cfg.waypoints is not None:
        try:
            centerline = centerline_through_waypoints(
                cfg.waypoints, derived_max_curvature, cfg.sample_spacing_m
            )
        except GeometryError as err:
            raise ScenarioError(source, "route.waypoints", str(err)) from None
        route = _single(centerline, "waypoints", f"{len(cfg.waypoints)} waypoints")
    else:
        route = _route_from_file(scenario, source, derived_max_curvature)
    _check_curvature(route.centerline, r_min, source)
    return route


def _route_from_file(scenario: Scenario, source: str, max_curvature_1_m: float) -> Route:
    file_cfg = scenario.route.file
    assert file_cfg is not None  # guaranteed by the caller
    path = resolve_route_file(scenario)
    try:
        xy = read_trajectory_xy(path, file_cfg.format)
    except RouteFileError as err:
        raise ScenarioError(source, "route.file.path", str(err)) from None
    if file_cfg.translate_to is not None:
        xy = xy - xy[0] + np.asarray(file_cfg.translate_to, dtype=float)
    try:
        smoothed = smooth_trajectory(
            xy,
            file_cfg.smoothing_m,
            max_curvature_1_m,
            scenario.route.sample_spacing_m,
            max_deviation_m=file_cfg.max_deviation_m,
        )
    except GeometryError as err:
        raise ScenarioError(source, "route.file.smoothing_m", str(err)) from None
    label = f"{Path(file_cfg.path).name} smoothed {smoothed.smoothing_m:.1f} m"
    return _single(smoothed.centerline, "file", label)


def _single(centerline: Centerline, kind: str, label: str) -> Route:
    return Route(centerline, (Maneuver(kind, 0.0, centerline.length_m, label),))


def _check_curvature(centerline: Centerline, r_min: float, source: str) -> None:
    # Every source above already guarantees this; a last check keeps the promise explicit.
    worst = float(np.max(np.abs(centerline.curvature_1_m)))
    if worst > (1.0 + 1e-9) / r_min:
        raise ScenarioError(
            source,
            "route",
            f"the route bends at radius {1 / worst:.2f} m, below the vehicle's minimum"
            f" turning radius {r_min:.2f} m",
        )
