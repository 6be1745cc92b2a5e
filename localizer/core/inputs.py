"""Input screening shared by every streaming localizer (the paper's and the baselines), so
that all methods accept and reject exactly the same samples.

A sample is rejected, counted by reason and otherwise ignored when the localizer is not
initialised, a value is not finite, its time stamp is before the method's latest input
time (of any stream) or not after the last ACCEPTED sample of its own stream (a duplicated
or out-of-order message: "imu out of order", "imu duplicated stamp", and the same for
odometry; nothing is ever integrated backwards, nor one reading fused twice), or it is
physically implausible (:class:`InputLimits`). A fix is rejected when its pose is not
finite, its covariance is not a symmetric positive definite 3 x 3 matrix, it is older
than the last fix the method used, or more than ``InputLimits.max_fix_age_s`` older than
the newest input.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from localizer.types import FloatArray, ImuSample, OdometrySample, PoseFix


@dataclass(frozen=True, slots=True)
class InputLimits:
    """Beyond these a reading is a fault, not a measurement."""

    # [rad/s] yaw rate: the +-2000 deg/s full scale of MEMS gyros (34.9 rad/s)
    max_yaw_rate_rad_s: float = 35.0
    max_speed_m_s: float = 30.0  # [m/s] no mining vehicle drives this fast underground
    # [rad] steering angle: ~86 deg, where tan() explodes; no vehicle steers that far
    max_steering_rad: float = 1.5
    # [s] a fix whose time stamp is more than this behind the newest input is stale (the
    # history kept for latency compensation); here
    max_fix_age_s: float = 2.0

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"InputLimits.{name} = {value!r}: must be finite and > 0")


def finite(*values: float) -> bool:
    """True if every value is finite (one sum: NaN and inf propagate, 1e308s overflow)."""
    return math.isfinite(sum(values))


def positive_definite(cov: FloatArray) -> bool:
    """Whether ``cov`` is a finite, symmetric positive definite 3 x 3 matrix."""
    if cov.shape != (3, 3) or not np.isfinite(cov).all() or not np.allclose(cov, cov.T):
        return False
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return False
    return True


class InputScreen:
    """The screening of the module docstring; ``rejected`` counts rejections by reason."""

    def __init__(self, limits: InputLimits | None = None) -> None:
        self.limits = limits if limits is not None else InputLimits()
        self.rejected: Counter[str] = Counter()
        self._last_accepted = {"imu": -math.inf, "odometry": -math.inf}

    def reset(self) -> None:
        """Forget the counts and the streams' last accepted times (a localizer's reset)."""
        self.rejected.clear()
        self._last_accepted = {"imu": -math.inf, "odometry": -math.inf}

    def imu(self, sample: ImuSample, initialised: bool, last_t_s: float) -> bool:
        """Whether an IMU sample may be used."""
        values = (*sample.gyro_rad_s, *sample.accel_m_s2)
        if not self._sample(initialised, last_t_s, "imu", sample.t_s, values):
            return False
        if abs(sample.gyro_rad_s[2]) > self.limits.max_yaw_rate_rad_s:
            self.rejected["imu implausible yaw rate"] += 1
            return False
        self._last_accepted["imu"] = sample.t_s
        return True

    def odometry(self, sample: OdometrySample, initialised: bool, last_t_s: float) -> bool:
        """Whether an odometry sample may be used."""
        values = (sample.speed_m_s, sample.steering_rad)
        if not self._sample(initialised, last_t_s, "odometry", sample.t_s, values):
            return False
        if abs(sample.steering_rad) > self.limits.max_steering_rad:
            self.rejected["odometry implausible steering"] += 1
            return False
        if abs(sample.speed_m_s) > self.limits.max_speed_m_s:
            self.rejected["odometry implausible speed"] += 1
            return False
        self._last_accepted["odometry"] = sample.t_s
        return True

    def fix(self, fix: PoseFix, initialised: bool, now_t_s: float,
            last_fix_t_s: float = -math.inf) -> FloatArray | None:
        """The fix's covariance as an array if the fix may be used, else ``None``.

        ``now_t_s`` is the newest input's time (a fix more than ``max_fix_age_s`` older is
        stale), ``last_fix_t_s`` the time of the last fix the method used (an older one is
        out of order)."""
        if not initialised:
            self.rejected["not initialised"] += 1
            return None
        if not finite(fix.t_s, fix.x_m, fix.y_m, fix.theta_rad):
            self.rejected["fix non-finite"] += 1
            return None
        try:
            cov = np.asarray(fix.covariance, dtype=float)
        except (TypeError, ValueError):
            cov = np.full((0, 0), np.nan)
        if not positive_definite(cov):
            self.rejected["fix bad covariance"] += 1
            return None
        if fix.t_s < now_t_s - self.limits.max_fix_age_s:
            self.rejected["fix stale"] += 1
            return None
        if fix.t_s < last_fix_t_s:
            self.rejected["fix out of order"] += 1
            return None
        return cov

    def summary(self) -> str:
        """``""`` if nothing was rejected, else ``"; rejected N inputs (reason xn, ...)"``."""
        if not self.rejected:
            return ""
        details = ", ".join(f"{reason} x{n}" for reason, n in sorted(self.rejected.items()))
        return f"; rejected {sum(self.rejected.values())} inputs ({details})"

    def _sample(self, initialised: bool, last_t_s: float, stream: str, t_s: float,
                values: tuple[float, ...]) -> bool:
        if not initialised:
            self.rejected["not initialised"] += 1
            return False
        if not finite(t_s, *values):
            self.rejected[f"{stream} non-finite"] += 1
            return False
        own = self._last_accepted[stream]
        if t_s < last_t_s or t_s < own:
            self.rejected[f"{stream} out of order"] += 1
            return False
        if t_s == own:
            self.rejected[f"{stream} duplicated stamp"] += 1
            return False
        return True


def valid_initial_pose(initial: PoseFix) -> bool:
    """Whether ``initial`` is a finite pose with a usable covariance (a reset's check)."""
    try:
        cov = np.asarray(initial.covariance, dtype=float)
    except (TypeError, ValueError):
        return False
    return finite(initial.t_s, initial.x_m, initial.y_m, initial.theta_rad) and (
        positive_definite(cov))
