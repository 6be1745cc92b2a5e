"""Every method screens its inputs the same way: the same samples and fixes are rejected,
for the same reasons, and nothing malformed raises."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from localizer.baselines.ekf import OdometryEkf
from localizer.baselines.particle_filter import MapParticleFilter
from localizer.core.can_localizer import CanLocalizer
from localizer.core.inputs import InputLimits
from localizer.protocol import Localizer
from localizer.testing.scenes import drive_constant, pose_fix
from localizer.types import ImuSample, OdometrySample, PoseFix

METHODS: dict[str, Callable[[], Localizer]] = {
    "can": CanLocalizer,
    "ekf": lambda: OdometryEkf(use_fixes=True),
    "particle_filter": MapParticleFilter,
}


@pytest.mark.parametrize("make", METHODS.values(), ids=METHODS.keys())
def test_every_method_rejects_the_same_inputs_for_the_same_reasons(make) -> None:
    loc = make()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    drive_constant(loc, 0.0, 300, speed=2.0)  # 3 s
    limits = InputLimits()
    nan = math.nan
    bad_samples = [
        ImuSample(3.01, (0.0, 0.0, limits.max_yaw_rate_rad_s + 1.0), (0.0, 0.0, 9.81)),
        ImuSample(3.01, (0.0, nan, 0.0), (0.0, 0.0, 9.81)),
        ImuSample(2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)),
    ]
    assert not any(loc.on_imu(s) for s in bad_samples)
    assert not loc.on_odometry(OdometrySample(3.01, limits.max_speed_m_s + 1.0, 0.0))
    assert not loc.on_odometry(OdometrySample(3.01, 1.0, limits.max_steering_rad + 0.01))
    est = loc.estimate()
    good = pose_fix(est.x_m, est.y_m, est.theta_rad, t=3.0)
    assert loc.on_fix(good)
    bad_fixes = [
        pose_fix(est.x_m, est.y_m, est.theta_rad, t=2.9),  # older than the fix just used
        pose_fix(est.x_m, est.y_m, est.theta_rad, t=0.5),  # more than 2 s old
        PoseFix(3.0, est.x_m, est.y_m, 0.0, covariance=np.zeros((3, 3))),
        PoseFix(3.0, est.x_m, est.y_m, 0.0, covariance=[[1.0, 0.0], [0.0]]),  # ragged
        PoseFix(3.0, nan, est.y_m, 0.0),
    ]
    assert not any(loc.on_fix(f) for f in bad_fixes)
    assert dict(loc.rejected) == {
        "imu implausible yaw rate": 1, "imu non-finite": 1, "imu out of order": 1,
        "odometry implausible speed": 1, "odometry implausible steering": 1,
        "fix out of order": 1, "fix stale": 1, "fix bad covariance": 2, "fix non-finite": 1,
    }
    after = loc.estimate()
    assert all(math.isfinite(v) for v in (after.x_m, after.y_m, after.theta_rad))
    assert "rejected 10 inputs" in after.status


def test_limits_must_be_positive_and_finite() -> None:
    with pytest.raises(ValueError, match="max_speed_m_s"):
        InputLimits(max_speed_m_s=0.0)
    with pytest.raises(ValueError, match="max_fix_age_s"):
        InputLimits(max_fix_age_s=math.inf)


@pytest.mark.parametrize("make", METHODS.values(), ids=METHODS.keys())
def test_a_sample_not_after_the_last_accepted_of_its_stream_is_rejected(make) -> None:
    """Online, messages come one by one: a duplicated or late IMU / odometry message is
    rejected and counted, never integrated backwards nor fused twice, per stream (an
    odometry sample at the last IMU sample's time is fine; one at the last odometry
    sample's time is not)."""
    loc = make()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    drive_constant(loc, 0.0, 100, speed=2.0)  # 1 s, last samples at t = 1.0
    before = loc.estimate()
    assert not loc.on_imu(ImuSample(1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))  # duplicate
    assert not loc.on_odometry(OdometrySample(1.0, 2.0, 0.0))  # duplicate
    assert not loc.on_imu(ImuSample(0.995, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))
    assert not loc.on_odometry(OdometrySample(0.99, 2.0, 0.0))
    after = loc.estimate()
    assert (after.t_s, after.x_m, after.y_m, after.theta_rad) == (
        before.t_s, before.x_m, before.y_m, before.theta_rad)
    assert dict(loc.rejected) == {"imu duplicated stamp": 1, "odometry duplicated stamp": 1,
                                  "imu out of order": 1, "odometry out of order": 1}
    assert loc.on_imu(ImuSample(1.01, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))
    assert loc.on_odometry(OdometrySample(1.01, 2.0, 0.0))  # the IMU's time: accepted
    loc.reset(pose_fix(0.0, 0.0, 0.0, t=0.0))  # a reset forgets the streams' last times
    assert loc.on_imu(ImuSample(0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))
    assert not loc.rejected
