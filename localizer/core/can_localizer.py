"""The paper's localizer as a streaming object (seed section 2): velocity fusion -> HD cells
-> the pose-cell CAN, corrected by sign fixes.

Per input sample (100 Hz IMU and odometry), :meth:`CanLocalizer._advance` does one step of
the whole system::

    u = fusion.velocity()                         # velocity fusion (seed section 2.2)
    network.translate(u dt)                       # I_motion, path integration (seed Eq. 5)
    fixes.predict(step)                           # the dead-reckoning covariance grows
    every tau: hd.update(...); network.step(hd)   # seed Eq. 1, then Eqs. 3-6 and 12

A pose fix (seed Eq. 11) is compared with the estimate at its own time stamp (the odometry
integrated since, from :class:`~localizer.core.history.OdometryHistory`, is added back);
farther than ``relocalize_distance_m`` the window moves there and a fresh packet starts at
the fix (a fix is never silently lost outside the window); otherwise
:class:`~localizer.core.fix_fusion.FixFusion` gates it and gives the Kalman correction of
position, heading and gyro bias, and the network settles on the corrected pose as
I_semantic (the paper injects at the fix itself: the gain-1 case). The heading correction
is applied as a rotation through the theta channel of I_motion, because the heading part
of seed Eq. 11 (width sigma_s / sqrt(kappa), about 1 rad) moves a packet by only a few
percent of a sub-degree gap per step. The fix alone drives the settle: the HD population
of the last step points where the heading was before the fix and resumes at the next
network step. The bias step goes to the velocity fusion, and the odometry scale is
learned from chords between fixes (:meth:`FixFusion.learn_scale`).

Inputs that are out of time order, non-finite or implausible are rejected and counted
(:class:`~localizer.core.inputs.InputScreen`); the status string says so. The estimate is
never NaN.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from localizer.core.fix_fusion import FixAnchor, FixFusion, pose_covariance
from localizer.core.hd_cells import HeadDirectionCells, HeadDirectionState
from localizer.core.history import OdometryHistory
from localizer.core.inputs import InputLimits, InputScreen, valid_initial_pose
from localizer.core.motion import BodyVelocity, VelocityFusion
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
    wrap_angle,
)

_EVENT_SHOWN_S = 1.0  # [s] how long a one-off event (relocalization, re-seed) stays in the status
# [m/s] below this the fusion's bicycle model pins the yaw rate (VelocityFusion), so a gyro
# bias error turns no heading
_MOVING_SPEED_M_S = 0.1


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
        limits: InputLimits | None = None,
    ) -> None:
        self.params = params if params is not None else CanLocalizerParams()
        p = self.params
        self._fusion = VelocityFusion(p.velocity)
        self._network = PoseCellNetwork(p.pose_cells, boundary)
        self._hd = HeadDirectionCells(p.head_direction, roadway)
        self._fixes = FixFusion(p.fixes, p.velocity.gyro_bias_random_walk)
        self._screen = InputScreen(limits)
        # Odometry integrals (x, y, heading) since the reset: latency compensation and chords.
        self._history = OdometryHistory(self._screen.limits.max_fix_age_s)
        self._initialised = False
        self._t = 0.0
        self._event = ""
        self._event_until = -math.inf

    # ------------------------------------------------------------------ protocol
    def reset(self, initial: PoseFix) -> None:
        """Start at ``initial`` (its covariance is the initial uncertainty); clears all state."""
        if not valid_initial_pose(initial):
            raise InputError(
                f"CanLocalizer.reset: initial pose {initial!r} is not a finite 3-DoF pose with a"
                " finite, symmetric positive definite 3x3 covariance"
            )
        cov = np.asarray(initial.covariance, dtype=float)
        p = self.params
        self._t = initial.t_s
        self._fusion.reset(initial.t_s)
        self._fusion.odometry_scale = 1.0
        self._network.reset(initial.x_m, initial.y_m, initial.theta_rad)
        self._hd.reset()
        self._next_tick = initial.t_s + p.pose_cells.tau_s
        self._last_tick_t = initial.t_s
        self._theta_at_tick = wrap_angle(initial.theta_rad)
        self._int_gyro = self._int_steer = 0.0
        self._omega_reg = 0.0
        self._phi_global = wrap_angle(initial.theta_rad)
        self._last_hd: HeadDirectionState | None = None
        self._acc_x = self._acc_y = self._acc_heading = 0.0
        self._history.reset(self._t, (0.0, 0.0, 0.0))
        anchor = FixAnchor(initial.t_s, initial.x_m, initial.y_m, 0.0, 0.0)
        self._fixes.reset(anchor, cov, self._fusion.gyro_bias_variance)
        self._screen.reset()
        self._event = ""
        self._event_until = -math.inf
        self._initialised = True

    def on_imu(self, sample: ImuSample) -> bool:
        """Fuse one IMU sample and path-integrate up to its time."""
        if not self._screen.imu(sample, self._initialised, self._t):
            return False
        dt = sample.t_s - self._t
        self._fusion.on_imu(sample.t_s, sample.gyro_rad_s[2], sample.accel_m_s2[0])
        self._advance(sample.t_s, dt)
        return True

    def on_odometry(self, sample: OdometrySample) -> bool:
        """Fuse one wheel-speed/steering sample and path-integrate up to its time."""
        if not self._screen.odometry(sample, self._initialised, self._t):
            return False
        dt = sample.t_s - self._t
        self._fusion.on_odometry(sample.t_s, sample.speed_m_s, sample.steering_rad)
        if self._fusion.model_rejections:  # a wheel reading that describes no motion made
            self._screen.rejected["odometry yaw model gated"] = self._fusion.model_rejections
        self._advance(sample.t_s, dt)
        return True

    def on_fix(self, fix: PoseFix | None) -> bool:
        """Correct with an absolute pose fix (seed Eq. 11); None is "no fix" and does nothing."""
        if fix is None:
            return False
        cov = self._screen.fix(fix, self._initialised, self._t, self._fixes.anchor.t_s)
        if cov is None:
            return False
        odometry_then = self._history.at(fix.t_s)
        if odometry_then is None:  # before the reset: older than anything known
            self._screen.rejected["fix stale"] += 1
            return False
        return self._apply_fix(fix, pose_covariance(cov), odometry_then)

    def estimate(self) -> PoseEstimate:
        """Current pose, confidence in [0, 1] and status; never NaN.

        confidence = min(1, packet strength) * sigma_s^2 / (sigma_s^2 + tr(P_xy) / 2), with
        P_xy the dead-reckoning position covariance (:class:`FixFusion`)."""
        if not self._initialised:
            return PoseEstimate(0.0, 0.0, 0.0, 0.0, 0.0, self._status("not initialised"))
        x, y, theta = self._network.pose()
        sigma_s2 = self.params.pose_cells.sigma_s**2
        variance = self._fixes.position_variance((self._acc_x, self._acc_y))
        confidence = (min(1.0, self._network.packet_strength) * sigma_s2
                      / (sigma_s2 + 0.5 * variance))
        return PoseEstimate(self._t, x, y, theta, confidence, self._status("ok"))

    # ------------------------------------------------------------------ diagnostics
    @property
    def rejected(self) -> Counter[str]:
        """Rejected inputs by reason."""
        return self._screen.rejected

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
    def fix_fusion(self) -> FixFusion:
        """The dead-reckoning covariance between fixes and its fix update."""
        return self._fixes

    @property
    def head_direction(self) -> HeadDirectionState | None:
        """The HD population at the last network step."""
        return self._last_hd

    # ------------------------------------------------------------------ one step
    def _advance(self, t_s: float, dt: float) -> None:
        """Path integration over (t - dt, t] with the current u, then any due network step."""
        self._t = t_s
        if dt <= 0.0:
            return
        if dt > self.params.max_input_gap_s:
            self._bridge_gap(t_s, dt)
            return
        u = self._fusion.velocity()
        step_x, step_y = self._path_integrate(u, dt)  # I_motion, seed Eq. 5
        self._fixes.predict(step_x, step_y, dt, abs(u.v_x_m_s) >= _MOVING_SPEED_M_S)
        self._history.append(t_s, (self._acc_x, self._acc_y, self._acc_heading))
        if t_s >= self._next_tick:
            self._network_step()  # seed Eq. 1, then Eqs. 3-6 and 12

    def _path_integrate(self, u: BodyVelocity, dt: float) -> tuple[float, float]:
        """Move the packet by u over ``dt`` (midpoint heading) and keep the odometry
        integrals; the step (x, y) in the map frame [m]."""
        pc = self.params.pose_cells
        dtheta = pc.c_theta * (u.omega_rad_s + self._omega_reg) * dt
        theta_mid = self._network.heading() + 0.5 * dtheta
        cos_m, sin_m = math.cos(theta_mid), math.sin(theta_mid)
        step_x = (u.v_x_m_s * cos_m - u.v_y_m_s * sin_m) * dt
        step_y = (u.v_x_m_s * sin_m + u.v_y_m_s * cos_m) * dt
        self._network.translate(pc.c_x * step_x, pc.c_y * step_y, dtheta)
        self._acc_x += step_x
        self._acc_y += step_y
        self._acc_heading += dtheta
        self._int_gyro += self._fusion.omega_gyro_rad_s * dt
        self._int_steer += self._fusion.omega_steer_rad_s * dt
        self._phi_global = wrap_angle(self._phi_global + u.omega_rad_s * dt)
        return step_x, step_y

    def _network_step(self) -> None:
        """One HD update (seed Eq. 1) and one CAN step (seed Eq. 3) at the current time."""
        tau = self.params.pose_cells.tau_s
        x, y, theta = self._network.pose()
        u = self._fusion.velocity()
        hd = self._hd.update(
            phi_imu=wrap_angle(self._theta_at_tick + self._int_gyro),
            phi_odom=wrap_angle(self._theta_at_tick + self._int_steer),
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

    def _bridge_gap(self, t_s: float, dt: float) -> None:
        """A data outage of ``dt`` [s] ending at ``t_s``: the vehicle is taken to keep its
        last velocity (the constant-velocity prediction the EKF makes too), integrated in
        steps of at most ``max_input_gap_s``; the fix fusion's covariance grows over it as
        over any dead reckoning, so the next fixes pull the estimate back. Holding the pose
        instead would leave a moving vehicle v * dt behind, beyond the front end's jump gate
        (docs/faults.md), for good."""
        n = math.ceil(dt / self.params.max_input_gap_s)
        u = self._fusion.velocity()
        moving = abs(u.v_x_m_s) >= _MOVING_SPEED_M_S
        t0, step_dt = t_s - dt, dt / n
        for k in range(1, n + 1):
            step_x, step_y = self._path_integrate(u, step_dt)
            self._fixes.predict(step_x, step_y, step_dt, moving)
            self._history.append(t0 + k * step_dt, (self._acc_x, self._acc_y,
                                                    self._acc_heading))
        self._hold(f"input gap of {dt:.2f} s: bridged at the last velocity")

    def _hold(self, event: str) -> None:
        """After a data outage: the network's clock restarts now."""
        self._note(event)
        self._next_tick = self._t + self.params.pose_cells.tau_s
        self._last_tick_t = self._t
        self._int_gyro = self._int_steer = 0.0
        self._theta_at_tick = self._network.pose()[2]

    # ------------------------------------------------------------------ fixes
    def _apply_fix(self, fix: PoseFix, r: np.ndarray,
                   odometry_then: tuple[float, ...]) -> bool:
        """Relocalize to, or fuse, a screened fix with covariance ``r`` (module docstring)."""
        acc_x, acc_y, acc_heading = odometry_then
        x, y, theta = self._network.pose()
        # The estimate at the fix's time: now minus the odometry integrated since then.
        x_then = x - (self._acc_x - acc_x)
        y_then = y - (self._acc_y - acc_y)
        theta_then = theta - (self._acc_heading - acc_heading)
        ex, ey = fix.x_m - x_then, fix.y_m - y_then
        if math.hypot(ex, ey) > self.params.pose_cells.relocalize_distance_m:
            self._network.reset(x + ex, y + ey, theta + wrap_angle(fix.theta_rad - theta_then))
            self._fixes.relocalize(r, self._fusion.gyro_bias_variance, fix.x_m, fix.y_m,
                                   (acc_x, acc_y))
            self._note(
                f"relocalized to fix {fix.source_id or '?'} at t={fix.t_s:.2f} s"
                f" ({math.hypot(ex, ey):.1f} m away)"
            )
        else:
            innovation = np.array([ex, ey, wrap_angle(fix.theta_rad - theta_then)])
            update = self._fixes.update(innovation, r, (acc_x, acc_y),
                                        self._fusion.gyro_bias_variance)
            if update is None:  # a bad read or a bad PnP: beyond what both uncertainties allow
                self._screen.rejected["fix gated (chi-square)"] += 1
                return False
            move_x, move_y, turn, bias_step = update.correction
            self._network.translate(0.0, 0.0, float(turn))
            target = (x + float(move_x), y + float(move_y), wrap_angle(theta + float(turn)))
            self._network.settle(target)  # I_semantic held, seed Eq. 11
            if self._network.lost:
                self._network.reset(*target)
            self._fusion.correct_gyro_bias(float(bias_step), self._fixes.bias_variance)
            scale = self._fixes.learn_scale(fix.x_m, fix.y_m, r, (acc_x, acc_y))
            if scale is not None:
                self._fusion.odometry_scale = scale
        self._fixes.restart(FixAnchor(fix.t_s, fix.x_m, fix.y_m, acc_x, acc_y))
        self._phi_global = wrap_angle(fix.theta_rad + (self._acc_heading - acc_heading))
        self._hd.restart_drift_correction()
        self._theta_at_tick = self._network.pose()[2]
        self._int_gyro = self._int_steer = 0.0
        return True

    # ------------------------------------------------------------------ status
    def _status(self, base: str) -> str:
        text = self._event if self._t <= self._event_until else base
        return text + self._screen.summary()

    def _note(self, event: str) -> None:
        self._event = event
        self._event_until = self._t + _EVENT_SHOWN_S
