"""What the vehicle is made of and what it leaves in a spec: the drivetrain and running
gear a scenario does not set (VehicleDynamics), and the names and model indices of its
parts (VehicleHandles, VehicleIds). Wheel order everywhere: WHEELS."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

# Wheel order used everywhere below: front-left, front-right, rear-left, rear-right.
WHEELS = ("front_left", "front_right", "rear_left", "rear_right")


@dataclass(frozen=True, slots=True)
class VehicleDynamics:
    """Physical details of the drivetrain and running gear that a scenario does not set.

    Defaults suit the VehicleConfig defaults (6 t, 0.45 m wheels); chosen so that a dry
    floor (friction 1) never lets the rear wheels spin at full torque, while a wet one
    (0.3) does.
    """

    # Contact shape of each wheel (it is always *drawn* as a cylinder). "sphere": one
    # contact point under the axle, like the centre of a tyre's contact patch. "cylinder":
    # MuJoCo puts one contact at each rim edge; in a turn the two edges must slide against
    # each other (scrub), which MuJoCo's soft contacts turn into vertical chatter on the IMU
    # and a turn wider than the bicycle model's (tools/bench_physics.py --fidelity shows
    # both), so it is not the default.
    wheel_collision: str = "sphere"
    wheel_mass_kg: float = 150.0  # each wheel, rim + tyre (assumed)
    wheel_width_m: float = 0.40  # tyre width; the cylinder's length
    knuckle_mass_kg: float = 40.0  # each front steering knuckle (assumed)
    com_height_m: float = 1.0  # chassis centre of mass above the floor, mid-wheelbase
    body_height_m: float = 1.6  # height of the inertia box of the chassis
    max_drive_torque_nm: float = 4000.0  # per rear wheel at the hub; 2T/r = 17.8 kN, ~3 m/s^2
    drive_gain_nm_s_rad: float = 8.0e3  # velocity-servo gain kv [N m / (rad/s)]
    steer_kp_nm_rad: float = 2.0e5  # steering position-servo stiffness [N m / rad]
    steer_kv_nm_s_rad: float = 4.0e3  # steering servo damping [N m s / rad]
    max_steer_torque_nm: float = 3.0e4  # steering actuator limit [N m]
    wheel_bearing_damping_nm_s: float = 1.0  # drag of each wheel bearing [N m s / rad]
    max_speed_m_s: float = 10.0  # speed command limit [m/s] (36 km/h)
    # Command-rate limits used by VehicleController (apply_command applies none).
    max_accel_m_s2: float = 1.5  # change of commanded speed [m/s^2]
    max_steer_rate_rad_s: float = 0.7  # change of commanded bicycle steering [rad/s] (40 deg/s)

    def __post_init__(self) -> None:
        if self.wheel_collision not in ("sphere", "cylinder"):
            raise ValueError(
                f"VehicleDynamics.wheel_collision must be 'sphere' or 'cylinder',"
                f" got {self.wheel_collision!r}"
            )
        for name in self.__slots__:
            value = getattr(self, name)
            if name != "wheel_collision" and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"VehicleDynamics.{name} must be finite and > 0, got {value}")


@dataclass(frozen=True, slots=True)
class VehicleIds:
    """Integer indices of a vehicle in one compiled model (from VehicleHandles.resolve)."""

    chassis_body: int
    steer_actuators: tuple[int, int]  # (left, right)
    drive_actuators: tuple[int, int]  # (rear left, rear right)
    steer_qpos: tuple[int, int]  # qpos addresses of the steering hinges (left, right)
    driven_wheel_dof: tuple[int, int]  # dof addresses of the rear wheel spin hinges
    camera: int  # -1 when the vehicle has no camera
    # sensordata addresses
    gyro_adr: int
    accel_adr: int
    position_adr: int  # framepos of the body origin (world)
    quat_adr: int  # framequat of the body origin (world, wxyz)
    velocity_adr: int  # velocimeter at the body origin (body axes)
    steer_angle_adr: tuple[int, int]  # jointpos of the steering hinges
    driven_wheel_rate_adr: tuple[int, int]  # jointvel of the rear wheels
    wheelbase_m: float
    track_m: float
    wheel_radius_m: float
    max_steer_rad: float
    max_speed_m_s: float


@dataclass(frozen=True, slots=True)
class VehicleHandles:
    """Names of everything add_vehicle put in the spec, and the geometry commands need."""

    prefix: str
    chassis_body: str
    free_joint: str
    origin_site: str  # the body frame: rear-axle centre on the floor
    imu_site: str
    wheel_bodies: tuple[str, str, str, str]  # order of WHEELS
    wheel_geoms: tuple[str, str, str, str]
    wheel_joints: tuple[str, str, str, str]  # spin hinges, axis +y (forward roll > 0)
    steer_joints: tuple[str, str]  # front (left, right), axis +z (left > 0)
    driven_wheel_joints: tuple[str, str]  # rear (left, right)
    steer_actuators: tuple[str, str]
    drive_actuators: tuple[str, str]
    gyro_sensor: str
    accel_sensor: str
    position_sensor: str
    quat_sensor: str
    velocity_sensor: str
    steer_angle_sensors: tuple[str, str]
    driven_wheel_rate_sensors: tuple[str, str]
    camera: str | None  # MuJoCo camera consistent with T_body_cam, None when disabled
    headlamps: tuple[str, ...]  # spotlight names (empty when disabled)
    wheelbase_m: float
    track_m: float
    wheel_radius_m: float
    max_steer_rad: float  # bicycle-equivalent steering limit
    max_speed_m_s: float

    def resolve(self, model: mujoco.MjModel) -> VehicleIds:
        """Indices of this vehicle in a model compiled from the spec. Raises KeyError naming
        the first missing element."""

        def idx(kind: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise KeyError(f"model has no {kind.name.removeprefix('mjOBJ_').lower()} {name!r}")
            return int(i)

        def sensor_adr(name: str) -> int:
            return int(model.sensor_adr[idx(mujoco.mjtObj.mjOBJ_SENSOR, name)])

        act = mujoco.mjtObj.mjOBJ_ACTUATOR
        jnt = mujoco.mjtObj.mjOBJ_JOINT
        steer_j = [idx(jnt, n) for n in self.steer_joints]
        drive_j = [idx(jnt, n) for n in self.driven_wheel_joints]
        return VehicleIds(
            chassis_body=idx(mujoco.mjtObj.mjOBJ_BODY, self.chassis_body),
            steer_actuators=(idx(act, self.steer_actuators[0]), idx(act, self.steer_actuators[1])),
            drive_actuators=(idx(act, self.drive_actuators[0]), idx(act, self.drive_actuators[1])),
            steer_qpos=(int(model.jnt_qposadr[steer_j[0]]), int(model.jnt_qposadr[steer_j[1]])),
            driven_wheel_dof=(int(model.jnt_dofadr[drive_j[0]]), int(model.jnt_dofadr[drive_j[1]])),
            camera=-1 if self.camera is None else idx(mujoco.mjtObj.mjOBJ_CAMERA, self.camera),
            gyro_adr=sensor_adr(self.gyro_sensor),
            accel_adr=sensor_adr(self.accel_sensor),
            position_adr=sensor_adr(self.position_sensor),
            quat_adr=sensor_adr(self.quat_sensor),
            velocity_adr=sensor_adr(self.velocity_sensor),
            steer_angle_adr=(
                sensor_adr(self.steer_angle_sensors[0]),
                sensor_adr(self.steer_angle_sensors[1]),
            ),
            driven_wheel_rate_adr=(
                sensor_adr(self.driven_wheel_rate_sensors[0]),
                sensor_adr(self.driven_wheel_rate_sensors[1]),
            ),
            wheelbase_m=self.wheelbase_m,
            track_m=self.track_m,
            wheel_radius_m=self.wheel_radius_m,
            max_steer_rad=self.max_steer_rad,
            max_speed_m_s=self.max_speed_m_s,
        )


