"""The CAN's fix fusion as a unit: the dead-reckoning covariance between fixes, its gated
Kalman update, the shared update function and the odometry history."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from localizer.core.fix_fusion import FixAnchor, FixFusion, pose_covariance
from localizer.core.history import OdometryHistory
from localizer.core.kalman import gated_update
from localizer.core.params import FixFusionParams

BIAS_WALK = 1.9e-5
START = FixAnchor(0.0, 10.0, 20.0, 0.0, 0.0)


def _drive(fusion: FixFusion, steps: int, heading: float, speed: float = 4.0,
           start: tuple[float, float] = (0.0, 0.0), dt: float = 0.01) -> tuple[float, float]:
    """Straight steps along ``heading``; the odometry integral at the end."""
    x, y = start
    sx, sy = speed * dt * math.cos(heading), speed * dt * math.sin(heading)
    for _ in range(steps):
        fusion.predict(sx, sy, dt, moving=True)
        x, y = x + sx, y + sy
    return x, y


def _quiet() -> FixFusionParams:
    """No process noise beyond the carry: the covariance is F P_f F' exactly."""
    return dataclasses.replace(FixFusionParams(), heading_process_density=1e-12,
                               position_process_density=1e-12, scale_prior_sigma=1e-9,
                               scale_process_sigma_per_sqrt_m=1e-12)


def test_at_the_fix_the_covariance_is_the_fixes_own_with_the_bias_beside_it() -> None:
    fusion = FixFusion(FixFusionParams(), BIAS_WALK)
    cov = np.diag([0.04**2, 0.03**2, 0.01**2])
    fusion.reset(START, cov, bias_variance=1e-6)
    p = fusion.covariance((0.0, 0.0))
    assert np.allclose(p[:3, :3], pose_covariance(cov), rtol=0, atol=1e-15)
    assert p[3, 3] == pytest.approx(1e-6) and not p[3, :3].any()


def test_a_heading_error_turns_the_chord_across_the_track() -> None:
    # Driving L along x with a heading variance s^2: the cross-track variance is s^2 L^2
    # and its covariance with the heading s^2 L (theta turns the chord by theta * (-dy, dx)).
    fusion = FixFusion(_quiet(), 1e-12)
    s2 = math.radians(1.0) ** 2
    fusion.reset(START, np.diag([1e-10, 1e-10, s2]), bias_variance=1e-14)
    odo = _drive(fusion, 1000, heading=0.0)  # 40 m along x
    p = fusion.covariance(odo)
    assert p[1, 1] == pytest.approx(s2 * 40.0**2, rel=1e-6)
    assert p[1, 2] == pytest.approx(s2 * 40.0, rel=1e-6)
    assert p[0, 0] < 2e-8  # along the track: only the covariance floor of pose_covariance


def test_a_gyro_bias_error_moves_the_position_by_half_the_chord_of_a_heading_error() -> None:
    # At constant speed a bias b turns the heading by -b t, so after T the position is off
    # by b v T^2 / 2 across the track: the lever is the chord times T / 2.
    fusion = FixFusion(_quiet(), 1e-12)
    b2 = 1e-6
    fusion.reset(START, np.diag([1e-10, 1e-10, 1e-12]), bias_variance=b2)
    odo = _drive(fusion, 1000, heading=0.0, speed=4.0)  # T = 10 s, chord 40 m
    p = fusion.covariance(odo)
    assert math.sqrt(p[1, 1]) == pytest.approx(math.sqrt(b2) * 40.0 * 10.0 / 2.0, rel=1e-3)
    assert p[2, 3] == pytest.approx(-b2 * 10.0, rel=1e-6)  # heading -b T


def test_the_confidence_variance_is_the_trace_of_the_dead_reckoning_covariance() -> None:
    # position_variance is a scalar expansion (it runs at the odometry rate); it must stay
    # the position block's trace of the 4x4 covariance, also after a fix's update.
    fusion = FixFusion(FixFusionParams(), BIAS_WALK)
    fusion.reset(START, np.diag([0.01**2, 0.01**2, math.radians(0.5) ** 2]), 1e-5)
    odo = _drive(fusion, 500, heading=0.4)
    update = fusion.update(np.array([0.03, -0.02, 0.001]),
                           pose_covariance(np.diag([0.05**2, 0.05**2, math.radians(2.0) ** 2])),
                           odo, bias_variance=1e-5)
    assert update is not None
    fusion.restart(FixAnchor(5.0, 1.0, 2.0, *odo))
    odo = _drive(fusion, 700, heading=0.1, start=odo)
    full = fusion.covariance(odo)
    assert fusion.position_variance(odo) == pytest.approx(full[0, 0] + full[1, 1], rel=1e-9)


def test_a_fix_far_outside_both_uncertainties_is_gated_and_changes_nothing() -> None:
    fusion = FixFusion(FixFusionParams(), BIAS_WALK)
    fusion.reset(START, np.diag([0.01**2, 0.01**2, 1e-6]), 1e-6)
    odo = _drive(fusion, 100, heading=0.0)
    before = fusion.covariance(odo)
    fix_cov = pose_covariance(np.diag([0.05**2, 0.05**2, 1e-4]))
    assert fusion.update(np.array([1.5, 0.0, 0.0]), fix_cov, odo, 1e-6) is None
    assert np.array_equal(fusion.covariance(odo), before)


