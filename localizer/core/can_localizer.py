"""The paper's localizer as a streaming object: velocity fusion -> HD cells -> pose-cell CAN.

Per input sample (100 Hz IMU and odometry): the velocity filter is updated, and the pose is
path-integrated with the fused u over the interval (``PoseCellNetwork.translate``: exact at any
speed). Every ``tau`` of input time the HD population is updated (seed Eq. 1) and the network
takes one step with I_heading and I_boundary (seed Eqs. 3-6, 12). A pose fix (seed Eq. 11):

1. is compared with the estimate at the fix's own time stamp (latency compensated with the
   odometry integrated since, from a short history);
2. if it is farther than ``relocalize_distance_m`` the window moves there and a fresh packet
   starts at the fix (relocalization): a fix is never silently lost outside the window;
3. otherwise, unless a chi-square gate against both uncertainties rejects it as an outlier
   (``FixFusionParams.gate_chi2``), it is held as I_semantic while the network settles; the
   excitation is centred on the estimate moved toward the fix by the Kalman gain of a
   dead-reckoning covariance over (x, y, theta, gyro bias) against the fix covariance: the
   covariance after the previous fix, carried along the odometry chord since (a scale
   error stretches the chord, a heading error turns it, a bias error turns it more as it
   goes: the estimate drifts along the roadway by the one and across it by the others,
   and a fix that moves the position across the chord also corrects heading and bias,
   through their correlations), plus a heading walk and a random walk per metre. The bias
   step goes to the velocity fusion, and the bias's correlations carry over to the next
   fix, so that fixes teach it while driving, as an EKF's bias state learns. This is where
   ``PoseFix.covariance`` enters (it must be positive definite, or the fix is rejected);
   the paper injects at the fix itself, which is the gain-1 case (a 5 cm fix after tens of
   metres of odometry gets a gain of about 0.95-1). A scalar gain from an isotropic drift
   model, used before, trusted every axis as little as the worst one: on the paper route
   ours' MeanAE was 0.17 m against 0.033 m now, its heading error 0.21 against 0.03 deg;
4. the heading correction is applied as a rotation through the theta channel of I_motion: the
   heading part of seed Eq. 11 (width sigma_s / sqrt(kappa) ~ 1 rad) moves a packet by only a
   few percent of a sub-degree gap per step, too little to matter within a settle;
5. once the odometry has driven ``min_chord_m`` since the fix that ended the last chord,
   the fixes' displacement along the odometry's chord updates the learned odometry scale
   (chords between like fixes: from one sign's last, close fix to the next one's first, far
   fix, PnP's range bias would shorten every chord).

Inputs that are out of time order, non-finite or implausible are rejected and counted; the
status string says so. The estimate is never NaN.
"""

from __future__ import annotations

import math
from collections import Counter, deque

import numpy as np

from localizer.core.hd_cells import HeadDirectionCells, HeadDirectionState
from localizer.core.inputs import accept_sample, finite
from localizer.core.motion import BodyVelocity, OdometryScaleEstimator, VelocityFusion
from localizer.core.params import CanLocalizerParams
from localizer.core.pose_cells import PoseCellNetwork
from localizer.errors import InputError
from localizer.types import (
    DrivableBoundary,
    ImuSample,
    OdometrySample,
    PoseEstimate,
    PoseFix,
    RoadwayReference,
)

_TWO_PI = 2.0 * math.pi
# Physical plausibility: beyond these a reading is a fault, not a measurement.
_MAX_STEERING_RAD = 1.5  # ~86 deg: tan() explodes; no vehicle steers that far
_MAX_SPEED_M_S = 100.0
_MAX_GYRO_RAD_S = 40.0  # above the 2000 deg/s full scale of MEMS gyros
_EVENT_SHOWN_S = 1.0  # how long a one-off event (relocalization, re-seed) stays in the status


# [m/s] below this the fusion's bicycle model pins the yaw rate (VelocityFusion), so a gyro
# bias error turns no heading; here
_MOVING_SPEED_M_S = 0.1


def _wrap(angle: float) -> float:
    return (angle + math.pi) % _TWO_PI - math.pi


def _positive_definite(cov: np.ndarray) -> bool:
    """Whether ``cov`` is a finite, symmetric positive definite 3x3 matrix."""
    if cov.shape != (3, 3) or not np.isfinite(cov).all() or not np.allclose(cov, cov.T):
        return False
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return False
    return True


