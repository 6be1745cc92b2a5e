"""Velocity fusion (seed section 2.2): gyro, accelerometer, wheel speed and steering into u.

``u = (v_x, v_y, omega)`` in the body frame, the driving signal of the pose-cell network
(seed section 2.2, "fused via Kalman filtering"). Two decoupled linear Kalman filters, written
with scalar arithmetic because they run at 100-200 Hz in pure Python:

* **Longitudinal**, state ``(v, b_a)``: predicted with the forward accelerometer
  ``v' = a_x - b_a`` and corrected by the wheel speed times the learned odometry scale. A
  wheel-speed innovation beyond ``slip_gate_sigma`` is wheel slip and is not fused: the filter
  coasts on the accelerometer (for at most ``max_coast_s``, then it trusts the wheels again).
* **Yaw**, state ``(omega, b_g, b_s)``: corrected by the gyro (``z = omega + b_g``) and by
  the bicycle model (``z = v tan(alpha) / L``, seed Eq. 2 with the wheelbase L where the paper
  writes R_min), whose noise grows with speed. ``b_s`` is the ECU's steering-angle offset: a
  measured angle ``alpha = alpha_true + b_s`` makes the model read
  ``omega + (v / L) sec^2(alpha) b_s``. At standstill the bicycle model pins omega to 0, which
  makes the gyro bias observable; once moving, the gyro (bias known) makes the steering offset
  observable. Without ``b_s`` a 0.3 deg steering offset would be learned as a gyro bias of
  several mrad/s at driving speed, and the heading would drift by degrees per minute. A
  bicycle-model reading beyond ``yaw_model_gate_sigma`` of the prediction (wheels locked or
  stuck in a turn: the model says 0 while the gyro turns) is not fused, or that turn rate
  would be learned as gyro bias.

Nonholonomic: at the rear axle v_y = 0; a body origin ``l`` ahead of it moves sideways at
``v_y = omega * l``. Roll and pitch are neglected (flat roadway): gyro z is the yaw rate and
accelerometer x the longitudinal acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from localizer.core.params import VelocityFusionParams

_H_GYRO = (1.0, 1.0, 0.0)  # the gyro reads omega + b_g


@dataclass(frozen=True, slots=True)
class BodyVelocity:
    """u of seed section 2.2: body-frame velocity and yaw rate."""

    v_x_m_s: float
    v_y_m_s: float
    omega_rad_s: float


class VelocityFusion:
    """The two Kalman filters of the module docstring, fed sample by sample."""

    def __init__(self, params: VelocityFusionParams) -> None:
        self.params = params
        self.odometry_scale = 1.0
        self.reset(0.0)

    def reset(self, t_s: float, speed_m_s: float = 0.0) -> None:
        """Start at time ``t_s`` with the priors of the parameters.

        The speed is taken from the first wheel reading after the reset (not gated as slip).
        """
        p = self.params
        self._t = t_s
        # longitudinal: x = (v, b_a), P = [[pvv, pvb], [pvb, pbb]]
        self._v = speed_m_s
        self._ba = 0.0
        self._pvv, self._pvb = p.initial_speed_sigma**2, 0.0
        self._pbb = p.accel_bias_initial_sigma**2
        # yaw: x = (w, b_g, b_s), P 3x3
        # Plain floats, not numpy: a 3-state update runs 200 times a second per method and
        # small-array numpy calls cost more than the arithmetic.
        self._yaw = [0.0, 0.0, 0.0]
        # omega starts wide open: the first readings set it, and none of a first
        # transient is mistaken for a steering offset (which stays until the gyro says)
        self._pyaw = [
            [1.0**2, 0.0, 0.0],
            [0.0, p.gyro_bias_initial_sigma**2, 0.0],
            [0.0, 0.0, p.steering_bias_initial_sigma**2],
        ]
        self._accel_x = 0.0
        self._t_accel = -math.inf
        self._t_gyro = -math.inf
        self._slip_since: float | None = None
        self._speed_known = False  # the first wheel reading after a reset is taken as is
        self.slipping = False
        self.slip_rejections = 0
        self.model_rejections = 0  # bicycle-model yaw rates gated out (yaw_model_gate_sigma)
        self.omega_gyro_rad_s = 0.0  # last bias-corrected gyro rate
        self.omega_steer_rad_s = 0.0  # last bicycle-model rate
        self._steering = 0.0

    # ------------------------------------------------------------------ prediction
    def _predict(self, t_s: float) -> None:
        dt = t_s - self._t
        if dt <= 0.0:
            return
        p = self.params
        self._t = t_s
        fresh = t_s - self._t_accel <= p.imu_timeout_s
        accel = self._accel_x - self._ba if fresh else 0.0
        q_v = (p.accel_noise_density if fresh else p.vehicle_accel_density) ** 2 * dt
        self._v += accel * dt
        # P = F P F' + Q with F = [[1, -dt], [0, 1]] (with a fresh accelerometer)
        if fresh:
            pvv = self._pvv - 2.0 * dt * self._pvb + dt * dt * self._pbb
            pvb = self._pvb - dt * self._pbb
            self._pvv, self._pvb = pvv, pvb
        self._pvv += q_v
        self._pbb += p.accel_bias_random_walk**2 * dt
        # yaw: random walks on omega, the gyro bias and the steering offset
        self._pyaw[0][0] += p.yaw_accel_density**2 * dt
        self._pyaw[1][1] += p.gyro_bias_random_walk**2 * dt
        self._pyaw[2][2] += p.steering_bias_random_walk**2 * dt

    # ------------------------------------------------------------------ yaw updates
    def _update_yaw(
        self, z: float, h: tuple[float, float, float], r: float, gate_sigma: float = math.inf
    ) -> bool:
        """Update of (omega, b_g, b_s) with z = h . x + noise(r) (Joseph-free: P is small),
        unless the innovation exceeds ``gate_sigma`` standard deviations; True if fused."""
        P, x = self._pyaw, self._yaw
        ph = [P[i][0] * h[0] + P[i][1] * h[1] + P[i][2] * h[2] for i in range(3)]
        s = h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2] + r
        innovation = z - (h[0] * x[0] + h[1] * x[1] + h[2] * x[2])
        if innovation * innovation > gate_sigma * gate_sigma * s:
            return False
        k = [v / s for v in ph]
        for i in range(3):
            x[i] += k[i] * innovation
            row = P[i]
            for j in range(3):
                row[j] -= k[i] * ph[j]
        return True

    def on_imu(self, t_s: float, gyro_z_rad_s: float, accel_x_m_s2: float) -> None:
        """Fuse one IMU reading (yaw-rate gyro and forward accelerometer)."""
        self._predict(t_s)
        dt = t_s - self._t_gyro
        self._t_gyro = t_s
        sample_period = min(max(dt, 1e-3), 0.1) if math.isfinite(dt) else 0.01
        r = self.params.gyro_noise_density**2 / sample_period  # discrete white-noise variance
        self._update_yaw(gyro_z_rad_s, _H_GYRO, r)
        self.omega_gyro_rad_s = gyro_z_rad_s - self._yaw[1]
        self._accel_x = accel_x_m_s2
        self._t_accel = t_s

    # ------------------------------------------------------------------ odometry updates
    def on_odometry(self, t_s: float, speed_m_s: float, steering_rad: float) -> None:
        """Fuse one ECU reading: wheel speed (gated against slip) and steering (bicycle model)."""
        p = self.params
        self._predict(t_s)
        z = speed_m_s * self.odometry_scale
        if not self._speed_known:
            self._v, self._pvv, self._pvb = z, p.wheel_speed_sigma**2, 0.0
            self._speed_known = True
        s = self._pvv + p.wheel_speed_sigma**2
        innovation = z - self._v
        coasting_too_long = self._slip_since is not None and t_s - self._slip_since > p.max_coast_s
        if innovation * innovation > p.slip_gate_sigma**2 * s and not coasting_too_long:
            if self._slip_since is None:
                self._slip_since = t_s
            self.slipping = True
            self.slip_rejections += 1
        else:
            if coasting_too_long:
                # The accelerometer could not be trusted this long: restart from the wheels.
                self._pvv += innovation * innovation
                s = self._pvv + p.wheel_speed_sigma**2
            self._slip_since = None
            self.slipping = False
            k_v, k_b = self._pvv / s, self._pvb / s
            self._v += k_v * innovation
            self._ba += k_b * innovation
            pvv, pvb = self._pvv, self._pvb
            self._pvv = pvv - k_v * pvv
            self._pvb = pvb - k_v * pvb
            self._pbb -= k_b * pvb
        # Bicycle model (seed Eq. 2): omega = v tan(alpha) / L, noisier with speed and steering.
        tan_a = math.tan(steering_rad)
        wheelbase = p.wheelbase_m
        omega_steer = self._v * tan_a / wheelbase
        d_omega_d_alpha = self._v / (wheelbase * math.cos(steering_rad) ** 2)
        dtan = d_omega_d_alpha * p.steering_sigma
        # The model's error is not white when moving (tyre slip angles, understeer grow with
        # speed and lateral acceleration, for seconds at a time): its noise grows with speed,
        # so at driving speed the gyro carries the yaw rate and the bias is learned at rest.
        model_sigma = p.yaw_rate_model_sigma + p.yaw_rate_model_sigma_per_speed * abs(self._v)
        r = dtan * dtan + (tan_a / wheelbase) ** 2 * self._pvv + model_sigma**2
        if not self._update_yaw(omega_steer, (1.0, 0.0, d_omega_d_alpha), r,
                                p.yaw_model_gate_sigma):
            self.model_rejections += 1
        self.omega_steer_rad_s = omega_steer - d_omega_d_alpha * self._yaw[2]
        self._steering = steering_rad

    # ------------------------------------------------------------------ outputs
    def velocity(self) -> BodyVelocity:
        """u = (v_x, v_y, omega) in the body frame."""
        lever = self.params.reference_ahead_of_rear_axle_m
        w = float(self._yaw[0])
        return BodyVelocity(self._v, w * lever, w)

    @property
    def speed_m_s(self) -> float:
        return self._v

    @property
    def gyro_bias_rad_s(self) -> float:
        return float(self._yaw[1])

    @property
    def gyro_bias_variance(self) -> float:
        return float(self._pyaw[1][1])

    def correct_gyro_bias(self, step_rad_s: float, variance: float) -> None:
        """What an outside filter (the CAN's fixes) learned of the gyro bias: it should move
        by ``step_rad_s`` and be known to ``variance``. Applied as the scalar measurement of
        b_g that has exactly that effect, so that omega and the steering offset, which the
        gyro and the bicycle model tie to b_g, move with it (a bias moved alone would slide
        back along what they cannot tell apart). A variance no smaller than the bias's own
        just moves it."""
        if not (math.isfinite(step_rad_s) and math.isfinite(variance) and variance > 0.0):
            return
        prior = self._pyaw[1][1]
        if variance >= prior:
            self._yaw[1] += step_rad_s
            return
        # posterior variance prior·r / (prior + r) = variance; gain prior / (prior + r)
        r = prior * variance / (prior - variance)
        target = self._yaw[1] + step_rad_s * (prior + r) / prior
        self._update_yaw(target, (0.0, 1.0, 0.0), r)

    @property
    def steering_bias_rad(self) -> float:
        """The estimated ECU steering-angle offset (measured minus true)."""
        return float(self._yaw[2])

    @property
    def accel_bias_m_s2(self) -> float:
        return self._ba


class OdometryScaleEstimator:
    """Learns the wheel-odometry scale from consecutive absolute fixes.

    Between two fixes, the chord measured by the fixes (their displacement along the
    odometry's chord) over the chord integrated from the scaled odometry is the residual scale
    error. The ratio less one, linear in the fixes' errors, is filtered by a scalar Kalman
    filter (on the log of the scale) whose measurement noise is the chord's σ over its length,
    with a slow random walk per travelled metre. Short chords and implausible ratios are not
    used.
    """

    def __init__(
        self,
        prior_sigma: float,
        process_sigma_per_sqrt_m: float,
        min_chord_m: float,
        gate: float,
    ) -> None:
        self._log_scale = 0.0
        self._variance = prior_sigma**2
        self._process = process_sigma_per_sqrt_m**2
        self._min_chord = min_chord_m
        self._gate = gate
        self.updates = 0

    @property
    def scale(self) -> float:
        return math.exp(self._log_scale)

    @property
    def relative_sigma(self) -> float:
        """Standard deviation of the scale, relative (0.01 = 1 %)."""
        return math.sqrt(self._variance)

    def travel(self, distance_m: float) -> None:
        """Let the scale uncertainty grow with the distance travelled."""
        self._variance += self._process * abs(distance_m)

    def update(self, fix_chord_m: float, odometry_chord_m: float, chord_sigma_m: float) -> bool:
        """Fuse one fix-to-fix chord (the fixes' displacement along the odometry's chord,
        with its standard deviation from both fixes); return whether it was used."""
        if odometry_chord_m < self._min_chord or fix_chord_m <= 0.0:
            return False
        ratio = fix_chord_m / odometry_chord_m
        if abs(ratio - 1.0) > self._gate:
            return False
        noise = (chord_sigma_m / odometry_chord_m) ** 2
        gain = self._variance / (self._variance + noise)
        # ratio − 1, not log(ratio): the ratio is linear in the fixes' errors, so this
        # step is unbiased (the log's is short by half the noise; gains of 1e-3 make
        # the two the same otherwise)
        self._log_scale += gain * (ratio - 1.0)
        self._variance *= 1.0 - gain
        self.updates += 1
        return True
