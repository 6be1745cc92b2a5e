"""Frozen parameter sets of the biomimetic localizer core (seed section 2, docs/method.md).

Every field carries its unit and where its default comes from: "seed Table 3" / "seed
Table A1" are the paper's values; "ADIS16448" is the IMU grade of the EuRoC datasets;
"here" marks a value this implementation had to choose because the paper is silent, with the
reason next to it. ``__post_init__`` raises ``ValueError`` naming the bad field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from localizer.core.kalman import CHI2_3DOF_999


def require(obj: object, name: str, ok: bool, rule: str) -> None:
    """Raise ValueError naming ``obj.name`` and its value unless ``ok``."""
    if not ok:
        raise ValueError(f"{type(obj).__name__}.{name} = {getattr(obj, name)!r}: must be {rule}")


def require_finite(obj: object) -> None:
    """Raise ValueError for the first non-finite numeric field of a dataclass instance."""
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if isinstance(value, float | int) and not isinstance(value, bool):
            require(obj, f.name, math.isfinite(value), "finite")


@dataclass(frozen=True, slots=True)
class VelocityFusionParams:
    """Kalman filter fusing gyro, accelerometer, wheel speed and steering into u (seed
    section 2.2, docs/method.md#velocity-fusion)."""

    # [m] bicycle-model wheelbase L; the simulator's default vehicle (docs/simulator.md#vehicle)
    wheelbase_m: float = 3.0
    # [m] body-frame origin ahead of the rear axle; v_y = omega * this (0: origin on the axle). here
    reference_ahead_of_rear_axle_m: float = 0.0
    gyro_noise_density: float = 1.7e-4  # [rad/s/sqrt(Hz)] white gyro noise; ADIS16448 (EuRoC)
    gyro_bias_random_walk: float = 1.9e-5  # [rad/s^2/sqrt(Hz)] gyro bias walk; ADIS16448 (EuRoC)
    gyro_bias_initial_sigma: float = 0.01  # [rad/s] turn-on bias prior (0.57 deg/s MEMS); here
    accel_noise_density: float = 2.0e-3  # [m/s^2/sqrt(Hz)] white accel noise; ADIS16448 (EuRoC)
    accel_bias_random_walk: float = 3.0e-3  # [m/s^3/sqrt(Hz)] accel bias walk; ADIS16448 (EuRoC)
    accel_bias_initial_sigma: float = 0.1  # [m/s^2] turn-on accel bias prior; here
    wheel_speed_sigma: float = 0.03  # [m/s] ECU wheel-speed noise incl. quantization; here
    steering_sigma: float = 0.005  # [rad] steering-angle noise (0.3 deg); here
    # [rad] prior of the ECU steering-angle offset (0.6 deg: a mis-trimmed linkage); here
    steering_bias_initial_sigma: float = 0.01
    # [rad/sqrt(s)] drift of the steering offset (wear, tyre pressure); here
    steering_bias_random_walk: float = 1e-5
    # [rad/s] floor on the bicycle-model yaw-rate error (tyre slip, linkage play); here
    yaw_rate_model_sigma: float = 0.005
    # [rad/s per m/s] growth of that error with speed (slip angles, understeer: correlated over
    # seconds, so it must not be averaged down as white noise); here
    yaw_rate_model_sigma_per_speed: float = 0.002
    # [rad/s^2/sqrt(Hz)] process noise of the true yaw rate (how fast a vehicle can change it); here
    yaw_accel_density: float = 0.5
    # [sigma] wheel-speed innovations beyond this are slip and are not fused; here
    slip_gate_sigma: float = 4.0
    # [sigma] bicycle-model yaw rates beyond this from the gyro-driven prediction describe no
    # motion the vehicle makes (a locked or stuck wheel reading 0 in a turn, a spinning wheel)
    # and are not fused: fused, a zero speed in a turn pins omega to 0 and the gyro's real turn
    # rate is learned as bias. Clean recordings stay under 1 sigma (max 0.92 on the paper
    # route, 0.88 on the short one; docs/faults.md); here
    yaw_model_gate_sigma: float = 5.0
    max_coast_s: float = 3.0  # [s] longest coast on the accelerometer before trusting the wheels
    initial_speed_sigma: float = 1.0  # [m/s] speed prior at reset; here
    # [m/s^2/sqrt(Hz)] speed process noise when no accelerometer reading is fresh; here
    vehicle_accel_density: float = 3.0
    imu_timeout_s: float = 0.1  # [s] an accelerometer reading older than this is not used; here

    def __post_init__(self) -> None:
        require_finite(self)
        for name in (
            "wheelbase_m",
            "gyro_noise_density",
            "gyro_bias_random_walk",
            "gyro_bias_initial_sigma",
            "accel_noise_density",
            "accel_bias_random_walk",
            "accel_bias_initial_sigma",
            "wheel_speed_sigma",
            "steering_sigma",
            "steering_bias_initial_sigma",
            "steering_bias_random_walk",
            "yaw_rate_model_sigma",
            "yaw_accel_density",
            "slip_gate_sigma",
            "max_coast_s",
            "initial_speed_sigma",
            "vehicle_accel_density",
            "imu_timeout_s",
        ):
            require(self, name, getattr(self, name) > 0.0, "> 0")


@dataclass(frozen=True, slots=True)
class HeadDirectionParams:
    """Head-direction cell model of seed Eq. 1 and Appendix A
    (docs/method.md#head-direction-cells)."""

    # [-] number of HD cells N; spacing 2*pi/N must stay below sigma_theta (0.15 rad) so the
    # population input of seed Eq. 6 is smooth; here (the paper does not give N)
    n_cells: int = 64
    sigma_omega: float = 0.15  # [rad/s] angular-velocity tuning width; seed Table A1
    beta: float = 0.8  # [-] drift-correction influence factor; seed Table A1
    # [-] weight of (phi_odom - phi_IMU) in seed Eq. A6; Table A1 (which labels it "IMU": the
    # equation's placement is followed, docs/method.md#head-direction-cells)
    k1: float = 0.4
    # [-] weight of (phi_traj - phi_IMU) in seed Eq. A6; Table A1 (labelled "odometry" there)
    k2: float = 0.3
    lambda1: float = 1.0  # [1/m^2] position-tracking weight of J; seed Eq. A5, Table A1
    lambda2: float = 0.7  # [1/rad^2] direction-consistency weight of J; seed Eq. A5, Table A1
    lambda3: float = 0.3  # [s^2/rad^2] motion-smoothness weight of J; seed Eq. A5, Table A1
    horizon_s: float = 2.0  # [s] receding horizon T of J; here
    horizon_steps: int = 10  # [-] decision steps over the horizon; here
    # [s] k_c of seed Eq. A8, so that beta * omega_corr is dimensionless; here
    k_c: float = 1.0
    # [rad/s] speed-balance factor eta_omega of seed Eq. A3; 0 leaves the regulation signal as a
    # diagnostic only, because seed Eq. 6 already pulls the packet toward phi_hat; here
    eta_omega: float = 0.0
    eta_d: float = 1.0  # [-] displacement gain eta_d of seed Eq. A7; here
    # [m] farther than this from the roadway reference, phi_traj and omega_opt are not used; here
    max_reference_distance_m: float = 10.0

    def __post_init__(self) -> None:
        require_finite(self)
        require(self, "n_cells", self.n_cells >= 8, ">= 8")
        for name in ("sigma_omega", "horizon_s", "k_c", "eta_d", "max_reference_distance_m"):
            require(self, name, getattr(self, name) > 0.0, "> 0")
        for name in ("beta", "k1", "k2", "lambda1", "lambda2", "eta_omega"):
            require(self, name, getattr(self, name) >= 0.0, ">= 0")
        require(self, "lambda3", self.lambda3 > 0.0, "> 0 (keeps the tracking problem well posed)")
        require(self, "k1", self.k1 + self.k2 <= 1.0, "such that k1 + k2 <= 1")
        require(self, "horizon_steps", self.horizon_steps >= 1, ">= 1")


@dataclass(frozen=True, slots=True)
class PoseCellParams:
    """Continuous attractor network of pose cells, seed Eqs. 3-7 (docs/method.md#pose-cells).

    The network internals (kernel, sigmoid, resting level) are not given by the paper; they are
    chosen so that one compact packet (about 1.2 cells standard deviation) is a stable attractor,
    all external inputs stay below the firing threshold on their own, and the packet relaxes in
    a few time constants.
    """

    cell_size_m: float = 0.25  # [m] x/y cell size; here
    # [-] cells per side of the local x/y window (4 m): the packet (about 3 cells radius) plus
    # the recurrent kernel's reach (3 sigma = 4.5 cells) fit without wrapping round; here
    n_xy: int = 16
    n_theta: int = 36  # [-] heading cells (10 deg); decoded sub-cell; here
    c_x: float = 1.0  # [-] mapping coefficient of v_x in I_motion; seed Eq. 5, Table 3
    c_y: float = 1.0  # [-] mapping coefficient of v_y in I_motion; seed Eq. 5, Table 3
    c_theta: float = 1.0  # [-] mapping coefficient of omega in I_motion; seed Eq. 5, Table 3
    k_h: float = 1.2  # [-] heading-constraint intensity; seed Eq. 6, Table 3
    sigma_theta: float = 0.15  # [rad] heading-constraint bandwidth; seed Eq. 6, Table 3
    k_s: float = 1.2  # [-] semantic excitation gain; seed Eq. 11, Table 3
    sigma_s: float = 0.8  # [m] semantic correction range; seed Eq. 11, Table 3
    kappa: float = 0.7  # [m^2/rad^2] heading weight of the semantic input; seed Eq. 11, Table 3
    k_b: float = 1.5  # [-] boundary suppression gain; seed Eq. 12, Table 3
    # [s] network time constant tau of seed Eq. 3; the network is stepped with dt = tau; here
    tau_s: float = 0.1
    excitation_weight: float = 0.2  # [-] peak of the Gaussian recurrent weight W; here
    global_inhibition: float = 0.022  # [-] uniform inhibitory weight, fused into W; here
    kernel_sigma_xy_cells: float = 1.5  # [cells] width of W in x and y; here
    kernel_sigma_theta_cells: float = 1.5  # [cells] width of W in theta; here
    sigmoid_gain: float = 10.0  # [1/activity] slope of the sigmoid sigma(A), threshold at 0; here
    resting_potential: float = -1.0  # [activity] activity without input or recurrence; here
    decode_floor: float = -1.0  # [activity] cells above this weigh the sub-cell centroid; here
    decode_radius_cells: int = 4  # [cells] half-size of the centroid neighbourhood; here
    settle_max_iterations: int = 60  # [-] network steps while a pose fix is held; here
    # [cells] a fix has settled when three steps in a row each move the packet less; here
    settle_tolerance_cells: float = 1e-3
    # [m] a fix farther than this from the packet moves the window there (relocalization); the
    # semantic input (sigma_s = 0.8 m) pulls a packet reliably over about 2.5 sigma_s; here
    relocalize_distance_m: float = 2.0
    boundary_tile_cells: int = 96  # [cells] side of the cached boundary raster tile; here

    def __post_init__(self) -> None:
        require_finite(self)
        for name in (
            "cell_size_m",
            "sigma_theta",
            "sigma_s",
            "tau_s",
            "excitation_weight",
            "kernel_sigma_xy_cells",
            "kernel_sigma_theta_cells",
            "sigmoid_gain",
            "settle_tolerance_cells",
            "relocalize_distance_m",
        ):
            require(self, name, getattr(self, name) > 0.0, "> 0")
        for name in ("c_x", "c_y", "c_theta", "k_h", "k_s", "kappa", "k_b", "global_inhibition"):
            require(self, name, getattr(self, name) >= 0.0, ">= 0")
        require(self, "n_xy", self.n_xy >= 16 and self.n_xy % 2 == 0, "even and >= 16")
        require(self, "n_theta", self.n_theta >= 16 and self.n_theta % 2 == 0, "even and >= 16")
        require(self, "resting_potential", self.resting_potential < 0.0, "< 0 (below threshold)")
        require(self, "decode_floor", self.decode_floor < 0.0, "< 0 (below the firing threshold)")
        require(
            self,
            "decode_radius_cells",
            1 <= self.decode_radius_cells < min(self.n_xy, self.n_theta) // 2,
            "between 1 and half the smallest grid side",
        )
        require(self, "settle_max_iterations", self.settle_max_iterations >= 1, ">= 1")
        require(
            self,
            "boundary_tile_cells",
            self.boundary_tile_cells >= 2 * (self.n_xy + 2) and self.boundary_tile_cells % 2 == 0,
            "even and >= 2 * (n_xy + 2), so every window fits in a half-tile-aligned tile",
        )

    @property
    def theta_cell_rad(self) -> float:
        """Angular size of one heading cell [rad]."""
        return 2.0 * math.pi / self.n_theta


@dataclass(frozen=True, slots=True)
class FixFusionParams:
    """How pose fixes are weighed and used to learn the odometry scale (here: not in the paper)."""

    # [-] relative odometry-scale uncertainty before it is learned (covers a 1 % radius error)
    scale_prior_sigma: float = 0.02
    scale_process_sigma_per_sqrt_m: float = 2e-5  # [1/sqrt(m)] scale drift along the route; here
    min_chord_m: float = 10.0  # [m] shortest fix-to-fix chord used to learn the scale; here
    scale_gate: float = 0.05  # [-] chord ratios farther than this from 1 are rejected; here
    heading_process_density: float = 2e-4  # [rad/sqrt(s)] heading walk beyond the gyro; here
    position_process_density: float = 0.01  # [m/sqrt(m)] position walk per metre driven; here
    # [-] chi-square gate on a fix's disagreement with the dead-reckoned pose (3 DoF,
    # 99.9 %: a consistent fix is dropped once in a thousand); here
    gate_chi2: float = CHI2_3DOF_999

    def __post_init__(self) -> None:
        require_finite(self)
        for f in fields(self):
            require(self, f.name, getattr(self, f.name) > 0.0, "> 0")


@dataclass(frozen=True, slots=True)
class CanLocalizerParams:
    """Everything the streaming CAN localizer needs."""

    velocity: VelocityFusionParams = field(default_factory=VelocityFusionParams)
    head_direction: HeadDirectionParams = field(default_factory=HeadDirectionParams)
    pose_cells: PoseCellParams = field(default_factory=PoseCellParams)
    fixes: FixFusionParams = field(default_factory=FixFusionParams)
    # [s] the largest gap between two inputs that is integrated as one step; a longer gap is
    # a data outage, bridged at the last velocity in steps of this length (CanLocalizer.
    # _bridge_gap), and the status says so; here
    max_input_gap_s: float = 0.5

    def __post_init__(self) -> None:
        require_finite(self)
        require(self, "max_input_gap_s", self.max_input_gap_s > 0.0, "> 0")
