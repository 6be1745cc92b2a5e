"""Centerlines fitted through waypoints or smoothed from recorded trajectories.

A C2 cubic spline (scipy) through the points, parametrized by chord length, is resampled
by its own arc length; heading and curvature come from the spline's derivatives, so they
agree with the sampled positions. Recorded trajectories are first resampled to an even
step and smoothed with a Gaussian along the path (scipy.ndimage), widened step by step
until the curvature is drivable.

Pure numpy/scipy; reading trajectory files is :mod:`minesim.route_files`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree

from minesim.errors import GeometryError
from minesim.roadway.centerline import Centerline
from minesim.roadway.compose import uniform_arc_lengths

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

# Recorded trajectories are resampled to this step before smoothing (m).
TRAJECTORY_STEP_M = 1.0
# Each time the curvature is still too high, the smoothing width grows by this factor.
_SMOOTHING_GROWTH = 1.5
# A recorded path that returns within LOOP_CLOSE_M of itself after at most MAX_LOOP_M of
# travel holds a spur or a loop of radius below ~6 m: cut out (see cut_short_loops).
LOOP_CLOSE_M = 2.0
MAX_LOOP_M = 40.0
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(5)


class CurvatureError(GeometryError):
    """A fitted or smoothed route bends more sharply than allowed."""

    def __init__(self, message: str, radius_m: float, s_m: float, x_m: float, y_m: float):
        self.radius_m = radius_m
        self.s_m = s_m
        self.x_m = x_m
        self.y_m = y_m
        super().__init__(message)


@dataclass(frozen=True, slots=True)
class SmoothedCenterline:
    """A smoothed trajectory and what it took to make it drivable."""

    centerline: Centerline
    smoothing_m: float  # Gaussian σ along the path that was used (m)
    deviation_m: float  # largest distance between the centerline and the recorded path (m)
    loops_cut: int  # spurs / small loops cut out of the recording


def drop_repeats(xy_m: ArrayLike, min_step_m: float = 1e-6) -> FloatArray:
    """Drop points closer than ``min_step_m`` to the last one kept (a vehicle standing still)."""
    pts = np.asarray(xy_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise GeometryError(f"expected (n, 2) points, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise GeometryError("points contain NaN or infinite values")
    keep = [0]
    for i in range(1, len(pts)):
        if np.hypot(*(pts[i] - pts[keep[-1]])) >= min_step_m:
            keep.append(i)
    return pts[keep]


def resample_polyline(xy_m: ArrayLike, step_m: float) -> FloatArray:
    """Points every ``step_m`` (or a hair less) of chord length along the polyline."""
    pts = drop_repeats(xy_m, 1e-3 * step_m)
    if len(pts) < 2:
        raise GeometryError("a route needs at least two distinct points")
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    s = uniform_arc_lengths(float(chord[-1]), step_m)
    return np.column_stack([np.interp(s, chord, pts[:, 0]), np.interp(s, chord, pts[:, 1])])


def smooth_polyline(xy_m: ArrayLike, sigma_m: float, step_m: float) -> FloatArray:
    """Gaussian smoothing (σ = ``sigma_m``) of evenly spaced points along the path.

    The ends are padded by point reflection (2·p_0 − p_k), so the end points stay where
    they are and a straight end stays straight.
    """
    pts = np.asarray(xy_m, dtype=float)
    if sigma_m <= 0:
        return pts.copy()
    sigma = sigma_m / step_m
    pad = math.ceil(4.0 * sigma) + 1
    padded = np.pad(pts, ((pad, pad), (0, 0)), mode="reflect", reflect_type="odd")
    smoothed = gaussian_filter1d(padded, sigma, axis=0, mode="nearest", truncate=4.0)
    return smoothed[pad:-pad]


def _spline_through(pts: FloatArray) -> tuple[CubicSpline, FloatArray]:
    knots = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if not np.all(np.diff(knots) > 0):
        raise GeometryError("consecutive points coincide")
    return CubicSpline(knots, pts, axis=0, bc_type="natural"), knots


def _curvature(d1: FloatArray, d2: FloatArray) -> FloatArray:
    speed = np.hypot(d1[:, 0], d1[:, 1])
    return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3


def centerline_through_points(xy_m: ArrayLike, spacing_m: float) -> Centerline:
    """The natural cubic spline through ``xy_m`` (chord-length knots), by arc length.

    Samples every ``spacing_m`` or a hair less; the curve passes through every point.
    """
    pts = np.asarray(xy_m, dtype=float)
    if len(pts) < 2:
        raise GeometryError("a route needs at least two points")
    spline, knots = _spline_through(pts)
    d1, d2 = spline.derivative(1), spline.derivative(2)
    # Arc length s(u) on a grid finer than the output (knots included), by Gauss-Legendre.
    n_fine = max(math.ceil(knots[-1] / (0.25 * spacing_m)), 1)
    u = np.unique(np.concatenate([knots, np.linspace(0.0, knots[-1], n_fine + 1)]))
    mid, half = 0.5 * (u[1:] + u[:-1]), 0.5 * (u[1:] - u[:-1])
    nodes = (mid[:, None] + half[:, None] * _GL_NODES[None, :]).ravel()
    speed = np.hypot(*d1(nodes).T).reshape(-1, _GL_NODES.size)
    if np.min(speed) <= 1e-9:
        raise GeometryError("the curve through the points has a cusp (zero speed)")
    s_of_u = np.concatenate([[0.0], np.cumsum(half * (speed @ _GL_WEIGHTS))])
    length = float(s_of_u[-1])
    s = uniform_arc_lengths(length, spacing_m)
    u_of_s = np.clip(CubicSpline(s_of_u, u)(s), 0.0, knots[-1])
    xy, v, a = spline(u_of_s), d1(u_of_s), d2(u_of_s)
    heading = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    return Centerline(s, xy[:, 0].copy(), xy[:, 1].copy(), heading, _curvature(v, a))


def _worst_bend(centerline: Centerline) -> tuple[int, float]:
    i = int(np.argmax(np.abs(centerline.curvature_1_m)))
    return i, float(abs(centerline.curvature_1_m[i]))


def centerline_through_waypoints(
    waypoints_xy_m: ArrayLike, max_curvature_1_m: float, spacing_m: float
) -> Centerline:
    """A smooth (C2) centerline through every waypoint; raises CurvatureError if too sharp."""
    pts = np.asarray(waypoints_xy_m, dtype=float)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    if np.any(gaps < 1e-6):
        i = int(np.argmin(gaps)) + 1
        raise GeometryError(f"waypoint {i} repeats waypoint {i - 1}")
    centerline = centerline_through_points(pts, spacing_m)
    i, kappa = _worst_bend(centerline)
    if kappa > max_curvature_1_m:
        x, y = float(centerline.x_m[i]), float(centerline.y_m[i])
        nearest = int(np.argmin(np.hypot(pts[:, 0] - x, pts[:, 1] - y)))
        raise CurvatureError(
            f"the smooth curve through the waypoints bends at radius {1 / kappa:.2f} m near"
            f" waypoint {nearest} ({pts[nearest, 0]:g}, {pts[nearest, 1]:g}); the tightest"
            f" allowed is {1 / max_curvature_1_m:.2f} m: space the waypoints further apart"
            " or round the corner with more of them",
            1 / kappa,
            float(centerline.s_m[i]),
            x,
            y,
        )
    return centerline


def cut_short_loops(
    xy_m: FloatArray, step_m: float, close_m: float = LOOP_CLOSE_M, max_loop_m: float = MAX_LOOP_M
) -> tuple[FloatArray, int]:
    """Cut out stretches where an evenly sampled path comes back within ``close_m`` of
    itself after at least 3·``close_m`` and at most ``max_loop_m`` of travel.

    Such a stretch is a spur (out and back, a three-point turn) or a small loop: no
    vehicle with a turning radius can drive it, and a roadway around it would overlap
    itself. Returns the points kept and the number of cuts.
    """
    pts = np.asarray(xy_m, dtype=float)
    tree = cKDTree(pts)
    min_gap = math.ceil(3.0 * close_m / step_m)
    window = int(max_loop_m / step_m)
    keep: list[int] = []
    cuts = 0
    i = 0
    while i < len(pts):
        keep.append(i)
        later = [j for j in tree.query_ball_point(pts[i], close_m) if i + min_gap < j <= i + window]
        if later:
            i = max(later)  # jump over the loop to where the path comes back
            cuts += 1
        else:
            i += 1
    return pts[keep], cuts


def _deviation_m(a: FloatArray, b: FloatArray) -> float:
    """Symmetric largest distance between two densely sampled paths (Hausdorff)."""
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


def smooth_trajectory(
    xy_m: ArrayLike,
    smoothing_m: float,
    max_curvature_1_m: float,
    spacing_m: float,
    max_deviation_m: float = 5.0,
    max_smoothing_m: float = 200.0,
) -> SmoothedCenterline:
    """A drivable centerline along a recorded trajectory.

    Resamples to :data:`TRAJECTORY_STEP_M`, cuts out spurs and small loops
    (:func:`cut_short_loops`), smooths with a Gaussian of σ = ``smoothing_m`` along the
    path and fits the spline. While the curvature exceeds ``max_curvature_1_m`` the
    smoothing widens by 1.5× (from at least 1 m); CurvatureError is raised once the
    widened smoothing would take the route more than ``max_deviation_m`` from the
    recorded path, or needs more than ``max_smoothing_m``. The end points stay fixed.
    """
    pts = resample_polyline(xy_m, TRAJECTORY_STEP_M)
    pts, loops_cut = cut_short_loops(pts, TRAJECTORY_STEP_M)
    if loops_cut:
        pts = resample_polyline(pts, TRAJECTORY_STEP_M)
        logger.info("cut %d spur(s) or small loop(s) out of the trajectory", loops_cut)
    sigma = float(smoothing_m)
    while True:
        centerline = centerline_through_points(
            smooth_polyline(pts, sigma, TRAJECTORY_STEP_M), spacing_m
        )
        i, kappa = _worst_bend(centerline)
        deviation = _deviation_m(centerline.xy_m, pts)
        widened = sigma > smoothing_m
        too_far = widened and deviation > max_deviation_m
        if kappa <= max_curvature_1_m and not too_far:
            if widened:
                logger.info(
                    "trajectory smoothed with %.1f m instead of %.1f m to keep radius >= %.2f m",
                    sigma,
                    smoothing_m,
                    1 / max_curvature_1_m,
                )
            return SmoothedCenterline(centerline, sigma, deviation, loops_cut)
        if too_far or sigma >= max_smoothing_m:
            x, y = float(centerline.x_m[i]), float(centerline.y_m[i])
            raise CurvatureError(
                f"cannot smooth the route to the tightest allowed radius"
                f" {1 / max_curvature_1_m:.2f} m: smoothed over {sigma:.1f} m it still bends"
                f" at radius {1 / kappa:.2f} m near ({x:.1f}, {y:.1f}) (s = {centerline.s_m[i]:.0f}"
                f" m) and lies {deviation:.1f} m from the recorded path (at most"
                f" {max_deviation_m:g} m allowed): the recording turns too tightly for this"
                " vehicle",
                1 / kappa,
                float(centerline.s_m[i]),
                x,
                y,
            )
        sigma = min(max(sigma * _SMOOTHING_GROWTH, 1.0), max_smoothing_m)
