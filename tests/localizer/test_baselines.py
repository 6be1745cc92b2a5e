"""Baselines: protocol compliance, dead reckoning exactness, fixes help, determinism,
bad input rejected without NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest

from localizer.baselines.ekf import OdometryEkf
from localizer.baselines.particle_filter import MapParticleFilter, ParticleFilterParams
from localizer.protocol import Localizer
from localizer.testing.scenes import feed
from localizer.testing.synthetic import (
    SyntheticDrive,
    SyntheticDriveParams,
    generate_corridor_drive,
)
from localizer.types import ImuSample, OdometrySample, PoseFix


@pytest.fixture(scope="module")
def drive() -> SyntheticDrive:
    return generate_corridor_drive(SyntheticDriveParams(length_m=600.0), np.random.default_rng(3))


def _run(loc: Localizer, drive: SyntheticDrive, with_fixes: bool) -> np.ndarray:
    loc.reset(drive.initial_fix())
    est = feed(loc, drive.events(with_fixes=with_fixes))
    xy = np.array([(e.x_m, e.y_m) for e in est[::20]])
    return np.hypot(*(xy - drive.xy_m[::20]).T)


@pytest.mark.parametrize(
    "make",
    [
        lambda d: OdometryEkf(),
        lambda d: OdometryEkf(use_fixes=True),
        lambda d: MapParticleFilter(boundary=d.boundary),
    ],
    ids=["dead_reckoning", "ekf_fixes", "particle_filter"],
)
def test_baselines_follow_the_protocol_and_reject_bad_input(make, drive: SyntheticDrive) -> None:
    loc = make(drive)
    assert isinstance(loc, Localizer)
    loc.reset(drive.initial_fix())
    t0 = drive.t_s[0]
    assert loc.on_imu(ImuSample(t0 + 0.01, (0.0, 0.0, 0.01), (0.0, 0.0, 9.81)))
    assert not loc.on_imu(ImuSample(t0 + 0.02, (math.nan, 0.0, 0.0), (0.0, 0.0, 9.81)))
    assert not loc.on_odometry(OdometrySample(t0 + 0.005, 1.0, 0.0))  # out of order
    assert not loc.on_odometry(OdometrySample(t0 + 0.03, math.inf, 0.0))
    bad_fix = PoseFix(t0 + 0.03, 1.0, 2.0, 0.0, covariance=np.full((3, 3), math.nan))
    assert not loc.on_fix(bad_fix)
    est = loc.estimate()
    assert all(math.isfinite(v) for v in (est.x_m, est.y_m, est.theta_rad, est.confidence))
    assert "rejected" in est.status


def test_dead_reckoning_integrates_exact_motion_exactly() -> None:
    ekf = OdometryEkf()
    ekf.reset(PoseFix(0.0, 10.0, 20.0, 0.5, covariance=np.diag([1e-4, 1e-4, 1e-6])))
    # 20 s at 2 m/s with a constant 0.05 rad/s turn, perfect sensors, no bias.
    v, w = 2.0, 0.05
    steer = math.atan(w * 3.0 / v)
    for i in range(1, 2001):
        t = i * 0.01
        ekf.on_imu(ImuSample(t, (0.0, 0.0, w), (0.0, v * w, 9.81)))
        ekf.on_odometry(OdometrySample(t, v, steer))
    est = ekf.estimate()
    r = v / w
    theta = 0.5 + w * 20.0
    x = 10.0 + r * (math.sin(theta) - math.sin(0.5))
    y = 20.0 - r * (math.cos(theta) - math.cos(0.5))
    # The velocity filter needs a few samples to lock on to the speed from rest.
    assert math.hypot(est.x_m - x, est.y_m - y) < 0.1  # 0.25 % of the 40 m driven
    assert abs(est.theta_rad - theta) < 1e-3


def test_sign_fixes_bound_the_ekf_error(drive: SyntheticDrive) -> None:
    dead = _run(OdometryEkf(), drive, with_fixes=False)
    fixed = _run(OdometryEkf(use_fixes=True), drive, with_fixes=True)
    assert fixed.max() < 0.6
    assert fixed.max() < dead.max()


def test_particle_filter_uses_boundary_and_fixes_and_is_deterministic(
    drive: SyntheticDrive,
) -> None:
    params = ParticleFilterParams(n_particles=200, seed=5)
    a = _run(MapParticleFilter(params, boundary=drive.boundary), drive, with_fixes=True)
    b = _run(MapParticleFilter(params, boundary=drive.boundary), drive, with_fixes=True)
    np.testing.assert_array_equal(a, b)
    assert a.max() < 1.5
