"""Velocity fusion (seed section 2.2) and the odometry-scale estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from localizer.core.motion import OdometryScaleEstimator, VelocityFusion
from localizer.core.params import VelocityFusionParams

DT = 0.01


def test_gyro_bias_is_learned_at_standstill() -> None:
    rng = np.random.default_rng(7)
    fusion = VelocityFusion(VelocityFusionParams())
    bias = 0.004  # 0.23 deg/s
    sigma = 1.7e-4 / math.sqrt(DT)
    for k in range(1, 2001):  # 20 s at rest
        t = k * DT
        fusion.on_imu(t, bias + rng.normal(0.0, sigma), rng.normal(0.0, 0.02))
        fusion.on_odometry(t, 0.0, rng.normal(0.0, 0.003))
    assert fusion.gyro_bias_rad_s == pytest.approx(bias, abs=2e-4)
    assert abs(fusion.velocity().omega_rad_s) < 1e-3  # the gyro's white noise, filtered


def test_wheel_slip_burst_is_not_fused() -> None:
    rng = np.random.default_rng(8)
    fusion = VelocityFusion(VelocityFusionParams())
    worst = 0.0
    flagged = 0
    for k in range(1, 1001):
        t = k * DT
        spinning = 3.0 <= t < 4.5
        wheel = 5.0 * (1.25 if spinning else 1.0) + rng.normal(0.0, 0.02)
        fusion.on_imu(t, rng.normal(0.0, 1e-3), rng.normal(0.0, 0.02))  # constant speed
        fusion.on_odometry(t, wheel, 0.0)
        if t > 1.0:
            worst = max(worst, abs(fusion.speed_m_s - 5.0))
        flagged += fusion.slipping and spinning
    assert worst < 0.05  # 1 % of the speed, while the wheels read 25 % high for 1.5 s
    assert flagged > 140
    assert not fusion.slipping  # and it trusts the wheels again afterwards


def test_locked_wheels_in_a_turn_teach_no_gyro_bias() -> None:
    """Wheels locked for 4 s in a 0.1 rad/s turn read 0 m/s: once the coast limit passes,
    the filter believes them, but the bicycle model's omega = 0 disagrees with the gyro by
    far more than its noise, so it is gated out and the turn is not learned as bias."""
    rng = np.random.default_rng(9)
    fusion = VelocityFusion(VelocityFusionParams())
    L, omega = VelocityFusionParams().wheelbase_m, 0.1
    steer = math.atan(omega * L / 5.0)
    for k in range(1, 2001):  # 20 s at 5 m/s in the turn, wheels locked from 8 s to 12 s
        t = k * DT
        fusion.on_imu(t, omega + rng.normal(0.0, 1e-3), rng.normal(0.0, 0.02))
        fusion.on_odometry(t, 0.0 if 8.0 <= t < 12.0 else 5.0, steer)
    assert fusion.model_rejections > 50
    assert abs(fusion.gyro_bias_rad_s) < 2e-3  # not the 0.1 rad/s turn rate
    assert fusion.velocity().omega_rad_s == pytest.approx(omega, abs=2e-3)


def test_bicycle_model_gives_the_yaw_rate_without_a_gyro() -> None:
    params = VelocityFusionParams()
    fusion = VelocityFusion(params)
    steering = 0.1
    for k in range(1, 501):
        fusion.on_odometry(k * DT, 4.0, steering)
    assert fusion.velocity().omega_rad_s == pytest.approx(
        4.0 * math.tan(steering) / params.wheelbase_m, rel=1e-3
    )


def test_lateral_velocity_of_an_origin_ahead_of_the_rear_axle() -> None:
    fusion = VelocityFusion(VelocityFusionParams(reference_ahead_of_rear_axle_m=1.5))
    for k in range(1, 301):
        t = k * DT
        fusion.on_imu(t, 0.2, 0.0)
        fusion.on_odometry(t, 3.0, math.atan(3.0 * 0.2 / 3.0))
    u = fusion.velocity()
    assert u.v_y_m_s == pytest.approx(1.5 * u.omega_rad_s, rel=1e-12)
    assert u.omega_rad_s == pytest.approx(0.2, abs=1e-3)


def test_odometry_scale_is_learned_from_fix_chords() -> None:
    rng = np.random.default_rng(9)
    estimator = OdometryScaleEstimator(0.02, 2e-5, 10.0, 0.05)
    true_scale = 1.0 / 1.01  # the wheels read 1 % long
    for _ in range(6):
        estimator.travel(50.0)
        odometry = 50.0 / true_scale * estimator.scale  # what the scaled odometry integrates
        fixed = 50.0 + rng.normal(0.0, math.sqrt(2.0) * 0.05)
        assert estimator.update(fixed, odometry, math.sqrt(2.0) * 0.05)
    assert estimator.scale == pytest.approx(true_scale, rel=0.002)
    assert estimator.relative_sigma < 0.002
    assert not estimator.update(5.0, 5.2, 0.05)  # too short a chord
    assert not estimator.update(60.0, 50.0, 0.05)  # a 20 % mismatch is not a scale error
    assert estimator.updates == 6


def test_a_bias_correction_from_outside_moves_the_yaw_rate_with_it() -> None:
    # Driving at 5 m/s, the gyro fixes omega + b_g and the bicycle model, at speed, little
    # else: a correction of b_g from the CAN's fixes that left omega where it was would
    # slide along what they cannot tell apart (the bias ran on to 3x the step, and omega
    # showed a turn that is not there).
    fusion = VelocityFusion(VelocityFusionParams())
    t = 0.0
    for _ in range(2000):
        t += DT
        fusion.on_imu(t, 0.0, 0.0)
        fusion.on_odometry(t, 5.0, 0.0)
    before = fusion.gyro_bias_rad_s
    fusion.correct_gyro_bias(1e-3, 0.5 * fusion.gyro_bias_variance)
    assert fusion.gyro_bias_rad_s - before == pytest.approx(1e-3, rel=1e-9)
    for _ in range(1000):
        t += DT
        fusion.on_imu(t, 0.0, 0.0)
        fusion.on_odometry(t, 5.0, 0.0)
    assert 0.5e-3 <= fusion.gyro_bias_rad_s - before <= 1.05e-3
    assert abs(fusion.velocity().omega_rad_s + (fusion.gyro_bias_rad_s - before)) < 1e-4


def test_odometry_scale_from_noisy_fixes_is_unbiased() -> None:
    # Fixes a few metres from a plate are off by decimetres along the line of sight: a
    # chord of 12 m between two of them is known to 0.5 m. Filtering log(ratio) would
    # settle σ² / (2 L²) = 0.09 % short (a drift of 1 mm per metre); the ratio must not.
    rng = np.random.default_rng(4)
    estimator = OdometryScaleEstimator(0.02, 0.0, 10.0, 0.2)
    true_scale, chord, sigma = 1.007, 12.0, 0.5
    for _ in range(100_000):  # the mean of 1e5 ratios is good to 0.013 %
        odometry = chord / true_scale * estimator.scale
        assert estimator.update(chord + rng.normal(0.0, sigma), odometry, sigma)
    assert estimator.scale == pytest.approx(true_scale, abs=4e-4)


@pytest.mark.parametrize(("field", "value"), [("wheelbase_m", 0.0), ("slip_gate_sigma", -1.0),
                                              ("gyro_noise_density", math.inf)])
def test_nonsense_parameters_are_rejected_by_name(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        VelocityFusionParams(**{field: value})
