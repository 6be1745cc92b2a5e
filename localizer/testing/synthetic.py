"""Synthetic kinematic drives for testing and benchmarking the localizer without a simulator.

A corridor centreline of straights and smoothed arcs, a vehicle that follows it with a gentle
lateral wander (bicycle-model kinematics at the rear axle: x' = v cos phi, y' = v sin phi,
phi' = v tan(alpha) / L), and sensors with the errors that matter: gyro white noise, turn-on
bias and bias random walk; accelerometer noise and bias; a wheel-radius scale error; wheel-spin
slip bursts; steering noise; absolute pose fixes at a regular spacing with Gaussian noise and a
delivery latency. Every draw comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from localizer.core.params import require, require_finite
from localizer.types import (
    DrivableBoundary,
    FloatArray,
    ImuSample,
    OdometrySample,
    PoseFix,
    RoadwayReference,
    wrap_angle,
)

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True, slots=True)
class SyntheticDriveParams:
    """Route, vehicle and sensor errors of a synthetic drive (defaults: a 2 km mine roadway)."""

    length_m: float = 2000.0  # [m] distance driven
    straight_m: tuple[float, float] = (80.0, 300.0)  # [m] range of straight section lengths
    turn_deg: tuple[float, float] = (20.0, 90.0)  # [deg] range of turn angles (either side)
    turn_radius_m: tuple[float, float] = (25.0, 60.0)  # [m] range of turn radii
    transition_m: float = 10.0  # [m] curvature ramps in and out of each turn (clothoid-like)
    corridor_half_width_m: float = 2.5  # [m] the drivable region either side of the centreline
    wander_m: float = 0.3  # [m] amplitude of the vehicle's lateral wander about the centreline
    wander_wavelength_m: tuple[float, float] = (40.0, 150.0)  # [m]
    cruise_speed_m_s: float = 5.0  # [m/s]
    accel_m_s2: float = 0.5  # [m/s^2] acceleration and braking limit
    lateral_accel_m_s2: float = 1.0  # [m/s^2] speed limit in turns
    standstill_s: float = 5.0  # [s] at rest before moving off (and after stopping)
    wheelbase_m: float = 3.0  # [m]
    rate_hz: float = 100.0  # [Hz] IMU and odometry rate
    gyro_noise_density: float = 1.7e-4  # [rad/s/sqrt(Hz)] ADIS16448
    gyro_bias_random_walk: float = 1.9e-5  # [rad/s^2/sqrt(Hz)] ADIS16448
    gyro_turn_on_bias_sigma: float = 0.003  # [rad/s] (0.17 deg/s)
    accel_noise_density: float = 2.0e-3  # [m/s^2/sqrt(Hz)] ADIS16448
    accel_turn_on_bias_sigma: float = 0.02  # [m/s^2]
    wheel_scale_error: float = 0.01  # [-] measured / true wheel speed - 1 (radius error)
    wheel_speed_noise: float = 0.02  # [m/s]
    steering_noise: float = 0.003  # [rad]
    slip_bursts_per_km: float = 8.0  # [1/km] wheel-spin events
    slip_duration_s: tuple[float, float] = (0.3, 2.0)  # [s]
    slip_magnitude: tuple[float, float] = (0.05, 0.3)  # [-] extra wheel speed, relative
    fix_spacing_m: float = 50.0  # [m] distance between absolute pose fixes (0: no fixes)
    fix_sigma_xy_m: float = 0.05  # [m]
    fix_sigma_theta_rad: float = 0.01  # [rad]
    fix_latency_s: float = 0.1  # [s] between the fix's time stamp and its delivery

    def __post_init__(self) -> None:
        require_finite(self)
        for name in ("length_m", "cruise_speed_m_s", "accel_m_s2", "lateral_accel_m_s2",
                     "wheelbase_m", "rate_hz", "corridor_half_width_m", "transition_m"):
            require(self, name, getattr(self, name) > 0.0, "> 0")
        for name in ("straight_m", "turn_deg", "turn_radius_m", "wander_wavelength_m",
                     "slip_duration_s", "slip_magnitude"):
            lo, hi = getattr(self, name)
            require(self, name, 0.0 <= lo <= hi, "a (low, high) range with 0 <= low <= high")
        require(self, "turn_radius_m", self.turn_radius_m[0] > 0.0, "positive radii")
        require(self, "fix_spacing_m", self.fix_spacing_m >= 0.0, ">= 0")
        require(self, "fix_latency_s", self.fix_latency_s >= 0.0, ">= 0")


@dataclass(frozen=True, slots=True)
class SyntheticDrive:
    """Ground truth, sensor streams and map of one synthetic drive."""

    t_s: FloatArray  # (n,) sample times
    xy_m: FloatArray  # (n, 2) true rear-axle position
    heading_rad: FloatArray  # (n,) true heading, wrapped
    speed_m_s: FloatArray  # (n,) true speed
    yaw_rate_rad_s: FloatArray  # (n,) true yaw rate
    distance_m: FloatArray  # (n,) distance travelled
    slipping: FloatArray  # (n,) bool: a slip burst is on
    imu: tuple[ImuSample, ...]
    odometry: tuple[OdometrySample, ...]
    fixes: tuple[PoseFix, ...]  # in delivery order
    fix_delivery_s: FloatArray  # (m,) when each fix is delivered
    boundary: DrivableBoundary
    roadway: RoadwayReference

    def initial_fix(self) -> PoseFix:
        """The exact starting pose, as a surveyed start position (1 cm, 0.1 deg)."""
        return PoseFix(
            t_s=float(self.t_s[0]), x_m=float(self.xy_m[0, 0]), y_m=float(self.xy_m[0, 1]),
            theta_rad=float(self.heading_rad[0]),
            covariance=np.diag([0.01**2, 0.01**2, math.radians(0.1) ** 2]), source_id="start",
        )

    def events(self, with_fixes: bool = True) -> Iterator[ImuSample | OdometrySample | PoseFix]:
        """The streams in delivery order: IMU then odometry at each time, fixes when delivered."""
        fix_index = 0
        n_fix = len(self.fixes) if with_fixes else 0
        for imu, odo in zip(self.imu, self.odometry, strict=True):
            while fix_index < n_fix and self.fix_delivery_s[fix_index] <= imu.t_s:
                yield self.fixes[fix_index]
                fix_index += 1
            yield imu
            yield odo


def _centreline(params: SyntheticDriveParams, rng: np.random.Generator, length: float, ds: float):
    """Curvature profile of straights and turns, smoothed, integrated to (s, xy, heading).

    The heading stays within 90 degrees of the first straight's (a turn that would leave that
    range turns the other way), so the roadway always progresses and never crosses itself.
    """
    n = math.ceil(length / ds) + 1
    kappa = np.zeros(n)
    s = params.straight_m[0] * 0.5  # start on a straight
    turned = 0.0
    while s < length:
        s += rng.uniform(*params.straight_m)
        angle = math.radians(rng.uniform(*params.turn_deg)) * rng.choice((-1.0, 1.0))
        if abs(turned + angle) > 0.5 * math.pi:
            angle = -angle
        turned += angle
        radius = rng.uniform(*params.turn_radius_m)
        arc = abs(angle) * radius
        i0, i1 = int(s / ds), int((s + arc) / ds)
        kappa[i0 : min(i1, n)] = math.copysign(1.0 / radius, angle)
        s += arc
    width = max(1, int(params.transition_m / ds))
    kappa = np.convolve(kappa, np.ones(width) / width, mode="same")
    heading = np.concatenate(([0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)))
    heading += rng.uniform(-math.pi, math.pi)
    mid = 0.5 * (heading[1:] + heading[:-1])
    xy = np.zeros((n, 2))
    xy[1:, 0] = np.cumsum(np.cos(mid) * ds)
    xy[1:, 1] = np.cumsum(np.sin(mid) * ds)
    xy += rng.uniform(-500.0, 500.0, size=2)
    return np.arange(n) * ds, xy, heading


def _speed_profile(params: SyntheticDriveParams, curvature: FloatArray, ds: float) -> FloatArray:
    """Speed along the path: cruise, slower in turns, accel-limited, 0 at both ends."""
    limit = np.minimum(
        params.cruise_speed_m_s,
        np.sqrt(params.lateral_accel_m_s2 / np.maximum(np.abs(curvature), 1e-9)),
    )
    v = limit.copy()
    v[0] = v[-1] = 0.0
    a2 = 2.0 * params.accel_m_s2 * ds
    for i in range(1, v.shape[0]):  # forward pass: acceleration limit
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + a2))
    for i in range(v.shape[0] - 2, -1, -1):  # backward pass: braking limit
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + a2))
    return v


def generate_corridor_drive(
    params: SyntheticDriveParams, rng: np.random.Generator
) -> SyntheticDrive:
    """One seeded synthetic drive along a generated corridor (see the module docstring)."""
    ds = 0.05
    lead = 30.0  # the mapped roadway starts this far behind the start (not at the map's edge)
    margin = 60.0
    s_c, xy_c, heading_c = _centreline(params, rng, lead + params.length_m + margin, ds)
    normal = np.column_stack((-np.sin(heading_c), np.cos(heading_c)))

    # Vehicle path: centreline plus a smooth lateral wander, zero at the start.
    offset = np.zeros_like(s_c)
    for _ in range(3):
        wavelength = rng.uniform(*params.wander_wavelength_m)
        offset += np.sin(2.0 * math.pi * s_c / wavelength + rng.uniform(0, 2 * math.pi))
    i_start = round(lead / ds)
    offset = (offset - offset[i_start]) * params.wander_m / 3.0
    ramp = np.clip((s_c - lead) / 30.0, 0.0, 1.0)
    offset *= ramp**3 * (ramp * (6.0 * ramp - 15.0) + 10.0)  # smootherstep: curvature stays C0
    path = (xy_c + offset[:, None] * normal)[i_start:]
    step = np.diff(path, axis=0)
    seg = np.hypot(step[:, 0], step[:, 1])
    arc = np.concatenate(([0.0], np.cumsum(seg)))
    heading_v = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    heading_v = np.concatenate((heading_v, heading_v[-1:]))
    curvature_v = np.gradient(heading_v, arc)

    # Drive to length_m along the vehicle path, then stop.
    end = int(np.searchsorted(arc, params.length_m))
    speed_along = _speed_profile(params, curvature_v[: end + 1], float(np.mean(seg)))
    dt = 1.0 / params.rate_hz
    times, dist = [0.0], [0.0]
    t, d = 0.0, 0.0
    while t < params.standstill_s:
        t += dt
        times.append(t)
        dist.append(0.0)
    arc_end = arc[end]
    while d < arc_end - 1e-3:
        v_here = float(np.interp(d, arc[: end + 1], speed_along))
        v_here = max(v_here, 0.05)  # creep at the very start/end so the drive terminates
        d = min(d + v_here * dt, arc_end)
        t += dt
        times.append(t)
        dist.append(d)
    for _ in range(int(params.standstill_s * params.rate_hz)):
        t += dt
        times.append(t)
        dist.append(arc_end)
    t_s = np.asarray(times)
    distance = np.asarray(dist)
    n = t_s.shape[0]
    xy = np.column_stack(
        (np.interp(distance, arc, path[:, 0]), np.interp(distance, arc, path[:, 1]))
    )
    heading = np.interp(distance, arc, heading_v)
    speed = np.gradient(distance, t_s)
    speed[distance <= 0.0] = 0.0
    yaw_rate = speed * np.interp(distance, arc, curvature_v)
    accel = np.gradient(speed, t_s)
    steering = np.arctan(params.wheelbase_m * np.interp(distance, arc, curvature_v))

    # IMU: gyro with turn-on bias + random walk + white noise; accelerometer with bias + noise.
    sq = math.sqrt(params.rate_hz)
    gyro_bias = rng.normal(0.0, params.gyro_turn_on_bias_sigma) + np.cumsum(
        rng.normal(0.0, params.gyro_bias_random_walk / sq, n)
    )
    gyro_z = yaw_rate + gyro_bias + rng.normal(0.0, params.gyro_noise_density * sq, n)
    gyro_xy = rng.normal(0.0, params.gyro_noise_density * sq, (n, 2))
    accel_bias = rng.normal(0.0, params.accel_turn_on_bias_sigma, 3)
    accel_noise = rng.normal(0.0, params.accel_noise_density * sq, (n, 3))
    specific_force = np.column_stack((accel, speed * yaw_rate, np.full(n, GRAVITY_M_S2)))
    acc = specific_force + accel_bias + accel_noise

    # Wheel speed: scale error, slip bursts (wheel spin), noise; steering with noise.
    slip = np.zeros(n)
    n_bursts = rng.poisson(params.slip_bursts_per_km * params.length_m / 1000.0)
    moving = np.flatnonzero(speed > 0.5)
    for _ in range(n_bursts if moving.size else 0):
        start = t_s[rng.choice(moving)]
        duration = rng.uniform(*params.slip_duration_s)
        magnitude = rng.uniform(*params.slip_magnitude)
        ramp = np.clip(np.minimum(t_s - start, start + duration - t_s) / 0.1, 0.0, 1.0)
        slip = np.maximum(slip, magnitude * ramp)
    wheel = speed * (1.0 + params.wheel_scale_error) * (1.0 + slip)
    wheel = wheel + rng.normal(0.0, params.wheel_speed_noise, n) * (speed > 0.0)
    steer_meas = steering + rng.normal(0.0, params.steering_noise, n)

    imu = tuple(
        ImuSample(float(t_s[i]), (float(gyro_xy[i, 0]), float(gyro_xy[i, 1]), float(gyro_z[i])),
                  (float(acc[i, 0]), float(acc[i, 1]), float(acc[i, 2])))
        for i in range(n)
    )
    odometry = tuple(
        OdometrySample(float(t_s[i]), float(wheel[i]), float(steer_meas[i])) for i in range(n)
    )

    # Absolute fixes every fix_spacing_m of travel.
    fixes: list[PoseFix] = []
    delivery: list[float] = []
    if params.fix_spacing_m > 0.0:
        cov = np.diag(
            [params.fix_sigma_xy_m**2, params.fix_sigma_xy_m**2, params.fix_sigma_theta_rad**2]
        )
        marks = np.arange(params.fix_spacing_m, distance[-1], params.fix_spacing_m)
        for k, mark in enumerate(marks):
            i = int(np.searchsorted(distance, mark))
            noise = rng.normal(0.0, 1.0, 3) * [params.fix_sigma_xy_m, params.fix_sigma_xy_m,
                                                 params.fix_sigma_theta_rad]
            fixes.append(PoseFix(
                float(t_s[i]), float(xy[i, 0] + noise[0]), float(xy[i, 1] + noise[1]),
                wrap_angle(float(heading[i] + noise[2])),
                covariance=cov.copy(), source_id=f"fix{k}",
            ))
            delivery.append(float(t_s[i]) + params.fix_latency_s)

    half = params.corridor_half_width_m
    every = max(1, int(1.0 / ds))
    left = (xy_c + half * normal)[::every]
    right = (xy_c - half * normal)[::every]
    ref_every = max(1, int(0.5 / ds))
    roadway = RoadwayReference(s_m=s_c[::ref_every].copy(), xy_m=xy_c[::ref_every].copy(),
                               heading_rad=heading_c[::ref_every].copy())
    return SyntheticDrive(
        t_s=t_s, xy_m=xy, heading_rad=wrap_angle(heading),
        speed_m_s=speed, yaw_rate_rad_s=yaw_rate, distance_m=distance, slipping=slip > 0.0,
        imu=imu, odometry=odometry, fixes=tuple(fixes), fix_delivery_s=np.asarray(delivery),
        boundary=DrivableBoundary(left_xy_m=left, right_xy_m=right), roadway=roadway,
    )