def test_a_fix_across_the_track_corrects_the_heading_through_their_correlation() -> None:
    fusion = FixFusion(FixFusionParams(), BIAS_WALK)
    fusion.reset(START, np.diag([0.01**2, 0.01**2, math.radians(1.0) ** 2]), 1e-8)
    odo = _drive(fusion, 1000, heading=0.0)  # 40 m along x
    fix_cov = pose_covariance(np.diag([0.02**2, 0.02**2, math.radians(5.0) ** 2]))
    update = fusion.update(np.array([0.0, 0.35, 0.0]), fix_cov, odo, 1e-8)
    assert update is not None
    _, move_y, turn, _ = update.correction
    # 0.35 m left after 40 m is a heading error of about +0.5 deg: the fix says so
    assert move_y == pytest.approx(0.35, rel=0.1)
    assert math.degrees(turn) == pytest.approx(math.degrees(0.35 / 40.0), rel=0.25)


def test_scale_is_learned_from_chords_of_the_fixes() -> None:
    fusion = FixFusion(FixFusionParams(), BIAS_WALK)
    fix_cov = pose_covariance(np.diag([0.03**2, 0.03**2, 1e-4]))
    fusion.reset(START, fix_cov, 1e-6)
    true_scale = 1.01  # the wheels read 1 % short
    scale, fix_x, odo = 1.0, START.x_m, (0.0, 0.0)
    for k in range(1, 41):
        # 12 m driven; the odometry integrates the wheels times the scale learned so far
        speed = 12.0 / 3.0 / true_scale * scale
        odo = _drive(fusion, 300, heading=0.0, speed=speed, start=odo)
        fix_x += 12.0
        scale = fusion.learn_scale(fix_x, START.y_m, fix_cov, odo) or scale
        fusion.restart(FixAnchor(k * 3.0, fix_x, START.y_m, *odo))
    assert scale == pytest.approx(true_scale, rel=1e-3)


# ---------------------------------------------------------------------- gated_update
def _random_spd(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


@pytest.mark.parametrize("seed", range(5))
def test_the_joseph_and_the_standard_form_are_the_same_posterior(seed: int) -> None:
    rng = np.random.default_rng(seed)
    P, R = _random_spd(rng, 5), _random_spd(rng, 3)
    nu = rng.normal(size=3)
    joseph = gated_update(P, nu, R, math.inf, form="joseph")
    standard = gated_update(P, nu, R, math.inf, form="standard")
    assert joseph is not None and standard is not None
    assert np.allclose(joseph.covariance, standard.covariance, atol=1e-12)
    # against the textbook formulas with H written out
    H = np.hstack([np.eye(3), np.zeros((3, 2))])
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    assert np.allclose(joseph.gain, K, atol=1e-12)
    assert np.allclose(joseph.correction, K @ nu, atol=1e-12)
    assert np.allclose(joseph.covariance, (np.eye(5) - K @ H) @ P, atol=1e-12)


def test_the_gate_is_the_normalized_innovation_squared() -> None:
    P, R = np.eye(3) * 0.5, np.eye(3) * 0.5  # S = I: the NIS is |nu|^2
    nu = np.array([2.0, 2.0, 2.0])
    assert gated_update(P, nu, R, 12.0 - 1e-9) is None
    accepted = gated_update(P, nu, R, 12.0 + 1e-9)
    assert accepted is not None and accepted.nis == pytest.approx(12.0)


# ---------------------------------------------------------------------- OdometryHistory
def test_the_history_is_exact_at_its_samples_and_linear_between() -> None:
    h = OdometryHistory(2.0)
    h.reset(0.0, (0.0, 0.0))
    h.append(0.1, (1.0, 10.0))
    h.append(0.2, (3.0, 10.0))
    assert h.at(0.1) == (1.0, 10.0)
    assert h.at(0.15) == pytest.approx((2.0, 10.0))
    assert h.at(0.5) == (3.0, 10.0)  # at or after the newest: the newest
    assert h.at(-0.01) is None  # before the oldest


def test_the_history_keeps_one_sample_beyond_its_horizon() -> None:
    h = OdometryHistory(1.0)
    h.reset(0.0, (0.0,))
    for k in range(1, 31):
        h.append(0.1 * k, (float(k),))
    assert h.oldest_t_s < 3.0 - 1.0 <= h.oldest_t_s + 0.1 + 1e-12
    assert h.at(2.0) == pytest.approx((20.0,))


def test_an_angle_component_interpolates_the_short_way_round() -> None:
    h = OdometryHistory(2.0, angle_components=(0,))
    h.reset(0.0, (math.pi - 0.1,))
    h.append(1.0, (-math.pi + 0.1,))
    assert abs(h.at(0.5)[0]) == pytest.approx(math.pi)
    with pytest.raises(ValueError, match="horizon_s"):
        OdometryHistory(0.0)
