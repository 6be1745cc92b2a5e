"""Head-direction cell model (seed Eq. 1, Appendix A)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from localizer.core.hd_cells import (
    HeadDirectionCells,
    RoadwayTracker,
    correction_gate,
    fused_direction,
    kinematic_gate,
    optimal_turn_rate,
    population_vector,
    preferred_directions,
    regulation_rate,
)
from localizer.core.params import HeadDirectionParams
from localizer.errors import MapError
from localizer.types import RoadwayReference, wrap_angle


def _straight_road(heading: float = 0.3, length: float = 200.0) -> RoadwayReference:
    s = np.arange(0.0, length, 0.5)
    xy = np.column_stack((s * math.cos(heading), s * math.sin(heading)))
    return RoadwayReference(s, xy, np.full_like(s, heading))


def test_preferred_directions_follow_eq_a2() -> None:
    delta = preferred_directions(8)
    assert delta == pytest.approx(2.0 * math.pi * np.arange(1, 9) / 8)


@pytest.mark.parametrize("phi", [0.0, 1.0, math.pi - 1e-3, -math.pi + 1e-3, -2.5])
def test_population_vector_decodes_the_fused_direction_exactly(phi: float) -> None:
    delta = preferred_directions(64)
    activity = 0.37 * np.cos(phi - delta)  # any gate value scales, never biases
    assert wrap_angle(population_vector(activity, delta) - phi) == pytest.approx(0.0, abs=1e-12)


def test_fused_direction_is_circular_across_pi() -> None:
    phi = fused_direction(math.pi - 0.01, -math.pi + 0.01, None, k1=0.5, k2=0.3)
    assert abs(wrap_angle(phi - math.pi)) < 1e-12  # halfway is pi, not 0
    with_traj = fused_direction(0.0, 0.0, 0.1, k1=0.4, k2=0.3)
    assert with_traj == pytest.approx(0.03)


def test_gates() -> None:
    assert kinematic_gate(0.2, 0.2, 0.15) == 1.0
    assert kinematic_gate(0.35, 0.2, 0.15) == pytest.approx(math.exp(-0.5))
    assert correction_gate(0.5, 0.8) == pytest.approx(0.6)
    assert correction_gate(2.0, 0.8) == 0.0  # clipped at 0: never a negative activation
    assert correction_gate(-1.0, 0.8) == 1.0  # converging keeps full strength


def test_regulation_rate_is_the_sine_of_the_direction_error() -> None:
    # (delta_i - phi) jumps by 2 pi opposite phi, where the cosine is -1: the literal sum of
    # seed Eq. A3 carries an O(pi / N) sampling error there, so use a dense population.
    delta = preferred_directions(720)
    for error in (0.05, -0.4, 1.2):
        activity = np.cos(0.7 + error - delta)
        assert regulation_rate(activity, delta, 0.7, 2.0) == pytest.approx(
            2.0 * math.sin(error), abs=2.0 * 2.0 * math.pi / 720
        )


def _brute_force_first_turn_rate(e0: float, rate: np.ndarray, v: float,
                                 p: HeadDirectionParams) -> float:
    m = p.horizon_steps
    dt = p.horizon_s / m

    def cost(omega: np.ndarray) -> float:
        e_phi, e_y, total = e0, 0.0, 0.0
        for k in range(m):
            e_y += v * e_phi * dt
            e_phi += (omega[k] - rate[k]) * dt
            total += (p.lambda1 * e_y**2 + p.lambda2 * e_phi**2 + p.lambda3 * omega[k] ** 2) * dt
        return total

    return float(minimize(cost, np.zeros(m), method="BFGS", options={"gtol": 1e-12}).x[0])


@pytest.mark.parametrize(("e0", "rate_value", "speed"), [(0.0, 0.0, 5.0), (0.05, 0.0, 5.0),
                                                         (-0.02, 0.2, 3.0), (0.1, -0.1, 1.0)])
def test_optimal_turn_rate_solves_the_tracking_problem(e0: float, rate_value: float,
                                                       speed: float) -> None:
    p = HeadDirectionParams()
    rate = np.full(p.horizon_steps, rate_value)
    omega_opt = optimal_turn_rate(e0, rate, speed, p)
    assert omega_opt == pytest.approx(_brute_force_first_turn_rate(e0, rate, speed, p), abs=1e-5)


def test_optimal_turn_rate_steers_back_toward_the_reference() -> None:
    p = HeadDirectionParams()
    zero = np.zeros(p.horizon_steps)
    assert optimal_turn_rate(0.0, zero, 5.0, p) == pytest.approx(0.0, abs=1e-12)
    assert optimal_turn_rate(0.05, zero, 5.0, p) < 0.0  # pointing left: turn right
    assert optimal_turn_rate(0.0, np.full(p.horizon_steps, 0.2), 5.0, p) > 0.1  # follow a bend


def test_roadway_direction_uses_the_branch_of_travel() -> None:
    tracker = RoadwayTracker(_straight_road(0.3))
    ahead = tracker.closest(50.0, 16.0, 0.25)
    assert ahead.direction == 1 and ahead.heading_rad == pytest.approx(0.3)
    back = tracker.closest(50.0, 16.0, 0.3 + math.pi - 0.1)
    assert back.direction == -1 and wrap_angle(back.heading_rad - 0.3 - math.pi) == pytest.approx(0)
    far_jump = tracker.closest(10.0, 3.0, 0.3)  # far from the previous answer: KD-tree path
    assert far_jump.s_m == pytest.approx(math.hypot(10.0, 3.0) * math.cos(0.3 - math.atan2(3, 10)),
                                         abs=1e-9)


def test_hd_population_with_and_without_a_reference() -> None:
    p = HeadDirectionParams()
    cells = HeadDirectionCells(p, _straight_road(0.3))
    state = cells.update(phi_imu=0.25, phi_odom=0.25, x_m=50.0, y_m=15.5, omega_rad_s=0.0,
                         speed_m_s=5.0, phi_global=None, dt_s=0.1)
    assert state.phi_traj_rad == pytest.approx(0.3)
    assert state.phi_hat_rad == pytest.approx(0.25 + p.k2 * 0.05)
    assert state.decoded_rad == pytest.approx(state.phi_hat_rad, abs=1e-12)
    off_map = cells.update(phi_imu=0.25, phi_odom=0.25, x_m=50.0, y_m=60.0, omega_rad_s=0.0,
                           speed_m_s=5.0, phi_global=None, dt_s=0.1)
    assert off_map.phi_traj_rad is None and off_map.kinematic_gate == 1.0
    bare = HeadDirectionCells(p)
    state = bare.update(phi_imu=1.0, phi_odom=1.1, x_m=0.0, y_m=0.0, omega_rad_s=0.3,
                        speed_m_s=2.0, phi_global=None, dt_s=0.1)
    assert state.phi_hat_rad == pytest.approx(1.0 + p.k1 * 0.1)
    assert state.omega_opt_rad_s == 0.3 and state.kinematic_gate == 1.0


def test_drift_correction_damps_a_direction_running_away_from_the_global_reference() -> None:
    cells = HeadDirectionCells(HeadDirectionParams())
    kwargs = {"x_m": 0.0, "y_m": 0.0, "omega_rad_s": 0.0, "speed_m_s": 1.0, "dt_s": 0.1}
    cells.update(phi_imu=0.0, phi_odom=0.0, phi_global=0.0, **kwargs)
    running = cells.update(phi_imu=0.05, phi_odom=0.05, phi_global=0.0, **kwargs)
    assert running.omega_corr == pytest.approx(0.5)  # k_c * 0.05 rad / 0.1 s
    assert running.correction_gate == pytest.approx(1.0 - 0.8 * 0.5)
    back = cells.update(phi_imu=0.02, phi_odom=0.02, phi_global=0.0, **kwargs)
    assert back.correction_gate == 1.0


def test_population_displacement_is_the_path_integral_along_phi_hat() -> None:
    cells = HeadDirectionCells(HeadDirectionParams())
    for k in range(100):
        phi = 0.01 * k
        cells.update(phi_imu=phi, phi_odom=phi, x_m=0.0, y_m=0.0, omega_rad_s=0.0,
                     speed_m_s=2.0, phi_global=None, dt_s=0.1)
    expected = (sum(0.2 * math.cos(0.01 * k) for k in range(100)),
                sum(0.2 * math.sin(0.01 * k) for k in range(100)))
    assert cells.population_displacement_m() == pytest.approx(expected, rel=1e-9)


def test_malformed_roadway_reference_is_a_map_error() -> None:
    s = np.array([0.0, 1.0, 1.0])
    with pytest.raises(MapError, match="increase strictly"):
        RoadwayTracker(RoadwayReference(s, np.zeros((3, 2)), np.zeros(3)))
    with pytest.raises(MapError, match="xy_m"):
        RoadwayTracker(RoadwayReference(np.arange(3.0), np.zeros((2, 2)), np.zeros(3)))


@pytest.mark.parametrize(("field", "value"), [("n_cells", 4), ("sigma_omega", 0.0),
                                              ("k1", 0.8), ("lambda3", 0.0)])
def test_nonsense_parameters_are_rejected_by_name(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        HeadDirectionParams(**{field: value})
