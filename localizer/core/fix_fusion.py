"""Fix fusion: the dead-reckoning covariance of the CAN localizer between pose fixes, and
the gated Kalman update that weighs each fix against it.

The state is the error of the dead-reckoned estimate, ``(x, y, theta, b)`` in
[m, m, rad, rad/s] (``b`` the gyro bias). Its covariance ``P_f`` is known right after a
fix; between fixes it is carried along the odometry chord ``d = (dx, dy)`` driven since
(``predict`` accumulates what the carry needs, ``covariance`` evaluates it)::

    P(t) = F P_f F' + Q,   F = | 1  0  -dy   my |      m = sum over moving steps of tau * step
                               | 0  1   dx  -mx |      (tau: the driving time before each
                               | 0  0    1   -T |       step, T: the driving time in all)
                               | 0  0    0    1 |

A heading error turns the chord (the position moves by theta * (-dy, dx)); a bias error
grows the heading by -b T and moves the position by -b J m (J a quarter turn; at constant
speed m is the chord times T / 2). Q adds the odometry scale error along the chord
(``sigma_k^2 d d'``), a heading walk ``q_theta t`` with its share across the chord
(``q_theta t / 3 |d|^2``, correlated with the heading by ``q_theta t / 2`` per metre), a
position walk per metre driven and the bias random walk. Standing still adds no bias
lever: the velocity fusion's bicycle model pins the yaw rate at rest.

A fix z = (x, y, theta) with covariance R is compared with the estimate at its own time
and used through :func:`localizer.core.kalman.gated_update` (H = [I_3 0], chi-square gate,
the 4 x 3 gain): the position and heading steps go to the pose-cell network, the bias step
to the velocity fusion, and ``P_f`` becomes the posterior, so the bias's correlations carry
over to the next fix and fixes teach the bias while driving, as an EKF's bias state learns.
The bias variance is never taken above the velocity fusion's own, which also learns the
bias at standstill.

The odometry scale is learned from chords of at least ``min_chord_m``: the fixes'
displacement along the odometry chord over the chord's length (linear in the fixes'
errors), with the chord's sigma from both ends' covariances; each chord starts at the fix
that ended the previous one, so that both ends are alike (PnP's range-dependent bias would
otherwise shorten chords from one sign's last, close fix to the next one's first, far fix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from localizer.core.kalman import KalmanUpdate, gated_update
from localizer.core.motion import OdometryScaleEstimator
from localizer.core.params import FixFusionParams
from localizer.types import FloatArray


@dataclass(frozen=True, slots=True)
class FixAnchor:
    """Where the dead reckoning restarted: the fix's time and position in the map [s, m],
    and the odometry integral (x, y) [m] at that time."""

    t_s: float
    x_m: float
    y_m: float
    odometry_x_m: float
    odometry_y_m: float


@dataclass(frozen=True, slots=True)
class _ChordStart:
    x_m: float
    y_m: float
    odometry_x_m: float
    odometry_y_m: float
    position_covariance: FloatArray  # 2 x 2, of the fix that starts the chord


def pose_covariance(covariance: FloatArray) -> FloatArray:
    """A symmetric, positive definite 3 x 3 pose covariance (x, y, theta): ``covariance``
    symmetrized, with a floor of 1e-8 m^2 and 1e-10 rad^2 on the diagonal."""
    c = np.asarray(covariance, dtype=float)
    return 0.5 * (c + c.T) + np.diag([1e-8, 1e-8, 1e-10])


class FixFusion:
    """The module's filter: :meth:`predict` per odometry step, :meth:`covariance` and
    :meth:`position_variance` at any time, :meth:`update` per fix (or :meth:`relocalize`)."""

    def __init__(self, params: FixFusionParams, gyro_bias_random_walk: float) -> None:
        self.params = params
        self._bias_walk2 = gyro_bias_random_walk**2  # [rad^2/s^3]
        # Until the first reset: at the origin, a metre and a radian of uncertainty.
        self.reset(FixAnchor(0.0, 0.0, 0.0, 0.0, 0.0), np.eye(3), 0.0)

    def reset(self, anchor: FixAnchor, pose_cov: FloatArray, bias_variance: float) -> None:
        """Start at ``anchor`` with a pose covariance (3 x 3, as given) and the bias variance;
        the scale is unknown again (its prior)."""
        p = self.params
        self.scale = OdometryScaleEstimator(
            p.scale_prior_sigma, p.scale_process_sigma_per_sqrt_m, p.min_chord_m, p.scale_gate
        )
        self._chord = _ChordStart(anchor.x_m, anchor.y_m, anchor.odometry_x_m,
                                  anchor.odometry_y_m, pose_cov[:2, :2].copy())
        self._p_fix = _with_bias(pose_covariance(pose_cov), bias_variance)
        self.restart(anchor)

    @property
    def anchor(self) -> FixAnchor:
        """The last fix the dead reckoning restarted from."""
        return self._anchor

    # ------------------------------------------------------------------ predict
    def predict(self, step_x_m: float, step_y_m: float, dt_s: float, moving: bool) -> None:
        """One odometry step (map frame) over ``dt_s``; ``moving``: the vehicle drives (a
        bias error turns the heading only then)."""
        travelled = math.hypot(step_x_m, step_y_m)
        self._distance_m += travelled
        self._time_s += dt_s
        if moving:
            # A bias error δb has turned the heading by −δb·τ after τ of driving, so this
            # step moved the position by −δb·τ·J·step.
            tau = self._turn_s + 0.5 * dt_s
            self._lever_x += tau * step_x_m
            self._lever_y += tau * step_y_m
            self._turn_s += dt_s
        self.scale.travel(travelled)

    def covariance(self, odometry_xy: tuple[float, float]) -> FloatArray:
        """P(t) of the module docstring (4 x 4) with the chord ending at the odometry
        integral ``odometry_xy`` (now, or at a fix's time)."""
        f = self.params
        t = self._time_s
        dx = odometry_xy[0] - self._anchor.odometry_x_m
        dy = odometry_xy[1] - self._anchor.odometry_y_m
        mx, my, turn_s = self._lever_x, self._lever_y, self._turn_s
        transition = np.array([[1.0, 0.0, -dy, my], [0.0, 1.0, dx, -mx],
                               [0.0, 0.0, 1.0, -turn_s], [0.0, 0.0, 0.0, 1.0]])
        p = transition @ self._p_fix @ transition.T  # F P_f F'
        scale = self.scale.relative_sigma**2
        walked = f.heading_process_density**2 * t  # heading walk
        across = walked / 3.0  # its position variance per m² of chord, across it
        tied = 0.5 * walked  # its heading-position covariance per m of chord
        walk = f.position_process_density**2 * self._distance_m
        p[0, 0] += scale * dx * dx + across * dy * dy + walk
        p[1, 1] += scale * dy * dy + across * dx * dx + walk
        p[0, 1] += (scale - across) * dx * dy
        p[1, 0] = p[0, 1]
        p[0, 2] -= tied * dy
        p[2, 0] = p[0, 2]
        p[1, 2] += tied * dx
        p[2, 1] = p[1, 2]
        p[2, 2] += walked
        p[3, 3] += self._bias_walk2 * t
        return p

    def position_variance(self, odometry_xy: tuple[float, float]) -> float:
        """Trace of the position block of :meth:`covariance` [m^2], in scalar arithmetic
        (it runs for every estimate)."""
        f = self.params
        t = self._time_s
        dx = odometry_xy[0] - self._anchor.odometry_x_m
        dy = odometry_xy[1] - self._anchor.odometry_y_m
        mx, my = self._lever_x, self._lever_y
        (p00, _, p02, p03), (_, p11, p12, p13), (_, _, p22, p23), (_, _, _, p33) = (
            self._p_fix.tolist())
        # rows of F: x = (1, 0, −dy, my), y = (0, 1, dx, −mx)
        xx = (p00 - 2.0 * dy * p02 + 2.0 * my * p03 + dy * dy * p22
              - 2.0 * dy * my * p23 + my * my * p33)
        yy = (p11 + 2.0 * dx * p12 - 2.0 * mx * p13 + dx * dx * p22
              - 2.0 * dx * mx * p23 + mx * mx * p33)
        chord2 = dx * dx + dy * dy
        walked = f.heading_process_density**2 * t
        return (xx + yy + (self.scale.relative_sigma**2 + walked / 3.0) * chord2
                + 2.0 * f.position_process_density**2 * self._distance_m)

    # ------------------------------------------------------------------ update
    def update(
        self,
        innovation: FloatArray,
        fix_cov: FloatArray,
        odometry_xy: tuple[float, float],
        bias_variance: float,
    ) -> KalmanUpdate | None:
        """Weigh a fix: ``innovation`` = fix − estimate at the fix's time (x, y, theta; the
        angle wrapped), ``fix_cov`` its covariance (from :func:`pose_covariance`),
        ``odometry_xy`` the odometry integral at its time, ``bias_variance`` the velocity
        fusion's. ``None`` if the chi-square gate rejects it (nothing changes); otherwise
        ``P_f`` becomes the posterior and the update's ``correction`` is (dx, dy, dtheta,
        db). Call :meth:`restart` once the fix is applied."""
        p = _bias_capped(self.covariance(odometry_xy), bias_variance)
        result = gated_update(p, innovation, fix_cov, self.params.gate_chi2, form="standard")
        if result is not None:
            self._p_fix = result.covariance
        return result

    @property
    def bias_variance(self) -> float:
        """The bias variance right after the last fix [rad^2/s^2]."""
        return float(self._p_fix[3, 3])

    def relocalize(self, fix_cov: FloatArray, bias_variance: float,
                   fix_x_m: float, fix_y_m: float, odometry_xy: tuple[float, float]) -> None:
        """The estimate jumped to a fix: its covariance is the fix's, uncorrelated with the
        bias; the next scale chord starts there."""
        self._p_fix = _with_bias(fix_cov, bias_variance)
        self._chord = _ChordStart(fix_x_m, fix_y_m, *odometry_xy, fix_cov[:2, :2].copy())

    def learn_scale(self, fix_x_m: float, fix_y_m: float, fix_cov: FloatArray,
                    odometry_xy: tuple[float, float]) -> float | None:
        """Learn the odometry scale from the chord since the chord's start once it is
        ``min_chord_m`` long (this fix then starts the next one); the new scale, or ``None``
        if it did not change."""
        c = self._chord
        acc_x, acc_y = odometry_xy
        odometry_chord = math.hypot(acc_x - c.odometry_x_m, acc_y - c.odometry_y_m)
        if odometry_chord < self.params.min_chord_m:
            return None
        ux = (acc_x - c.odometry_x_m) / odometry_chord
        uy = (acc_y - c.odometry_y_m) / odometry_chord
        fix_along = (fix_x_m - c.x_m) * ux + (fix_y_m - c.y_m) * uy
        both = fix_cov[:2, :2] + c.position_covariance
        sigma_along = math.sqrt(max(
            ux * ux * both[0, 0] + 2.0 * ux * uy * both[0, 1] + uy * uy * both[1, 1], 0.0))
        learned = self.scale.update(fix_along, odometry_chord, sigma_along)
        self._chord = _ChordStart(fix_x_m, fix_y_m, acc_x, acc_y, fix_cov[:2, :2].copy())
        return self.scale.scale if learned else None

    def restart(self, anchor: FixAnchor) -> None:
        """The dead reckoning restarts at ``anchor`` (a fix was applied)."""
        self._anchor = anchor
        self._distance_m = 0.0
        self._time_s = 0.0
        # Σ τ·step since the fix (τ the driving time before each step) and the driving time.
        self._lever_x = self._lever_y = 0.0
        self._turn_s = 0.0


def _with_bias(pose_cov: FloatArray, bias_variance: float) -> FloatArray:
    """4 x 4 (x, y, theta, b): ``pose_cov`` and the bias variance, uncorrelated."""
    out = np.zeros((4, 4))
    out[:3, :3] = pose_cov
    out[3, 3] = bias_variance
    return out


def _bias_capped(p: FloatArray, bias_variance: float) -> FloatArray:
    """``p`` with its bias variance no larger than ``bias_variance``, its correlations kept
    (a congruence: positive definite stays so)."""
    if 0.0 < bias_variance < p[3, 3]:
        shrink = math.sqrt(bias_variance / p[3, 3])
        p = p.copy()
        p[3, :] *= shrink
        p[:, 3] *= shrink
    return p
