"""Shared input handling of the baselines: screening, velocity fusion, pose propagation."""

from __future__ import annotations

import math
from collections import Counter

from localizer.core.inputs import InputLimits, InputScreen, valid_initial_pose
from localizer.core.motion import VelocityFusion
from localizer.core.params import VelocityFusionParams
from localizer.errors import InputError
from localizer.types import ImuSample, OdometrySample, PoseEstimate, PoseFix


class FusedOdometryBase:
    """Feeds IMU and odometry through VelocityFusion and calls :meth:`_propagate` with
    (dt, v, omega) for every accepted sample. Screens inputs exactly as the CAN localizer
    does (:class:`~localizer.core.inputs.InputScreen`, counted in ``rejected``), never
    raises on sensor data."""

    name = "base"

    def __init__(
        self, velocity: VelocityFusionParams | None = None, limits: InputLimits | None = None
    ) -> None:
        self._fusion = VelocityFusion(velocity if velocity is not None else VelocityFusionParams())
        self._screen = InputScreen(limits)
        self._initialised = False
        self._t = 0.0
        self._last_fix_t_s = -math.inf

    @property
    def rejected(self) -> Counter[str]:
        """Rejected inputs by reason."""
        return self._screen.rejected

    # ------------------------------------------------------------------ protocol
    def reset(self, initial: PoseFix) -> None:
        if not valid_initial_pose(initial):
            raise InputError(f"{type(self).__name__}.reset: initial pose {initial!r} is not valid")
        self._t = initial.t_s
        self._last_fix_t_s = initial.t_s
        self._fusion.reset(initial.t_s)
        self._screen.reset()
        self._initialised = True
        self._reset_state(initial)

    def on_imu(self, sample: ImuSample) -> bool:
        if not self._screen.imu(sample, self._initialised, self._t):
            return False
        self._advance(sample.t_s)
        self._fusion.on_imu(sample.t_s, sample.gyro_rad_s[2], sample.accel_m_s2[0])
        return True

    def on_odometry(self, sample: OdometrySample) -> bool:
        if not self._screen.odometry(sample, self._initialised, self._t):
            return False
        self._advance(sample.t_s)
        self._fusion.on_odometry(sample.t_s, sample.speed_m_s, sample.steering_rad)
        if self._fusion.model_rejections:  # a wheel reading that describes no motion made
            self._screen.rejected["odometry yaw model gated"] = self._fusion.model_rejections
        return True

    def on_fix(self, fix: PoseFix | None) -> bool:
        if fix is None:
            return False
        if self._screen.fix(fix, self._initialised, self._t, self._last_fix_t_s) is None:
            return False
        used = self._use_fix(fix)
        if used:
            self._last_fix_t_s = fix.t_s
        return used

    def estimate(self) -> PoseEstimate:
        if not self._initialised:
            return PoseEstimate(0.0, 0.0, 0.0, 0.0, 0.0, "not initialised")
        x, y, theta, confidence = self._pose()
        return PoseEstimate(self._t, x, y, theta, confidence, "ok" + self._screen.summary())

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
    def _advance(self, t_s: float) -> None:
        """Integrate the pose with the current fused u from the last sample time to t_s."""
        dt = t_s - self._t
        if dt > 0.0:
            u = self._fusion.velocity()
            self._propagate(dt, u.v_x_m_s, u.omega_rad_s)
            self._t = t_s
