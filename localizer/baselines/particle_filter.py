"""Map-constrained particle filter: the usual robust alternative to the CAN (seed section 3).

Particles ``(x, y, theta, k)`` (pose and odometry scale) are propagated with the shared
fused u plus sampled speed / yaw-rate / bias noise. The prior map constrains them twice:
particles outside the drivable region lose weight (the same boundary the CAN's
I_boundary uses), and sign fixes weight them by their Gaussian likelihood. Systematic
resampling when the effective sample size drops below half. Every draw comes from the
generator seeded by ``ParticleFilterParams.seed``: the same inputs give the same estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from localizer.baselines.common import FusedOdometryBase
from localizer.core.history import OdometryHistory
from localizer.core.inputs import InputLimits
from localizer.core.params import VelocityFusionParams
from localizer.types import DrivableBoundary, PoseFix, wrap_angle


@dataclass(frozen=True, slots=True)
class ParticleFilterParams:
    n_particles: int = 400  # here: 400 keeps a 2.5 km drive well under real time
    speed_sigma_m_s: float = 0.05  # [m/s] white speed noise per sample; here
    yaw_rate_sigma_rad_s: float = 0.003  # [rad/s] white yaw-rate noise per sample; here
    yaw_bias_sigma_rad_s: float = 3e-4  # [rad/s] per-particle residual bias, drawn at reset; here
    scale_sigma: float = 0.02  # per-particle odometry scale spread at reset; here
    scale_walk_per_sqrt_m: float = 2e-4  # scale jitter per sqrt(m) travelled; here
    outside_weight: float = 1e-3  # weight factor of a particle outside the drivable region; here
    boundary_period_s: float = 0.1  # [s] how often the boundary weighting runs (10 Hz); here
    fix_sigma_inflation: float = 2.0  # fix covariance x this^2 (particle spacing); here
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_particles < 10:
            raise ValueError(
                f"ParticleFilterParams.n_particles must be >= 10, got {self.n_particles}"
            )
        for name in self.__slots__:
            value = getattr(self, name)
            if name != "seed" and not value > 0:
                raise ValueError(f"ParticleFilterParams.{name} must be > 0, got {value}")


class MapParticleFilter(FusedOdometryBase):
    """Particle filter with boundary and sign-fix weighting (either may be switched off)."""

    def __init__(
        self,
        params: ParticleFilterParams | None = None,
        velocity: VelocityFusionParams | None = None,
        *,
        boundary: DrivableBoundary | None = None,
        use_fixes: bool = True,
        limits: InputLimits | None = None,
    ) -> None:
        super().__init__(velocity, limits)
        self.params = params if params is not None else ParticleFilterParams()
        self.use_fixes = use_fixes
        self.name = "particle_filter"
        self._region = None
        if boundary is not None:
            self._region = shapely.Polygon(boundary.polygon_xy_m())
            shapely.prepare(self._region)

    def _reset_state(self, initial: PoseFix) -> None:
        p = self.params
        self._rng = np.random.default_rng(p.seed)
        n = p.n_particles
        mean = np.array([initial.x_m, initial.y_m, initial.theta_rad])
        cov = np.asarray(initial.covariance, dtype=float)
        pose = self._rng.multivariate_normal(mean, cov, size=n)
        self.x, self.y, self.theta = pose[:, 0], pose[:, 1], pose[:, 2]
        self.k = 1.0 + self._rng.normal(0.0, p.scale_sigma, n)
        self.bias = self._rng.normal(0.0, p.yaw_bias_sigma_rad_s, n)
        self.w = np.full(n, 1.0 / n)
        self._mean_now: tuple[float, float, float] | None = None
        self._since_boundary = 0.0
        # the mean pose (x, y, theta) after each prediction, for fixes that arrive late
        self._history = OdometryHistory(self._screen.limits.max_fix_age_s, angle_components=(2,))
        self._history.reset(initial.t_s, self._mean())
        self.resamples = 0
        self.fixes_used = 0

    def _propagate(self, dt: float, v: float, omega: float) -> None:
        p = self.params
        n = p.n_particles
        rng = self._rng
        # White noise per sample, scaled so its density does not depend on the rate.
        noise = rng.standard_normal((3, n))  # one draw per step: cheaper than three
        v_i = self.k * (v + p.speed_sigma_m_s * noise[0])
        w_i = omega - self.bias + p.yaw_rate_sigma_rad_s * noise[1]
        mid = self.theta + 0.5 * w_i * dt
        step = v_i * dt
        self.x += step * np.cos(mid)
        self.y += step * np.sin(mid)
        self.theta += w_i * dt
        self.k += p.scale_walk_per_sqrt_m * math.sqrt(abs(v) * dt) * noise[2]
        self._mean_now = None
        self._since_boundary += dt
        if self._region is not None and self._since_boundary >= p.boundary_period_s:
            self._since_boundary = 0.0
            inside = shapely.contains_xy(self._region, self.x, self.y)
            if not inside.all():
                self.w *= np.where(inside, 1.0, p.outside_weight)
                self._normalize_and_resample()
        self._history.append(self._t + dt, self._mean())

    def _use_fix(self, fix: PoseFix) -> bool:
        if not self.use_fixes:
            return False
        then = self._history.at(fix.t_s)  # the mean pose at the fix's time
        if then is None:
            self.rejected["fix stale"] += 1  # before the reset
            return False
        # Move the fix forward by the mean motion since its time stamp (latency).
        now = self._mean()
        dth = fix.theta_rad - then[2]
        c, s = math.cos(dth), math.sin(dth)
        dx, dy = now[0] - then[0], now[1] - then[1]
        fx = fix.x_m + c * dx - s * dy
        fy = fix.y_m + s * dx + c * dy
        ft = fix.theta_rad + (now[2] - then[2])
        cov = np.asarray(fix.covariance, dtype=float) * self.params.fix_sigma_inflation**2
        inv = np.linalg.inv(cov)
        e = np.column_stack(
            [self.x - fx, self.y - fy, wrap_angle(self.theta - ft)]
        )
        log_like = -0.5 * np.einsum("ni,ij,nj->n", e, inv, e)
        log_w = np.log(np.maximum(self.w, 1e-300)) + log_like
        log_w -= log_w.max()
        self.w = np.exp(log_w)
        self._normalize_and_resample()
        self.fixes_used += 1
        return True

    def _normalize_and_resample(self) -> None:
        self._mean_now = None
        total = self.w.sum()
        n = self.params.n_particles
        if not math.isfinite(total) or total <= 0.0:
            self.w = np.full(n, 1.0 / n)  # every particle implausible: keep the cloud, flat
            self.rejected["particle weights degenerate"] += 1
            return
        self.w /= total
        if 1.0 / np.sum(self.w**2) < 0.5 * n:
            # Systematic resampling: one uniform draw, n evenly spaced pointers.
            positions = (self._rng.random() + np.arange(n)) / n
            idx = np.minimum(np.searchsorted(np.cumsum(self.w), positions), n - 1)
            self.x, self.y, self.theta = self.x[idx], self.y[idx], self.theta[idx]
            self.k, self.bias = self.k[idx], self.bias[idx]
            self.w = np.full(n, 1.0 / n)
            self.resamples += 1

    def _mean(self) -> tuple[float, float, float]:
        # Cached until the particles change: every step asks twice (history, estimate).
        if self._mean_now is None:
            w = self.w
            theta = math.atan2(float(w @ np.sin(self.theta)), float(w @ np.cos(self.theta)))
            self._mean_now = (float(w @ self.x), float(w @ self.y), theta)
        return self._mean_now

    def _pose(self) -> tuple[float, float, float, float]:
        x, y, theta = self._mean()
        spread = math.sqrt(float(self.w @ ((self.x - x) ** 2 + (self.y - y) ** 2)))
        return x, y, theta, 1.0 / (1.0 + spread)
