"""Shared input handling of the baselines: validation, velocity fusion, pose propagation."""

from __future__ import annotations

from collections import Counter

import numpy as np

from localizer.core.inputs import accept_sample, finite
from localizer.core.motion import VelocityFusion
from localizer.core.params import VelocityFusionParams
from localizer.types import ImuSample, OdometrySample, PoseEstimate, PoseFix

_MAX_GYRO_RAD_S = 35.0  # beyond a MEMS gyro's +-2000 deg/s range
_MAX_SPEED_M_S = 30.0  # no mining vehicle drives this fast underground
_MAX_STEERING_RAD = 1.5


def valid_fix(fix: PoseFix) -> bool:
    """A fix with a finite pose and a finite, positive-definite 3x3 covariance."""
    cov = np.asarray(fix.covariance, dtype=float)
    if not finite(fix.t_s, fix.x_m, fix.y_m, fix.theta_rad):
        return False
    if cov.shape != (3, 3) or not np.isfinite(cov).all():
        return False
    try:
        np.linalg.cholesky(0.5 * (cov + cov.T))
    except np.linalg.LinAlgError:
        return False
    return True


class FusedOdometryBase:
    """Feeds IMU and odometry through VelocityFusion and calls :meth:`_propagate` with
    (dt, v, omega) for every accepted sample. Rejects out-of-order, non-finite and
    implausible samples (counted in ``rejected``), never raises on sensor data."""

    name = "base"

    def __init__(self, velocity: VelocityFusionParams | None = None) -> None:
        self._fusion = VelocityFusion(velocity if velocity is not None else VelocityFusionParams())
        self.rejected: Counter[str] = Counter()
        self._initialised = False
        self._t = 0.0

    # ------------------------------------------------------------------ protocol
    def reset(self, initial: PoseFix) -> None:
        if not valid_fix(initial):
            from localizer.errors import InputError

            raise InputError(f"{type(self).__name__}.reset: initial pose {initial!r} is not valid")
        self._t = initial.t_s
        self._fusion.reset(initial.t_s)
        self.rejected.clear()
        self._initialised = True
        self._reset_state(initial)

    def on_imu(self, sample: ImuSample) -> bool:
        if not self._accept("imu", sample.t_s, (*sample.gyro_rad_s, *sample.accel_m_s2)):
            return False
        if abs(sample.gyro_rad_s[2]) > _MAX_GYRO_RAD_S:
            self.rejected["imu implausible yaw rate"] += 1
            return False
        self._advance(sample.t_s)
        self._fusion.on_imu(sample.t_s, sample.gyro_rad_s[2], sample.accel_m_s2[0])
        return True

    def on_odometry(self, sample: OdometrySample) -> bool:
        if not self._accept("odometry", sample.t_s, (sample.speed_m_s, sample.steering_rad)):
            return False
        if abs(sample.steering_rad) > _MAX_STEERING_RAD or abs(sample.speed_m_s) > _MAX_SPEED_M_S:
            self.rejected["odometry implausible"] += 1
            return False
        self._advance(sample.t_s)
        self._fusion.on_odometry(sample.t_s, sample.speed_m_s, sample.steering_rad)
        return True

    def on_fix(self, fix: PoseFix | None) -> bool:
        if fix is None:
            return False
        if not self._initialised:
            self.rejected["not initialised"] += 1
            return False
        if not valid_fix(fix):
            self.rejected["fix invalid"] += 1
            return False
        return self._use_fix(fix)

    def estimate(self) -> PoseEstimate:
        if not self._initialised:
            return PoseEstimate(0.0, 0.0, 0.0, 0.0, 0.0, "not initialised")
        x, y, theta, confidence = self._pose()
        status = "ok"
        if self.rejected:
            status += "; rejected " + ", ".join(
                f"{k}: {n}" for k, n in sorted(self.rejected.items())
            )
        return PoseEstimate(self._t, x, y, theta, confidence, status)

    # ------------------------------------------------------------------ subclass hooks
    def _reset_state(self, initial: PoseFix) -> None:
        raise NotImplementedError

    def _propagate(self, dt: float, v: float, omega: float) -> None:
        raise NotImplementedError

    def _use_fix(self, fix: PoseFix) -> bool:
        return False  # pure dead reckoning ignores fixes

    def _pose(self) -> tuple[float, float, float, float]:
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers
    def _accept(self, stream: str, t_s: float, values: tuple[float, ...]) -> bool:
        return accept_sample(self.rejected, self._initialised, self._t, stream, t_s, values)

    def _advance(self, t_s: float) -> None:
        """Integrate the pose with the current fused u from the last sample time to t_s."""
        dt = t_s - self._t
        if dt > 0.0:
            u = self._fusion.velocity()
            self._propagate(dt, u.v_x_m_s, u.omega_rad_s)
            self._t = t_s
