"""Head-direction (HD) cell model: seed Eq. 1 and Appendix A.

Appendix A's equations are numbered in order of appearance (the paper's extracted text drops
the numbers; its own reference to "Equation (A2)" for delta_i fixes the count): A1 cosine
tuning, A2 preferred directions, A3 omega_reg, A4 the kinematic gate, A5 the cost J, A6 the
fused direction, A7 Delta d_i, A8 omega_correct.

N cells with preferred directions delta_i = 2 pi i / N (seed Eq. A2). Activation (seed Eq. 1)::

    theta_i(t) = cos(phi_hat - delta_i) * exp(-(omega - omega_opt)^2 / (2 sigma_omega^2))
                 * (1 - beta * omega_corr)

How the paper's loosely defined terms are read here:

* ``phi_hat = phi_IMU + K1 (phi_odom - phi_IMU) + K2 (phi_traj - phi_IMU)`` (seed Eq. A6),
  all differences circular. ``phi_IMU`` and ``phi_odom`` are the heading propagated from the
  localizer's previous estimate over one network step by the bias-corrected gyro and by the
  steering kinematics (v tan(alpha) / L); the velocity filter already fuses both *rates* for
  path integration, so here they only vote on the short-term direction and cannot drag the
  heading away over a long run. ``phi_traj`` is the mapped roadway direction at the current
  estimate (the branch within 90 degrees of the estimate, so reversing works); without a
  roadway reference the K2 term is off.
* ``omega_opt`` minimizes seed Eq. A5,
  ``J = int lambda1 |p - p_ref|^2 + lambda2 (phi - phi_ref)^2 + lambda3 omega^2``, over a
  receding horizon, linearized about the reference (a small least-squares problem; only the
  first turn rate is used). The reference is the roadway centreline shifted sideways to pass
  through the current estimate: tracking the centreline itself would call every lane offset an
  error. Without a reference ``omega_opt = omega`` and the kinematic gate is 1.
* ``omega_corr = k_c * d/dt |phi_hat - phi_global|`` (seed Eq. A8) with ``phi_global`` the
  heading of the last absolute fix propagated by the gyro. The factor
  ``1 - beta * omega_corr`` is clipped to [0, 1]: a direction estimate that is running away
  from the global reference drives the network less; one that converges keeps full strength.
* ``omega_reg = eta_omega * mean_i theta_i * (delta_i - phi)`` (seed Eq. A3), the population
  mean so that its gain does not grow with N; for cosine tuning it equals
  ``eta_omega * gates * sin(phi_hat - phi)``.
* ``Delta d_i = eta_d * int v theta_i dtau`` (seed Eq. A7) is accumulated per cell; its
  population vector is the HD population's own dead-reckoned displacement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from localizer.core.params import HeadDirectionParams
from localizer.errors import MapError
from localizer.types import FloatArray, RoadwayReference, wrap_angle

_TWO_PI = 2.0 * math.pi


def preferred_directions(n_cells: int) -> FloatArray:
    """delta_i = 2 pi i / N for i = 1..N (seed Eq. A2)."""
    return _TWO_PI * np.arange(1, n_cells + 1) / n_cells


def fused_direction(
    phi_imu: float, phi_odom: float, phi_traj: float | None, k1: float, k2: float
) -> float:
    """phi_hat of seed Eq. A6 with circular differences; the K2 term is off without phi_traj."""
    phi = phi_imu + k1 * wrap_angle(phi_odom - phi_imu)
    if phi_traj is not None:
        phi += k2 * wrap_angle(phi_traj - phi_imu)
    return wrap_angle(phi)


def kinematic_gate(omega: float, omega_opt: float, sigma_omega: float) -> float:
    """exp(-(omega - omega_opt)^2 / (2 sigma_omega^2)) of seed Eq. 1 / Eq. A4."""
    return math.exp(-((omega - omega_opt) ** 2) / (2.0 * sigma_omega**2))


def correction_gate(omega_corr: float, beta: float) -> float:
    """The drift-correction factor 1 - beta * omega_corr of seed Eq. 1, clipped to [0, 1]."""
    return min(1.0, max(0.0, 1.0 - beta * omega_corr))


def activation(phi_hat: float, preferred: FloatArray, gain: float) -> FloatArray:
    """Cosine tuning of seed Eq. A1 scaled by the product of the gates of seed Eq. 1."""
    return gain * np.cos(phi_hat - preferred)


def population_vector(activity: FloatArray, preferred: FloatArray) -> float:
    """Heading decoded from the population: atan2(sum theta_i sin delta_i, sum theta_i cos)."""
    return math.atan2(float(activity @ np.sin(preferred)), float(activity @ np.cos(preferred)))


def regulation_rate(
    activity: FloatArray, preferred: FloatArray, phi: float, eta_omega: float
) -> float:
    """omega_reg of seed Eq. A3 (population mean, circular differences) [rad/s]."""
    diff = wrap_angle(preferred - phi)
    return eta_omega * float(activity @ diff) / activity.shape[0]


@dataclass(frozen=True, slots=True)
class RoadwayPoint:
    """The roadway reference where it passes closest to a query point."""

    s_m: float  # arc length of the closest point
    distance_m: float  # from the query point to the reference
    heading_rad: float  # roadway direction there, on the branch of the travel direction
    direction: int  # +1: the query heading runs along increasing s; -1: against it


class RoadwayTracker:
    """Closest-point queries on a RoadwayReference (KD-tree on the samples, then the segment)."""

    def __init__(self, reference: RoadwayReference) -> None:
        s = np.asarray(reference.s_m, dtype=float)
        xy = np.asarray(reference.xy_m, dtype=float)
        heading = np.asarray(reference.heading_rad, dtype=float)
        n = s.shape[0]
        if s.ndim != 1 or n < 2 or xy.shape != (n, 2) or heading.shape != (n,):
            raise MapError(
                f"RoadwayReference: need s_m (n,), xy_m (n, 2), heading_rad (n,) with n >= 2;"
                f" got {s.shape}, {xy.shape}, {heading.shape}"
            )
        if not (np.isfinite(s).all() and np.isfinite(xy).all() and np.isfinite(heading).all()):
            raise MapError("RoadwayReference: non-finite values in s_m, xy_m or heading_rad")
        if not (np.diff(s) > 0.0).all():
            raise MapError("RoadwayReference: s_m must increase strictly")
        self._s, self._xy, self._heading = s, xy, heading
        self._curvature = np.gradient(heading, s)
        self._tree = cKDTree(xy)
        self._last_index = -1

    _LOCAL = 24  # samples either side of the previous answer searched before the KD-tree

    def _nearest_index(self, x_m: float, y_m: float) -> int:
        """Nearest sample: a local search around the previous answer, else the KD-tree."""
        last, n = self._last_index, self._s.shape[0]
        if last >= 0:
            lo, hi = max(0, last - self._LOCAL), min(n, last + self._LOCAL + 1)
            window = self._xy[lo:hi]
            d2 = (window[:, 0] - x_m) ** 2 + (window[:, 1] - y_m) ** 2
            k = int(np.argmin(d2))
            interior = (k > 0 or lo == 0) and (k < hi - lo - 1 or hi == n)
            if interior:
                self._last_index = lo + k
                return self._last_index
        _, index = self._tree.query((x_m, y_m))
        self._last_index = int(index)
        return self._last_index

    def closest(self, x_m: float, y_m: float, heading_rad: float) -> RoadwayPoint:
        """The reference point closest to (x, y), with the direction branch nearest heading."""
        index = self._nearest_index(x_m, y_m)
        best = (math.inf, 0.0)
        for i0 in (index - 1, index):
            if i0 < 0 or i0 + 1 >= self._s.shape[0]:
                continue
            a, b = self._xy[i0], self._xy[i0 + 1]
            seg = b - a
            t = float(np.clip(((x_m - a[0]) * seg[0] + (y_m - a[1]) * seg[1]) / (seg @ seg), 0, 1))
            dist = math.hypot(x_m - a[0] - t * seg[0], y_m - a[1] - t * seg[1])
            if dist < best[0]:
                best = (dist, self._s[i0] + t * (self._s[i0 + 1] - self._s[i0]))
        distance, s = best
        road = float(np.interp(s, self._s, self._heading))
        direction = 1 if abs(wrap_angle(road - heading_rad)) <= 0.5 * math.pi else -1
        if direction < 0:
            road += math.pi
        return RoadwayPoint(s, distance, wrap_angle(road), direction)

    def curvature_at(self, s_m: FloatArray) -> FloatArray:
        """Curvature d(heading)/ds [1/m] at arc lengths (clamped to the reference's ends)."""
        return np.interp(s_m, self._s, self._curvature)


@lru_cache(maxsize=8)
def _tracking_matrices(m: int, dt: float) -> tuple[np.ndarray, ...]:
    """Constant matrices of the linearized tracking problem (see ``optimal_turn_rate``)."""
    lower = np.tril(np.ones((m, m)))
    L = dt * lower  # e_phi[1..M] = a + L omega
    ZL = np.vstack((np.zeros((1, m)), L[:-1]))  # one-step delay: e_phi[0..M-1]
    CZL = lower @ ZL  # e_y[1..M] = v dt (lower @ e_phi_prev_free + CZL omega)
    return lower, L, CZL.T @ CZL, CZL.T @ lower, L.T @ L


def optimal_turn_rate(
    heading_error_rad: float,
    reference_rate_rad_s: FloatArray,
    speed_m_s: float,
    params: HeadDirectionParams,
) -> float:
    """omega_opt: first turn rate of the receding-horizon tracking problem of seed Eq. A5.

    Linearized error dynamics over M steps of dt = T / M, starting on the (laterally shifted)
    reference with heading error e0 = phi - phi_ref::

        e_phi[k+1] = e_phi[k] + (omega[k] - r[k]) dt      (r: the reference's turn rate)
        e_y[k+1]   = e_y[k] + v e_phi[k] dt

    minimize sum_k (lambda1 e_y^2 + lambda2 e_phi^2 + lambda3 omega^2) dt, a least-squares
    problem in omega[0..M-1] solved by its normal equations.
    """
    m = params.horizon_steps
    dt = params.horizon_s / m
    _, L, g_y, h_y, g_phi = _tracking_matrices(m, dt)
    a = heading_error_rad - dt * np.cumsum(np.asarray(reference_rate_rad_s, dtype=float))
    phi_prev_free = np.concatenate(([heading_error_rad], a[:-1]))
    vdt2 = (speed_m_s * dt) ** 2
    lhs = params.lambda1 * vdt2 * g_y + params.lambda2 * g_phi + params.lambda3 * np.eye(m)
    rhs = -(params.lambda1 * vdt2 * (h_y @ phi_prev_free) + params.lambda2 * (L.T @ a))
    return float(np.linalg.solve(lhs, rhs)[0])


@dataclass(frozen=True, slots=True)
class HeadDirectionState:
    """One update of the HD population."""

    activity: FloatArray  # theta_i^HD of seed Eq. 1, one per preferred direction
    phi_hat_rad: float  # fused direction of seed Eq. A6
    decoded_rad: float  # population-vector heading
    omega_opt_rad_s: float  # of seed Eq. A5
    omega_corr: float  # k_c d/dt |phi_hat - phi_global| of seed Eq. A8 [-]
    kinematic_gate: float  # exp(-(omega - omega_opt)^2 / (2 sigma_omega^2))
    correction_gate: float  # clip(1 - beta omega_corr, 0, 1)
    omega_reg_rad_s: float  # speed-balance regulation of seed Eq. A3
    phi_traj_rad: float | None  # roadway direction used, None without a usable reference


class HeadDirectionCells:
    """The HD population, updated once per network step (see the module docstring)."""

    def __init__(
        self, params: HeadDirectionParams, roadway: RoadwayReference | None = None
    ) -> None:
        self.params = params
        self.preferred = preferred_directions(params.n_cells)
        self._tracker = RoadwayTracker(roadway) if roadway is not None else None
        self.displacement_per_direction_m = np.zeros(params.n_cells)
        self._previous_global_gap: float | None = None

    def reset(self) -> None:
        """Forget the drift-correction history and the accumulated displacements."""
        self.displacement_per_direction_m[:] = 0.0
        self._previous_global_gap = None

    def restart_drift_correction(self) -> None:
        """The global reference jumped (a new fix): its rate is undefined across the jump."""
        self._previous_global_gap = None

    def update(
        self,
        *,
        phi_imu: float,
        phi_odom: float,
        x_m: float,
        y_m: float,
        omega_rad_s: float,
        speed_m_s: float,
        phi_global: float | None,
        dt_s: float,
    ) -> HeadDirectionState:
        """Population activity for the current step (seed Eq. 1) and its by-products."""
        p = self.params
        phi_traj = None
        omega_opt = omega_rad_s
        if self._tracker is not None:
            road = self._tracker.closest(x_m, y_m, phi_imu)
            if road.distance_m <= p.max_reference_distance_m:
                phi_traj = road.heading_rad
                step = p.horizon_s / p.horizon_steps
                ahead = road.s_m + road.direction * speed_m_s * step * np.arange(p.horizon_steps)
                rate = self._tracker.curvature_at(ahead) * road.direction * speed_m_s
                omega_opt = optimal_turn_rate(wrap_angle(phi_imu - phi_traj), rate, speed_m_s, p)
        phi_hat = fused_direction(phi_imu, phi_odom, phi_traj, p.k1, p.k2)
        omega_corr = 0.0
        if phi_global is not None:
            gap = abs(wrap_angle(phi_hat - phi_global))
            if self._previous_global_gap is not None and dt_s > 0.0:
                omega_corr = p.k_c * (gap - self._previous_global_gap) / dt_s
            self._previous_global_gap = gap
        gate_kin = kinematic_gate(omega_rad_s, omega_opt, p.sigma_omega)
        gate_corr = correction_gate(omega_corr, p.beta)
        gain = gate_kin * gate_corr
        activity = activation(phi_hat, self.preferred, gain)
        self.displacement_per_direction_m += p.eta_d * speed_m_s * dt_s * activity
        return HeadDirectionState(
            activity=activity,
            phi_hat_rad=phi_hat,
            decoded_rad=population_vector(activity, self.preferred) if gain > 1e-12 else phi_hat,
            omega_opt_rad_s=omega_opt,
            omega_corr=omega_corr,
            kinematic_gate=gate_kin,
            correction_gate=gate_corr,
            omega_reg_rad_s=regulation_rate(activity, self.preferred, phi_imu, p.eta_omega),
            phi_traj_rad=phi_traj,
        )

    def population_displacement_m(self) -> tuple[float, float]:
        """Displacement (x, y) read out of Delta d_i by population vector (2/N sum, seed A6)."""
        scale = 2.0 / self.params.n_cells
        d = self.displacement_per_direction_m
        return (
            scale * float(d @ np.cos(self.preferred)),
            scale * float(d @ np.sin(self.preferred)),
        )