def _pose_covariance(cov: np.ndarray) -> np.ndarray:
    """A symmetric, positive definite 3x3 pose covariance (x, y, theta)."""
    c = np.asarray(cov, dtype=float)
    return 0.5 * (c + c.T) + np.diag([1e-8, 1e-8, 1e-10])


class CanLocalizer:
    """Biomimetic CAN localizer (seed section 2), following ``localizer.protocol.Localizer``.

    ``boundary`` (the drivable region) switches on I_boundary; ``roadway`` (the mapped roadway
    centreline) switches on phi_traj and the omega_opt tracking problem of the HD model.
    """

    def __init__(
        self,
        params: CanLocalizerParams | None = None,
        *,
        boundary: DrivableBoundary | None = None,
        roadway: RoadwayReference | None = None,
    ) -> None:
        self.params = params if params is not None else CanLocalizerParams()
        p = self.params
        self._fusion = VelocityFusion(p.velocity)
        self._network = PoseCellNetwork(p.pose_cells, boundary)
        self._hd = HeadDirectionCells(p.head_direction, roadway)
        self._initialised = False
        self.rejected: Counter[str] = Counter()
        self._t = 0.0
        self._event = ""
        self._event_until = -math.inf

    # ------------------------------------------------------------------ protocol
    def reset(self, initial: PoseFix) -> None:
        """Start at ``initial`` (its covariance is the initial uncertainty); clears all state."""
        cov = np.asarray(initial.covariance, dtype=float)
        finite_pose = finite(initial.t_s, initial.x_m, initial.y_m, initial.theta_rad)
        if not finite_pose or not _positive_definite(cov):
            raise InputError(
                f"CanLocalizer.reset: initial pose {initial!r} is not a finite 3-DoF pose with a"
                " finite, symmetric positive definite 3x3 covariance"
            )
        p = self.params
        self._t = initial.t_s
        self._fusion.reset(initial.t_s)
        self._fusion.odometry_scale = 1.0
        self._scale = OdometryScaleEstimator(
            p.fixes.scale_prior_sigma, p.fixes.scale_process_sigma_per_sqrt_m,
            p.fixes.min_chord_m, p.fixes.scale_gate,
        )
        self._network.reset(initial.x_m, initial.y_m, initial.theta_rad)
        self._hd.reset()
        self._next_tick = initial.t_s + p.pose_cells.tau_s
        self._last_tick_t = initial.t_s
        self._theta_at_tick = _wrap(initial.theta_rad)
        self._int_gyro = self._int_steer = 0.0
        self._omega_reg = 0.0
        self._phi_global = _wrap(initial.theta_rad)
        self._last_hd: HeadDirectionState | None = None
        # Odometry integrals for latency compensation and fix-to-fix chords.
        self._acc_x = self._acc_y = self._acc_heading = 0.0
        self._history: deque[tuple[float, float, float, float]] = deque()
        self._history.append((self._t, 0.0, 0.0, 0.0))
        self._last_fix = (initial.t_s, initial.x_m, initial.y_m, 0.0, 0.0)
        # Where the next scale chord starts: (x, y, odometry x, y, position covariance).
        self._chord_start = (initial.x_m, initial.y_m, 0.0, 0.0, cov[:2, :2].copy())
        # Covariance of (x, y, theta, gyro bias) right after the last fix: dead reckoning
        # grows it (_uncertainty).
        self._p_fix = self._with_bias(_pose_covariance(cov))
        self._dist_since_fix = 0.0
        self._time_since_fix = 0.0
        self._reset_bias_lever()
        self.rejected.clear()
        self._event = ""
        self._event_until = -math.inf
        self._initialised = True

    def on_imu(self, sample: ImuSample) -> bool:
        """Fuse one IMU sample and path-integrate up to its time."""
        if not self._accept("imu", sample.t_s, (*sample.gyro_rad_s, *sample.accel_m_s2)):
            return False
        if abs(sample.gyro_rad_s[2]) > _MAX_GYRO_RAD_S:
            self.rejected["imu implausible yaw rate"] += 1
            return False
        dt = sample.t_s - self._t
        self._fusion.on_imu(sample.t_s, sample.gyro_rad_s[2], sample.accel_m_s2[0])
        self._advance(sample.t_s, dt)
        return True

    def on_odometry(self, sample: OdometrySample) -> bool:
        """Fuse one wheel-speed/steering sample and path-integrate up to its time."""
        if not self._accept("odometry", sample.t_s, (sample.speed_m_s, sample.steering_rad)):
            return False
        if abs(sample.steering_rad) > _MAX_STEERING_RAD:
            self.rejected["odometry implausible steering"] += 1
            return False
        if abs(sample.speed_m_s) > _MAX_SPEED_M_S:
            self.rejected["odometry implausible speed"] += 1
            return False
        dt = sample.t_s - self._t
        self._fusion.on_odometry(sample.t_s, sample.speed_m_s, sample.steering_rad)
        self._advance(sample.t_s, dt)
        return True

    def on_fix(self, fix: PoseFix | None) -> bool:
        """Correct with an absolute pose fix (seed Eq. 11); None is "no fix" and does nothing."""
        if fix is None:
            return False
        if not self._initialised:
            self.rejected["not initialised"] += 1
            return False
        cov = np.asarray(fix.covariance, dtype=float)
        if not finite(fix.t_s, fix.x_m, fix.y_m, fix.theta_rad):
            self.rejected["fix non-finite"] += 1
            return False
        if not _positive_definite(cov):
            self.rejected["fix bad covariance"] += 1
            return False
        if fix.t_s < self._last_fix[0]:
            self.rejected["fix out of order"] += 1
            return False
        if fix.t_s < self._t - self.params.fixes.history_s:
            self.rejected["fix stale"] += 1
            return False
        return self._apply_fix(fix, cov)

    def estimate(self) -> PoseEstimate:
        """Current pose, confidence in [0, 1] and status; never NaN."""
        if not self._initialised:
            return PoseEstimate(0.0, 0.0, 0.0, 0.0, 0.0, self._status("not initialised"))
        x, y, theta = self._network.pose()
        sigma_s2 = self.params.pose_cells.sigma_s**2
        confidence = (min(1.0, self._network.packet_strength) * sigma_s2
                      / (sigma_s2 + 0.5 * self._position_variance()))
        return PoseEstimate(self._t, x, y, theta, confidence, self._status("ok"))

    # ------------------------------------------------------------------ diagnostics
    @property
    def velocity(self) -> BodyVelocity:
        """The fused u = (v_x, v_y, omega) that drives path integration."""
        return self._fusion.velocity()

    @property
    def odometry_scale(self) -> float:
        """The learned wheel-odometry scale (true speed / measured speed)."""
        return self._fusion.odometry_scale

    @property
    def gyro_bias_rad_s(self) -> float:
        return self._fusion.gyro_bias_rad_s

    @property
    def network(self) -> PoseCellNetwork:
        return self._network

    @property
    def head_direction(self) -> HeadDirectionState | None:
        """The HD population at the last network step."""
        return self._last_hd

    # ------------------------------------------------------------------ internals
    def _accept(self, stream: str, t_s: float, values: tuple[float, ...]) -> bool:
        return accept_sample(self.rejected, self._initialised, self._t, stream, t_s, values)

    def _status(self, base: str) -> str:
        text = self._event if self._t <= self._event_until else base
        if self.rejected:
            details = ", ".join(f"{reason} x{n}" for reason, n in sorted(self.rejected.items()))
            text += f"; rejected {sum(self.rejected.values())} inputs ({details})"
        return text

    def _note(self, event: str) -> None:
        self._event = event
        self._event_until = self._t + _EVENT_SHOWN_S

    def _advance(self, t_s: float, dt: float) -> None:
        """Path integration over (t - dt, t] with the current u, then any due network step."""
        self._t = t_s
        if dt <= 0.0:
            return
        if dt > self.params.max_input_gap_s:
            self._note(f"input gap of {dt:.2f} s: pose held")
            self._next_tick = t_s + self.params.pose_cells.tau_s
            self._last_tick_t = t_s
            self._int_gyro = self._int_steer = 0.0
            self._theta_at_tick = self._network.pose()[2]
            return
        pc = self.params.pose_cells
        u = self._fusion.velocity()
        dtheta = pc.c_theta * (u.omega_rad_s + self._omega_reg) * dt
        theta_mid = self._network.heading() + 0.5 * dtheta
        cos_m, sin_m = math.cos(theta_mid), math.sin(theta_mid)
        step_x = (u.v_x_m_s * cos_m - u.v_y_m_s * sin_m) * dt
        step_y = (u.v_x_m_s * sin_m + u.v_y_m_s * cos_m) * dt
        self._network.translate(pc.c_x * step_x, pc.c_y * step_y, dtheta)  # I_motion, seed Eq. 5
        self._acc_x += step_x
        self._acc_y += step_y
        self._acc_heading += dtheta
        self._int_gyro += self._fusion.omega_gyro_rad_s * dt
        self._int_steer += self._fusion.omega_steer_rad_s * dt
        self._phi_global = _wrap(self._phi_global + u.omega_rad_s * dt)
        travelled = math.hypot(step_x, step_y)
        self._dist_since_fix += travelled
        self._time_since_fix += dt
        if abs(u.v_x_m_s) >= _MOVING_SPEED_M_S:
            # A gyro-bias error δb has turned the heading by −δb·τ after τ of driving, so
            # this step moved the position by −δb·τ·J·step (J: a quarter turn).
            tau = self._bias_turn_s + 0.5 * dt
            self._bias_lever_x += tau * step_x
            self._bias_lever_y += tau * step_y
            self._bias_turn_s += dt
        self._scale.travel(travelled)
        history = self._history
        history.append((t_s, self._acc_x, self._acc_y, self._acc_heading))
        horizon = t_s - self.params.fixes.history_s
        while len(history) > 2 and history[1][0] < horizon:
            history.popleft()
        if t_s >= self._next_tick:
            self._network_step()

    def _network_step(self) -> None:
        """One HD update (seed Eq. 1) and one CAN step (seed Eq. 3) at the current time."""
        tau = self.params.pose_cells.tau_s
        x, y, theta = self._network.pose()
        u = self._fusion.velocity()
        hd = self._hd.update(
            phi_imu=_wrap(self._theta_at_tick + self._int_gyro),
            phi_odom=_wrap(self._theta_at_tick + self._int_steer),
            x_m=x, y_m=y, omega_rad_s=u.omega_rad_s, speed_m_s=u.v_x_m_s,
            phi_global=self._phi_global, dt_s=self._t - self._last_tick_t,
        )
        self._last_hd = hd
        self._omega_reg = hd.omega_reg_rad_s
        self._network.step(hd.activity)
        if self._network.lost:
            self._network.reset(x, y, theta)
            self._note("activity packet lost: re-seeded at the last estimate")
        self._theta_at_tick = self._network.pose()[2]
        self._int_gyro = self._int_steer = 0.0
        self._last_tick_t = self._t
        self._next_tick += tau
        if self._next_tick <= self._t:
            self._next_tick = self._t + tau

    def _odometry_at(self, t_s: float) -> tuple[float, float, float]:
        """Odometry integrals (x, y, heading) at ``t_s``, interpolated in the history."""
        history = self._history
        if t_s >= history[-1][0]:
            return history[-1][1], history[-1][2], history[-1][3]
        if t_s <= history[0][0]:
            return history[0][1], history[0][2], history[0][3]
        for i in range(len(history) - 1, 0, -1):
            t0 = history[i - 1][0]
            if t0 <= t_s:
                t1 = history[i][0]
                w = (t_s - t0) / (t1 - t0) if t1 > t0 else 1.0
                a, b = history[i - 1], history[i]
                return (
                    a[1] + w * (b[1] - a[1]),
                    a[2] + w * (b[2] - a[2]),
                    a[3] + w * (b[3] - a[3]),
                )
        return history[0][1], history[0][2], history[0][3]

    def _reset_bias_lever(self) -> None:
        """Since the last fix: Σ τ·step of the odometry (τ the driving time before each
        step), which a gyro-bias error turns into position error, and the driving time.
        At constant speed the sum is the chord times half the time; standing still adds
        nothing (the bicycle model pins the yaw rate, so a bias turns no heading)."""
        self._bias_lever_x = self._bias_lever_y = 0.0
        self._bias_turn_s = 0.0

    def _with_bias(self, pose_cov: np.ndarray) -> np.ndarray:
        """4x4 (x, y, theta, gyro bias) covariance: ``pose_cov`` and the fusion's bias
        variance, uncorrelated."""
        out = np.zeros((4, 4))
        out[:3, :3] = pose_cov
        out[3, 3] = self._fusion.gyro_bias_variance
        return out

    def _bias_as_fused(self, p: np.ndarray) -> np.ndarray:
        """``p`` with its bias variance no larger than the fusion's (which learns the bias
        at standstill too), its correlations kept (a congruence: positive definite stays so)."""
        fused = self._fusion.gyro_bias_variance
        if 0.0 < fused < p[3, 3]:
            shrink = math.sqrt(fused / p[3, 3])
            p = p.copy()
            p[3, :] *= shrink
            p[:, 3] *= shrink
        return p

    def _learn_scale(self, fix: PoseFix, r: np.ndarray, acc_x: float, acc_y: float) -> None:
        """Learn the odometry scale from the chord since the chord's start, once it is
        ``min_chord_m`` long; this fix then starts the next one.

        The fixes' displacement along the odometry's chord is linear in their errors (the
        chord's length, or its log, is biased short by about σ² / (2 L²): 0.1 % on the
        paper route). And the chord does not run from the fix before: fixes ≥ 10 m apart
        are mostly the last of one plate, seen close, and the first of the next, seen
        far, and PnP's range bias (a few tenths of a percent) would shorten every such
        chord; starting at the fix that ended the previous chord picks both ends alike.
        """
        fx0, fy0, ax0, ay0, cov0 = self._chord_start
        odometry_chord = math.hypot(acc_x - ax0, acc_y - ay0)
        if odometry_chord < self.params.fixes.min_chord_m:
            return
        ux, uy = (acc_x - ax0) / odometry_chord, (acc_y - ay0) / odometry_chord
        fix_along = (fix.x_m - fx0) * ux + (fix.y_m - fy0) * uy
        both = r[:2, :2] + cov0
        sigma_along = math.sqrt(max(
            ux * ux * both[0, 0] + 2.0 * ux * uy * both[0, 1] + uy * uy * both[1, 1], 0.0))
        if self._scale.update(fix_along, odometry_chord, sigma_along):
            self._fusion.odometry_scale = self._scale.scale
        self._chord_start = (fix.x_m, fix.y_m, acc_x, acc_y, r[:2, :2].copy())

    def _uncertainty(self, acc_xy: tuple[float, float] | None = None) -> np.ndarray:
        """Covariance (x, y, theta, gyro bias) [m^2, rad^2, rad^2/s^2] of the dead-reckoned
        estimate, now or at the point of the odometry integral ``acc_xy`` (a fix's time).

        The covariance after the last fix is carried along the odometry chord Δp since the
        fix: a heading error δθ there turns Δp, moving the position by δθ · (−Δy, Δx), which
        also correlates position and heading; a gyro-bias error δb grows the heading by
        −δb·τ over τ of driving and so moves the position by −δb·J·Σ τ·step (J a quarter
        turn; at constant speed half of what a heading error present from the start would);
        an odometry-scale error stretches Δp along itself. A heading walk moves it by 1/√3
        of the chord's turn, with a correlation of √3/2, and a random walk per metre goes to
        both position axes. So the estimate drifts along the roadway by the scale and across
        it by the heading, and a fix that moves the position across the chord also corrects
        the heading and the bias, through their correlations, as in an EKF; the bias's
        correlations outlive the fix, so that fix after fix teaches it.
        """
        f = self.params.fixes
        t = self._time_since_fix
        _, _, _, ax0, ay0 = self._last_fix
        ax, ay = (self._acc_x, self._acc_y) if acc_xy is None else acc_xy
        dx, dy = ax - ax0, ay - ay0
        mx, my, turn_s = self._bias_lever_x, self._bias_lever_y, self._bias_turn_s
        transition = np.array([[1.0, 0.0, -dy, my], [0.0, 1.0, dx, -mx],
                               [0.0, 0.0, 1.0, -turn_s], [0.0, 0.0, 0.0, 1.0]])
        p = transition @ self._p_fix @ transition.T
        scale = self._scale.relative_sigma**2
        walked = f.heading_process_density**2 * t  # heading walk
        across = walked / 3.0  # its position variance per m² of chord, across it
        tied = 0.5 * walked  # its heading-position covariance per m of chord
        walk = f.position_process_density**2 * self._dist_since_fix
        p[0, 0] += scale * dx * dx + across * dy * dy + walk
        p[1, 1] += scale * dy * dy + across * dx * dx + walk
        p[0, 1] += (scale - across) * dx * dy
        p[1, 0] = p[0, 1]
        p[0, 2] -= tied * dy
        p[2, 0] = p[0, 2]
        p[1, 2] += tied * dx
        p[2, 1] = p[1, 2]
        p[2, 2] += walked
        p[3, 3] += self._fusion.params.gyro_bias_random_walk**2 * t
        return p

    def _position_variance(self) -> float:
        """Trace of the position block of :meth:`_uncertainty` now, in scalar arithmetic
        (it runs for every estimate, at the odometry rate)."""
        f = self.params.fixes
        t = self._time_since_fix
        _, _, _, ax0, ay0 = self._last_fix
        dx, dy = self._acc_x - ax0, self._acc_y - ay0
        mx, my = self._bias_lever_x, self._bias_lever_y
        (p00, _, p02, p03), (_, p11, p12, p13), (_, _, p22, p23), (_, _, _, p33) = (
            self._p_fix.tolist())
        # rows of the transition: x = (1, 0, −dy, my), y = (0, 1, dx, −mx)
        xx = (p00 - 2.0 * dy * p02 + 2.0 * my * p03 + dy * dy * p22
              - 2.0 * dy * my * p23 + my * my * p33)
        yy = (p11 + 2.0 * dx * p12 - 2.0 * mx * p13 + dx * dx * p22
              - 2.0 * dx * mx * p23 + mx * mx * p33)
        chord2 = dx * dx + dy * dy
        walked = f.heading_process_density**2 * t
        return (xx + yy + (self._scale.relative_sigma**2 + walked / 3.0) * chord2
                + 2.0 * f.position_process_density**2 * self._dist_since_fix)

    def _apply_fix(self, fix: PoseFix, cov: np.ndarray) -> bool:
        pc = self.params.pose_cells
        acc_x, acc_y, acc_heading = self._odometry_at(fix.t_s)
        x, y, theta = self._network.pose()
        # The estimate at the fix's time: now minus the odometry integrated since then.
        x_then = x - (self._acc_x - acc_x)
        y_then = y - (self._acc_y - acc_y)
        theta_then = theta - (self._acc_heading - acc_heading)
        ex, ey = fix.x_m - x_then, fix.y_m - y_then
        r = _pose_covariance(cov)
        if math.hypot(ex, ey) > pc.relocalize_distance_m:
            self._network.reset(x + ex, y + ey, theta + _wrap(fix.theta_rad - theta_then))
            self._p_fix = self._with_bias(r)
            self._chord_start = (fix.x_m, fix.y_m, acc_x, acc_y, r[:2, :2].copy())
            self._note(
                f"relocalized to fix {fix.source_id or '?'} at t={fix.t_s:.2f} s"
                f" ({math.hypot(ex, ey):.1f} m away)"
            )
        else:
            p = self._bias_as_fused(self._uncertainty((acc_x, acc_y)))
            # Outlier gate: a fix that disagrees with the dead-reckoned pose beyond what both
            # uncertainties allow (chi-square, 3 DoF) is a bad read or a bad PnP: not used.
            e = np.array([ex, ey, _wrap(fix.theta_rad - theta_then)])
            s_inv = np.linalg.inv(p[:3, :3] + r)  # both positive definite: so is the sum
            if float(e @ s_inv @ e) > self.params.fixes.gate_chi2:
                self.rejected["fix gated (chi-square)"] += 1
                return False
            gain = p[:, :3] @ s_inv  # the Kalman gain, 4x3 (the fix sees x, y, theta)
            move_x, move_y, turn, bias_step = gain @ e
            # Heading: the kappa-weighted part of seed Eq. 11 is sigma_s / sqrt(kappa) ~ 1 rad
            # wide and moves the packet by only 2-4 % of a sub-degree gap per step, so the
            # heading innovation is applied as a rotation (the theta channel of I_motion).
            self._network.translate(0.0, 0.0, float(turn))
            target = (x + float(move_x), y + float(move_y), _wrap(theta + float(turn)))
            # The fix alone drives the settle: the HD population of the last step points
            # where the heading was before the fix, and held through the settle it kept
            # part of the correction from landing (0.01-0.03 deg a fix, which the bias
            # state then read as a gyro bias; short route MaxAE 0.206 m with it held,
            # 0.127 m without). The HD input resumes at the next network step.
            self._network.settle(target)
            if self._network.lost:
                self._network.reset(*target)
            posterior = p - gain @ p[:3, :]
            self._p_fix = 0.5 * (posterior + posterior.T)
            self._fusion.correct_gyro_bias(float(bias_step), float(self._p_fix[3, 3]))
            self._learn_scale(fix, r, acc_x, acc_y)
        self._last_fix = (fix.t_s, fix.x_m, fix.y_m, acc_x, acc_y)
        self._phi_global = _wrap(fix.theta_rad + (self._acc_heading - acc_heading))
        self._hd.restart_drift_correction()
        self._theta_at_tick = self._network.pose()[2]
        self._int_gyro = self._int_steer = 0.0
        self._dist_since_fix = 0.0
        self._time_since_fix = 0.0
        self._reset_bias_lever()
        return True
