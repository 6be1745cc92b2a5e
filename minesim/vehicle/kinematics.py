"""Ackermann steering kinematics: the inner and outer wheel angles of a bicycle-model
steering angle, its inverse, and the rear wheel rates of an electronic differential."""

from __future__ import annotations

import math


def _check_geometry(wheelbase_m: float, track_m: float) -> None:
    if not (wheelbase_m > 0.0 and track_m > 0.0):
        raise ValueError(f"wheelbase_m and track_m must be > 0, got {wheelbase_m}, {track_m}")


def ackermann_angles(delta_rad: float, wheelbase_m: float, track_m: float) -> tuple[float, float]:
    """Front wheel angles (left, right) [rad] for a bicycle steering angle ``delta_rad``.

    Both wheels' axles then meet the rear-axle line at the bicycle's turn centre, at
    R = L / tan(delta) to the left of the rear-axle centre:
    cot(delta_left) = cot(delta) - T / (2L), cot(delta_right) = cot(delta) + T / (2L),
    hence cot(delta_outer) - cot(delta_inner) = T / L. Positive = left turn.
    """
    _check_geometry(wheelbase_m, track_m)
    k = 0.5 * track_m / wheelbase_m
    s, c = math.sin(delta_rad), math.cos(delta_rad)
    if c - k * abs(s) <= 0.0 or c <= 0.0:
        raise ValueError(
            f"steering angle {math.degrees(delta_rad):.1f} deg puts the inner wheel past 90 deg"
            f" for wheelbase {wheelbase_m} m and track {track_m} m"
        )
    # tan(delta_left) = tan(delta) / (1 - k tan(delta)), written with atan2 so delta = 0 is exact.
    return math.atan2(s, c - k * s), math.atan2(s, c + k * s)


def bicycle_steering_from_wheels(
    left_rad: float, right_rad: float, wheelbase_m: float, track_m: float
) -> float:
    """The bicycle steering angle [rad] equivalent to measured front wheel angles: the
    inverse of :func:`ackermann_angles`, averaged over the two wheels so a small
    non-Ackermann error (servo lag) splits evenly."""
    _check_geometry(wheelbase_m, track_m)
    k = 0.5 * track_m / wheelbase_m
    # tan(delta) = tan(delta_left) / (1 + k tan(delta_left)) = tan(delta_right) / (1 - k ...).
    from_left = math.atan2(math.sin(left_rad), math.cos(left_rad) + k * math.sin(left_rad))
    from_right = math.atan2(math.sin(right_rad), math.cos(right_rad) - k * math.sin(right_rad))
    return 0.5 * (from_left + from_right)


def rear_wheel_rates(
    speed_m_s: float, delta_rad: float, wheelbase_m: float, track_m: float, wheel_radius_m: float
) -> tuple[float, float]:
    """Spin rates (left, right) [rad/s] of the rear wheels when the rear-axle centre moves at
    ``speed_m_s`` along a bicycle path of steering ``delta_rad``: each wheel rolls on its own
    radius R -/+ T/2, i.e. v (1 -/+ kappa T / 2) with the path curvature kappa = tan(delta)/L."""
    _check_geometry(wheelbase_m, track_m)
    half_track_curvature = 0.5 * track_m * math.tan(delta_rad) / wheelbase_m
    return (
        speed_m_s * (1.0 - half_track_curvature) / wheel_radius_m,
        speed_m_s * (1.0 + half_track_curvature) / wheel_radius_m,
    )


