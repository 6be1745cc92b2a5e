"""EKF baselines: IMU + wheel odometry dead reckoning (the seed's Table 2 baseline row),
and the same filter taking the sign fixes the paper's method gets.

State ``(x, y, theta, k, b)``: planar pose, the odometry scale k (v_true = k v) and the
residual yaw-rate bias b the velocity filter leaves (omega_true = omega - b). Predict (per
input sample, with u from the shared velocity fusion):

    theta' = theta + (omega - b) dt
    x' = x + k v dt cos(mid),  y' = y + k v dt sin(mid),  mid = theta + (omega - b) dt / 2
    P' = F P F^T + G Q G^T

with white speed and yaw-rate noise, and random walks on k (per metre) and b (per
second). A fix updates (x, y, theta) with its own covariance after a chi-square gate; k
and b become observable from consecutive fixes. Without fixes this is plain dead
reckoning, whose covariance honestly grows with the bias and scale uncertainty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from localizer.baselines.common import FusedOdometryBase
from localizer.core.history import OdometryHistory
from localizer.core.inputs import InputLimits
from localizer.core.kalman import CHI2_3DOF_999, gated_update
from localizer.core.params import VelocityFusionParams
from localizer.types import PoseFix, wrap_angle


@dataclass(frozen=True, slots=True)
class EkfParams:
    """Noise model of the pose EKF; the sensor figures match VelocityFusionParams."""

    speed_sigma_m_s: float = 0.03  # [m/s] white speed error (wheel-speed noise); here
    yaw_rate_sigma_rad_s: float = 0.002  # [rad/s] white yaw-rate error after fusion; here
    yaw_bias_prior_sigma: float = 3e-4  # [rad/s] residual bias after the fusion's own; here
    yaw_bias_walk: float = 1.9e-5  # [rad/s^2/sqrt(Hz)] bias random walk; ADIS16448 (EuRoC)
    scale_prior_sigma: float = 0.02  # odometry scale prior (2 %); here
    scale_walk_per_sqrt_m: float = 1e-4  # scale random walk per sqrt(m) travelled; here
    fix_gate_chi2: float = CHI2_3DOF_999  # chi-square gate on fixes, as the CAN's; here

    def __post_init__(self) -> None:
        for name in self.__slots__:
            if not getattr(self, name) > 0:
                raise ValueError(f"EkfParams.{name} must be > 0, got {getattr(self, name)}")


class OdometryEkf(FusedOdometryBase):
    """Dead reckoning EKF; with ``use_fixes=True`` it also fuses absolute pose fixes."""

    def __init__(
        self,
        params: EkfParams | None = None,
        velocity: VelocityFusionParams | None = None,
        *,
        use_fixes: bool = False,
        limits: InputLimits | None = None,
    ) -> None:
        super().__init__(velocity, limits)
        self.params = params if params is not None else EkfParams()
        self.use_fixes = use_fixes
        self.name = "ekf_fixes" if use_fixes else "dead_reckoning"
        self.fixes_used = 0
        self.fixes_gated = 0

    def _reset_state(self, initial: PoseFix) -> None:
        self.x = np.array([initial.x_m, initial.y_m, initial.theta_rad, 1.0, 0.0])
        self.P = np.zeros((5, 5))
        self.P[:3, :3] = np.asarray(initial.covariance, dtype=float)
        self.P[3, 3] = self.params.scale_prior_sigma**2
        self.P[4, 4] = self.params.yaw_bias_prior_sigma**2
        # (x, y, theta) after each prediction, for fixes that arrive late
        self._history = OdometryHistory(self._screen.limits.max_fix_age_s)
        self._history.reset(initial.t_s, tuple(self.x[:3]))
        self.fixes_used = self.fixes_gated = 0

    def _propagate(self, dt: float, v: float, omega: float) -> None:
        p = self.params
        x, y, theta, k, b = self.x
        w = omega - b
        mid = theta + 0.5 * w * dt
        c, s = math.cos(mid), math.sin(mid)
        d = v * dt
        self.x = np.array([x + k * d * c, y + k * d * s, theta + w * dt, k, b])
        F = np.eye(5)
        F[0, 2], F[0, 3], F[0, 4] = -k * d * s, d * c, 0.5 * k * d * dt * s
        F[1, 2], F[1, 3], F[1, 4] = k * d * c, d * s, -0.5 * k * d * dt * c
        F[2, 4] = -dt
        # White noise inputs (speed, yaw rate) mapped by G = d(state)/d(v, omega).
        G = np.zeros((5, 2))
        G[0, 0], G[0, 1] = k * dt * c, -0.5 * k * d * dt * s
        G[1, 0], G[1, 1] = k * dt * s, 0.5 * k * d * dt * c
        G[2, 1] = dt
        q_speed, q_rate = p.speed_sigma_m_s**2, p.yaw_rate_sigma_rad_s**2
        self.P = F @ self.P @ F.T + (G * (q_speed, q_rate)) @ G.T  # G diag(Q) G
        self.P[3, 3] += p.scale_walk_per_sqrt_m**2 * abs(d)
        self.P[4, 4] += p.yaw_bias_walk**2 * dt
        self._history.append(self._t + dt, tuple(self.x[:3]))

    def _use_fix(self, fix: PoseFix) -> bool:
        if not self.use_fixes:
            return False
        # A fix describes the pose at its own (earlier) time stamp: compare it with the
        # estimate then, and apply the innovation to the current state (the error is near
        # constant over the short delivery latency).
        then = self._state_at(fix.t_s)
        if then is None:
            self.rejected["fix stale"] += 1  # before the reset
            return False
        innovation = np.array([fix.x_m, fix.y_m, fix.theta_rad]) - then
        innovation[2] = wrap_angle(float(innovation[2]))
        try:
            update = gated_update(self.P, innovation, np.asarray(fix.covariance, dtype=float),
                                  self.params.fix_gate_chi2)  # H = [I_3 0], Joseph form
        except np.linalg.LinAlgError:
            self.rejected["fix singular"] += 1
            return False
        if update is None:
            self.fixes_gated += 1
            self.rejected["fix gated (chi-square)"] += 1
            return False
        self.x = self.x + update.correction
        self.P = update.covariance
        self.fixes_used += 1
        return True

    def _state_at(self, t_s: float) -> np.ndarray | None:
        """(x, y, theta) at ``t_s``: now (fixes included) at or after the last prediction,
        else from the history (None if older than it)."""
        if t_s >= self._history.newest_t_s:
            return self.x[:3].copy()
        past = self._history.at(t_s)
        return None if past is None else np.array(past)

    def _pose(self) -> tuple[float, float, float, float]:
        x, y, theta = self.x[:3]
        sigma_xy = math.sqrt(max(self.P[0, 0] + self.P[1, 1], 0.0))
        return float(x), float(y), wrap_angle(float(theta)), 1.0 / (1.0 + sigma_xy)
