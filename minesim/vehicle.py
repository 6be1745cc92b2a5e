"""The Ackermann-steered mining vehicle: MjSpec building, Ackermann kinematics, commands.

Body frame (docs/simulator.md#frames): x forward, y left, z up, origin at the **rear-axle
centre on the floor**. That is the point the bicycle model describes (x' = v cos phi,
y' = v sin phi, phi' = v tan(delta) / L with the wheelbase L: the nonholonomic motion
model of the seed paper's section 2.1, Eq. 2), the point whose speed the ECU reports (the
mean of the two rear wheels), and the pose the ground truth gives.

Build (:func:`add_vehicle`): a free-joint chassis (mass and inertia explicit; its visual
boxes do not collide), four wheels in frictional contact with the floor (drawn as
cylinders; by default each touches the floor through a sphere of the wheel radius, one
contact point under the axle, because MuJoCo's two rim-edge contacts of a collision
cylinder scrub in every turn: see VehicleDynamics.wheel_collision), a steering hinge on
each front wheel driven by a POSITION actuator to its own Ackermann angle, and VELOCITY
actuators on the two **rear** wheels only (rear-wheel drive with an electronic
differential: each rear wheel is driven at the speed of its own path radius). The front
wheels roll freely.

Known limit: while a wheel *spins* (full throttle on a wet floor), MuJoCo's soft sliding
contact makes it hop, so the IMU shows vibration during violent wheel spin (the mean
acceleration stays right).

The floor decides friction: the world's floor geoms have ``priority=1`` and the wheels 0, so
MuJoCo takes the floor's friction and condim for every wheel contact. A floor patch of
friction 0.3 therefore makes the wheels really slip under hard acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from minesim.errors import GeometryError
from minesim.physics import set_physics_options
from minesim.scenario import CameraConfig, HeadlampConfig, SensorConfig, VehicleConfig
from minesim.sensors.camera import camera_from_config, vehicle_front_x_m

# Wheel order used everywhere below: front-left, front-right, rear-left, rear-right.
WHEELS = ("front_left", "front_right", "rear_left", "rear_right")
_YELLOW = (0.85, 0.62, 0.08, 1.0)
_TYRE = (0.08, 0.08, 0.08, 1.0)
_GLASS = (0.15, 0.2, 0.25, 1.0)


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


# --------------------------------------------------------------------------- kinematics


def _check_geometry(wheelbase_m: float, track_m: float) -> None:
    if not (wheelbase_m > 0.0 and track_m > 0.0):
        raise ValueError(f"wheelbase_m and track_m must be > 0, got {wheelbase_m}, {track_m}")


def ackermann_angles(delta_rad: float, wheelbase_m: float, track_m: float) -> tuple[float, float]:
    """Front wheel angles (left, right) [rad] for a bicycle steering angle ``delta_rad``.

    Both wheels' axles then meet the rear-axle line at the bicycle's turn centre, at
    R = L / tan(delta) to the left of the rear-axle centre:
    cot(delta_left) = cot(delta) - T / (2L), cot(delta_right) = cot(delta) + T / (2L),
    hence cot(delta_outer) - cot(delta_inner) = T / L. Positive = left turn.
    """
    _check_geometry(wheelbase_m, track_m)
    k = 0.5 * track_m / wheelbase_m
    s, c = math.sin(delta_rad), math.cos(delta_rad)
    if c - k * abs(s) <= 0.0 or c <= 0.0:
        raise ValueError(
            f"steering angle {math.degrees(delta_rad):.1f} deg puts the inner wheel past 90 deg"
            f" for wheelbase {wheelbase_m} m and track {track_m} m"
        )
    # tan(delta_left) = tan(delta) / (1 - k tan(delta)), written with atan2 so delta = 0 is exact.
    return math.atan2(s, c - k * s), math.atan2(s, c + k * s)


def bicycle_steering_from_wheels(
    left_rad: float, right_rad: float, wheelbase_m: float, track_m: float
) -> float:
    """The bicycle steering angle [rad] equivalent to measured front wheel angles: the
    inverse of :func:`ackermann_angles`, averaged over the two wheels so a small
    non-Ackermann error (servo lag) splits evenly."""
    _check_geometry(wheelbase_m, track_m)
    k = 0.5 * track_m / wheelbase_m
    # tan(delta) = tan(delta_left) / (1 + k tan(delta_left)) = tan(delta_right) / (1 - k ...).
    from_left = math.atan2(math.sin(left_rad), math.cos(left_rad) + k * math.sin(left_rad))
    from_right = math.atan2(math.sin(right_rad), math.cos(right_rad) - k * math.sin(right_rad))
    return 0.5 * (from_left + from_right)


def rear_wheel_rates(
    speed_m_s: float, delta_rad: float, wheelbase_m: float, track_m: float, wheel_radius_m: float
) -> tuple[float, float]:
    """Spin rates (left, right) [rad/s] of the rear wheels when the rear-axle centre moves at
    ``speed_m_s`` along a bicycle path of steering ``delta_rad``: each wheel rolls on its own
    radius R -/+ T/2, i.e. v (1 -/+ kappa T / 2) with the path curvature kappa = tan(delta)/L."""
    _check_geometry(wheelbase_m, track_m)
    half_track_curvature = 0.5 * track_m * math.tan(delta_rad) / wheelbase_m
    return (
        speed_m_s * (1.0 - half_track_curvature) / wheel_radius_m,
        speed_m_s * (1.0 + half_track_curvature) / wheel_radius_m,
    )


# --------------------------------------------------------------------------- building


def _per_wheel(stem: str) -> tuple[str, str, str, str]:
    return (stem + WHEELS[0], stem + WHEELS[1], stem + WHEELS[2], stem + WHEELS[3])


def _box_inertia(mass: float, lx: float, ly: float, lz: float) -> list[float]:
    return [
        mass * (ly**2 + lz**2) / 12.0,
        mass * (lx**2 + lz**2) / 12.0,
        mass * (lx**2 + ly**2) / 12.0,
    ]


# Visual-only geoms: never collide, carry no mass, drawn in geom group 1.
_VISUAL = {"contype": 0, "conaffinity": 0, "group": 1, "mass": 0.0}
# Cylinder axis is local z; this turns it onto the body y axis (the axle).
_AXLE_QUAT = [math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0]
_KNUCKLE_RANGE_MARGIN_RAD = math.radians(5)  # steering hinge range beyond the inner-wheel limit


def _chassis_mass_kg(cfg: VehicleConfig, dyn: VehicleDynamics) -> float:
    """The sprung mass [kg]: the vehicle's less its four wheels and two knuckles."""
    return cfg.mass_kg - 4 * dyn.wheel_mass_kg - 2 * dyn.knuckle_mass_kg


def _check_buildable(
    cfg: VehicleConfig,
    dyn: VehicleDynamics,
    start_xy: tuple[float, float],
    start_heading_rad: float,
    start_z_m: float,
) -> None:
    """Raise GeometryError if the wheels do not fit under the chassis (overhang < wheel
    radius, track <= wheel width) or the wheels outweigh half the vehicle; ValueError on a
    non-finite start pose."""
    L, T, r = cfg.wheelbase_m, cfg.track_m, cfg.wheel_radius_m
    if 0.5 * (cfg.length_m - L) < r:
        raise GeometryError(
            f"vehicle.length_m {cfg.length_m} must be at least wheelbase + 2 x wheel radius"
            f" ({L + 2 * r:.2f} m) so the wheels fit under the chassis"
        )
    if cfg.track_m <= dyn.wheel_width_m:
        raise GeometryError(
            f"vehicle.track_m {T} must exceed the wheel width {dyn.wheel_width_m} m"
        )
    if _chassis_mass_kg(cfg, dyn) < 0.5 * cfg.mass_kg:
        raise GeometryError(
            f"vehicle.mass_kg {cfg.mass_kg} is too light for wheels of {dyn.wheel_mass_kg} kg"
        )
    if not all(math.isfinite(v) for v in (*start_xy, start_heading_rad, start_z_m)):
        raise ValueError(f"start pose must be finite, got {start_xy}, {start_heading_rad}")


def _add_chassis(
    spec: mujoco.MjSpec,
    cfg: VehicleConfig,
    dyn: VehicleDynamics,
    imu_position_body_m: tuple[float, float, float],
    p: str,
    start_xy: tuple[float, float],
    start_heading_rad: float,
    start_z_m: float,
) -> mujoco.MjsBody:
    """The chassis body ``{p}chassis`` in the world body, its frame the body frame (origin
    on the floor under the rear-axle centre, x forward, z up) at (x, y, start_z_m) with yaw
    ``start_heading_rad``; returns it.

    Creates: free joint ``{p}root``; explicit inertial (the sprung mass, centre of mass
    mid-wheelbase at ``com_height_m``, inertia of a solid box length x width x
    ``body_height_m``); visual boxes ``{p}body`` and ``{p}cab`` (no collision, no mass);
    sites ``{p}origin`` (the body frame) and ``{p}imu`` (at ``imu_position_body_m`` [m],
    body axes).
    """
    L, r = cfg.wheelbase_m, cfg.wheel_radius_m
    mass = _chassis_mass_kg(cfg, dyn)
    half = 0.5 * start_heading_rad
    chassis = spec.worldbody.add_body(
        name=p + "chassis",
        pos=[start_xy[0], start_xy[1], start_z_m],
        quat=[math.cos(half), 0.0, 0.0, math.sin(half)],
    )
    chassis.add_freejoint(name=p + "root")
    chassis.explicitinertial = True
    chassis.mass = mass
    chassis.ipos = [0.5 * L, 0.0, dyn.com_height_m]
    chassis.inertia = _box_inertia(mass, cfg.length_m, cfg.width_m, dyn.body_height_m)

    # Visual shell: never collides (the wheels are the only contact with the floor).
    front = vehicle_front_x_m(cfg)
    centre_x = 0.5 * (front - 0.5 * (cfg.length_m - L))
    body_bottom, body_top = r + 0.1, r + 1.05
    chassis.add_geom(
        name=p + "body",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * cfg.length_m, 0.5 * cfg.width_m, 0.5 * (body_top - body_bottom)],
        pos=[centre_x, 0.0, 0.5 * (body_top + body_bottom)],
        rgba=_YELLOW,
        **_VISUAL,
    )
    cab_len, cab_top = min(1.6, 0.4 * cfg.length_m), body_top + 0.85
    chassis.add_geom(
        name=p + "cab",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * cab_len, 0.4 * cfg.width_m, 0.5 * (cab_top - body_top)],
        pos=[front - 0.5 * cab_len, 0.0, 0.5 * (cab_top + body_top)],
        rgba=_GLASS,
        **_VISUAL,
    )

    chassis.add_site(name=p + "origin", pos=[0.0, 0.0, 0.0], size=[0.05, 0.05, 0.05])
    chassis.add_site(name=p + "imu", pos=list(imu_position_body_m), size=[0.04, 0.04, 0.04])
    return chassis


def _add_wheels(
    spec: mujoco.MjSpec,
    chassis: mujoco.MjsBody,
    cfg: VehicleConfig,
    dyn: VehicleDynamics,
    p: str,
) -> None:
    """The four wheels (order :data:`WHEELS`), axles at height ``wheel_radius_m``: front
    ones at x = wheelbase, rear ones at x = 0, y = +-track/2 (body frame, metres).

    Creates for each front wheel a knuckle body ``{p}knuckle_{wheel}`` (``knuckle_mass_kg``)
    with the steering hinge ``{p}steer_{wheel}`` (axis +z, left > 0; range the inner
    wheel's Ackermann limit plus a margin, in the spec's angle unit); for every wheel a body
    ``{p}wheel_{wheel}`` (inertia of a solid cylinder of ``wheel_mass_kg``) with the spin
    hinge ``{p}spin_{wheel}`` (axis +y, forward roll > 0, bearing damping) and the contact
    geom ``{p}tyre_{wheel}`` (per ``VehicleDynamics.wheel_collision``: a sphere of the wheel
    radius, hidden in group 3, or the cylinder itself; priority 0 and condim 3, so the
    floor's friction governs), plus ``{p}tyre_visual_{wheel}`` (the drawn cylinder) for a
    sphere contact.
    """
    L, T, r = cfg.wheelbase_m, cfg.track_m, cfg.wheel_radius_m
    wheel_pos = {
        "front_left": (L, 0.5 * T),
        "front_right": (L, -0.5 * T),
        "rear_left": (0.0, 0.5 * T),
        "rear_right": (0.0, -0.5 * T),
    }
    knuckle_range = (
        ackermann_angles(math.radians(cfg.max_steer_deg), L, T)[0] + _KNUCKLE_RANGE_MARGIN_RAD
    )
    # Joint ranges are compiled in the spec's angle unit (MJCF's default is degrees).
    knuckle_range_spec = math.degrees(knuckle_range) if spec.compiler.degree else knuckle_range
    cylinder = dyn.wheel_collision == "cylinder"
    for wheel in WHEELS:
        x, y = wheel_pos[wheel]
        if wheel.startswith("front"):
            knuckle = chassis.add_body(name=p + f"knuckle_{wheel}", pos=[x, y, r])
            knuckle.explicitinertial = True
            knuckle.mass = dyn.knuckle_mass_kg
            knuckle.ipos = [0.0, 0.0, 0.0]  # explicit: MjSpec does not default it to 0
            knuckle.inertia = [1.0, 1.0, 1.0]
            knuckle.add_joint(
                name=p + f"steer_{wheel}",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0.0, 0.0, 1.0],
                range=[-knuckle_range_spec, knuckle_range_spec],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                armature=1.0,
            )
            wheel_body = knuckle.add_body(name=p + f"wheel_{wheel}", pos=[0.0, 0.0, 0.0])
        else:
            wheel_body = chassis.add_body(name=p + f"wheel_{wheel}", pos=[x, y, r])
        wheel_body.add_joint(
            name=p + f"spin_{wheel}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0.0, 1.0, 0.0],
            damping=dyn.wheel_bearing_damping_nm_s,
        )
        # Inertia of the tyre (a solid cylinder); the geoms below carry no mass.
        wheel_body.explicitinertial = True
        wheel_body.mass = dyn.wheel_mass_kg
        wheel_body.ipos = [0.0, 0.0, 0.0]  # on the axle (explicit: not 0 by default)
        spin_inertia = 0.5 * dyn.wheel_mass_kg * r**2
        tilt_inertia = dyn.wheel_mass_kg * (3.0 * r**2 + dyn.wheel_width_m**2) / 12.0
        wheel_body.inertia = [tilt_inertia, spin_inertia, tilt_inertia]
        # The floor (priority 1) sets friction and condim of these contacts; condim 3
        # (sliding friction only) is what a rolling tyre needs.
        wheel_body.add_geom(
            name=p + f"tyre_{wheel}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER if cylinder else mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r, 0.5 * dyn.wheel_width_m, 0.0] if cylinder else [r, 0.0, 0.0],
            quat=_AXLE_QUAT if cylinder else [1.0, 0.0, 0.0, 0.0],
            mass=0.0,
            condim=3,
            priority=0,
            rgba=_TYRE if cylinder else (0.0, 0.0, 0.0, 0.0),
            group=0 if cylinder else 3,
        )
        if not cylinder:
            wheel_body.add_geom(
                name=p + f"tyre_visual_{wheel}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[r, 0.5 * dyn.wheel_width_m, 0.0],
                quat=_AXLE_QUAT,
                rgba=_TYRE,
                **_VISUAL,
            )


def _add_actuators(
    spec: mujoco.MjSpec, cfg: VehicleConfig, dyn: VehicleDynamics, p: str
) -> tuple[tuple[str, str], tuple[str, str]]:
    """The steering and drive actuators; returns their names ((left, right), (rear left,
    rear right)).

    Creates ``{p}steer_front_left`` / ``_right``: POSITION servos on the steering hinges
    (kp ``steer_kp_nm_rad`` [N m/rad], kv ``steer_kv_nm_s_rad``), control range +- the inner
    wheel's Ackermann angle at ``max_steer_deg`` [rad], force range +-
    ``max_steer_torque_nm`` [N m]; and ``{p}drive_rear_left`` / ``_right``: VELOCITY servos
    on the rear spin hinges (kv ``drive_gain_nm_s_rad``), control range +- the outer rear
    wheel's spin rate at ``max_speed_m_s`` and full lock [rad/s], force range +-
    ``max_drive_torque_nm``. The front wheels roll freely.
    """
    L, T, r = cfg.wheelbase_m, cfg.track_m, cfg.wheel_radius_m
    max_inner = ackermann_angles(math.radians(cfg.max_steer_deg), L, T)[0]
    steer_names = []
    for wheel in ("front_left", "front_right"):
        act = spec.add_actuator(
            name=p + f"steer_{wheel}",
            target=p + f"steer_{wheel}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.set_to_position(kp=dyn.steer_kp_nm_rad, kv=dyn.steer_kv_nm_s_rad)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-max_inner, max_inner]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-dyn.max_steer_torque_nm, dyn.max_steer_torque_nm]
        steer_names.append(act.name)
    max_rate = dyn.max_speed_m_s * (1.0 + 0.5 * T * math.tan(max_inner) / L) / r
    drive_names = []
    for wheel in ("rear_left", "rear_right"):
        act = spec.add_actuator(
            name=p + f"drive_{wheel}",
            target=p + f"spin_{wheel}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.set_to_velocity(kv=dyn.drive_gain_nm_s_rad)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-max_rate, max_rate]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-dyn.max_drive_torque_nm, dyn.max_drive_torque_nm]
        drive_names.append(act.name)
    return (steer_names[0], steer_names[1]), (drive_names[0], drive_names[1])


@dataclass(frozen=True, slots=True)
class _SensorNames:
    gyro: str
    accel: str
    position: str
    quat: str
    velocity: str
    steer_angles: tuple[str, str]
    wheel_rates: tuple[str, str]


def _add_sensors(spec: mujoco.MjSpec, p: str) -> _SensorNames:
    """The MuJoCo sensors, all with ``noise=0`` (noise is :mod:`minesim.sensors`' job);
    returns their names.

    Creates, on site ``{p}imu``: ``{p}gyro`` [rad/s] and ``{p}accelerometer`` [m/s^2, specific
    force], both in the IMU site's (body) axes; on site ``{p}origin``: ``{p}origin_position``
    (world position [m]), ``{p}origin_quat`` (world orientation, wxyz) and
    ``{p}origin_velocity`` (linear velocity [m/s] in body axes); on the steering hinges
    ``{p}steer_angle_front_left`` / ``_right`` [rad]; on the rear spin hinges
    ``{p}wheel_rate_rear_left`` / ``_right`` [rad/s].
    """
    site, joint = mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_JOINT

    def sensor(kind: mujoco.mjtSensor, sensor_name: str, objtype: mujoco.mjtObj, obj: str) -> str:
        spec.add_sensor(name=p + sensor_name, type=kind, objtype=objtype, objname=obj, noise=0.0)
        return p + sensor_name

    S = mujoco.mjtSensor
    return _SensorNames(
        gyro=sensor(S.mjSENS_GYRO, "gyro", site, p + "imu"),
        accel=sensor(S.mjSENS_ACCELEROMETER, "accelerometer", site, p + "imu"),
        position=sensor(S.mjSENS_FRAMEPOS, "origin_position", site, p + "origin"),
        quat=sensor(S.mjSENS_FRAMEQUAT, "origin_quat", site, p + "origin"),
        velocity=sensor(S.mjSENS_VELOCIMETER, "origin_velocity", site, p + "origin"),
        steer_angles=(
            sensor(S.mjSENS_JOINTPOS, "steer_angle_front_left", joint, p + "steer_front_left"),
            sensor(S.mjSENS_JOINTPOS, "steer_angle_front_right", joint, p + "steer_front_right"),
        ),
        wheel_rates=(
            sensor(S.mjSENS_JOINTVEL, "wheel_rate_rear_left", joint, p + "spin_rear_left"),
            sensor(S.mjSENS_JOINTVEL, "wheel_rate_rear_right", joint, p + "spin_rear_right"),
        ),
    )


def _add_camera(
    chassis: mujoco.MjsBody, cfg: VehicleConfig, cam_cfg: CameraConfig, p: str
) -> str | None:
    """The camera ``{p}camera`` on the chassis, posed as the pinhole model's T_body_cam
    (:func:`minesim.sensors.camera.camera_from_config`: the MuJoCo camera looks along its
    -z, the OpenCV camera along its +z), vertical field of view ``fovy_deg``, resolution
    width x height [px]. Returns its name, or None (and creates nothing) when disabled."""
    if not cam_cfg.enabled:
        return None
    pinhole = camera_from_config(cam_cfg, cfg)
    cam = chassis.add_camera(
        name=p + "camera",
        pos=list(pinhole.T_body_cam[:3, 3]),
        quat=list(pinhole.mujoco_quat_wxyz),
        fovy=cam_cfg.fovy_deg,
    )
    cam.resolution = [cam_cfg.width_px, cam_cfg.height_px]
    return cam.name


def _add_headlamps(
    chassis: mujoco.MjsBody, cfg: VehicleConfig, lamp_cfg: HeadlampConfig, p: str
) -> tuple[str, ...]:
    """Two spotlights ``{p}headlamp_left`` / ``_right`` on the chassis, 2 cm ahead of its
    front face at y = +-``lateral_offset_m`` and z = ``height_m`` [m], pointing forward and
    ``pitch_deg`` down, with the configured cutoff, exponent, diffuse colour and
    attenuation; no shadows. Returns their names (empty, creating nothing, when disabled)."""
    if not lamp_cfg.enabled:
        return ()
    front = vehicle_front_x_m(cfg)
    pitch = math.radians(lamp_cfg.pitch_deg)
    lamps = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        light = chassis.add_light(
            name=p + f"headlamp_{side}",
            pos=[front + 0.02, sign * lamp_cfg.lateral_offset_m, lamp_cfg.height_m],
            dir=[math.cos(pitch), 0.0, -math.sin(pitch)],
            type=mujoco.mjtLightType.mjLIGHT_SPOT,
            castshadow=False,
            cutoff=lamp_cfg.cutoff_deg,
            exponent=lamp_cfg.exponent,
            diffuse=list(lamp_cfg.diffuse),
            attenuation=list(lamp_cfg.attenuation),
            specular=[0.2, 0.2, 0.2],
            ambient=[0.0, 0.0, 0.0],
        )
        lamps.append(light.name)
    return tuple(lamps)


def add_vehicle(
    spec: mujoco.MjSpec,
    cfg: VehicleConfig,
    start_xy: tuple[float, float],
    start_heading_rad: float,
    sensors_cfg: SensorConfig | None = None,
    dynamics: VehicleDynamics | None = None,
    *,
    start_z_m: float = 0.0,
    name: str = "vehicle",
) -> VehicleHandles:
    """Add the vehicle to ``spec`` with its body origin at (x, y, start_z_m), heading
    ``start_heading_rad`` (from the world x axis, counter-clockwise), wheels on a floor
    whose top is at ``start_z_m``; every name it creates starts with ``{name}/``.

    In order: the physics options the vehicle is tuned for
    (:func:`minesim.physics.set_physics_options`), the chassis, the wheels, the actuators,
    the MuJoCo sensors, the camera and the headlamps (each part's function states what it
    creates). Raises GeometryError when the wheels do not fit the chassis. Returns the
    names of everything it added.
    """
    sensors_cfg = SensorConfig() if sensors_cfg is None else sensors_cfg
    dyn = VehicleDynamics() if dynamics is None else dynamics
    _check_buildable(cfg, dyn, start_xy, start_heading_rad, start_z_m)
    set_physics_options(spec)
    p = f"{name}/"
    chassis = _add_chassis(
        spec, cfg, dyn, sensors_cfg.imu.position_body_m, p, start_xy, start_heading_rad, start_z_m
    )
    _add_wheels(spec, chassis, cfg, dyn, p)
    steer_actuators, drive_actuators = _add_actuators(spec, cfg, dyn, p)
    sensors = _add_sensors(spec, p)
    camera = _add_camera(chassis, cfg, sensors_cfg.camera, p)
    headlamps = _add_headlamps(chassis, cfg, sensors_cfg.camera.headlamps, p)
    return VehicleHandles(
        prefix=p,
        chassis_body=p + "chassis",
        free_joint=p + "root",
        origin_site=p + "origin",
        imu_site=p + "imu",
        wheel_bodies=_per_wheel(p + "wheel_"),
        wheel_geoms=_per_wheel(p + "tyre_"),
        wheel_joints=_per_wheel(p + "spin_"),
        steer_joints=(p + "steer_front_left", p + "steer_front_right"),
        driven_wheel_joints=(p + "spin_rear_left", p + "spin_rear_right"),
        steer_actuators=steer_actuators,
        drive_actuators=drive_actuators,
        gyro_sensor=sensors.gyro,
        accel_sensor=sensors.accel,
        position_sensor=sensors.position,
        quat_sensor=sensors.quat,
        velocity_sensor=sensors.velocity,
        steer_angle_sensors=sensors.steer_angles,
        driven_wheel_rate_sensors=sensors.wheel_rates,
        camera=camera,
        headlamps=headlamps,
        wheelbase_m=cfg.wheelbase_m,
        track_m=cfg.track_m,
        wheel_radius_m=cfg.wheel_radius_m,
        max_steer_rad=math.radians(cfg.max_steer_deg),
        max_speed_m_s=dyn.max_speed_m_s,
    )


# --------------------------------------------------------------------------- commands


def apply_command(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    vehicle: VehicleHandles | VehicleIds,
    speed_m_s: float,
    steer_rad: float,
) -> tuple[float, float]:
    """Set the actuator targets for a bicycle command: rear-axle speed [m/s] (negative =
    reverse) and steering angle [rad] (positive = left). Both are clipped to the vehicle's
    limits; returns the (speed, steering) actually commanded. No rate limits (see
    VehicleController). Raises ValueError on a non-finite command."""
    if not (math.isfinite(speed_m_s) and math.isfinite(steer_rad)):
        raise ValueError(f"command must be finite, got speed {speed_m_s}, steering {steer_rad}")
    ids = vehicle.resolve(model) if isinstance(vehicle, VehicleHandles) else vehicle
    speed = min(max(speed_m_s, -ids.max_speed_m_s), ids.max_speed_m_s)
    steer = min(max(steer_rad, -ids.max_steer_rad), ids.max_steer_rad)
    left, right = ackermann_angles(steer, ids.wheelbase_m, ids.track_m)
    rate_left, rate_right = rear_wheel_rates(
        speed, steer, ids.wheelbase_m, ids.track_m, ids.wheel_radius_m
    )
    ctrl = data.ctrl
    ctrl[ids.steer_actuators[0]] = left
    ctrl[ids.steer_actuators[1]] = right
    ctrl[ids.drive_actuators[0]] = rate_left
    ctrl[ids.drive_actuators[1]] = rate_right
    return speed, steer


class VehicleController:
    """apply_command with the driver's command rates limited, like a real drive ECU:
    commanded speed changes at most ``max_accel_m_s2``, steering at most
    ``max_steer_rate_rad_s`` (None = unlimited). Holds the last command; reset() forgets it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        handles: VehicleHandles,
        dynamics: VehicleDynamics | None = None,
        *,
        limit_rates: bool = True,
    ) -> None:
        dyn = VehicleDynamics() if dynamics is None else dynamics
        self.ids = handles.resolve(model)
        self._model = model
        self.max_accel_m_s2 = dyn.max_accel_m_s2 if limit_rates else math.inf
        self.max_steer_rate_rad_s = dyn.max_steer_rate_rad_s if limit_rates else math.inf
        self.speed_m_s = 0.0
        self.steer_rad = 0.0

    def reset(self, speed_m_s: float = 0.0, steer_rad: float = 0.0) -> None:
        """Forget the command history (at an env reset)."""
        self.speed_m_s = float(speed_m_s)
        self.steer_rad = float(steer_rad)

    def apply(
        self, data: mujoco.MjData, speed_m_s: float, steer_rad: float, dt_s: float
    ) -> tuple[float, float]:
        """Move the command towards (speed, steering) by at most the rate limits over
        ``dt_s`` seconds and apply it. Returns the (speed, steering) applied."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        if not (math.isfinite(speed_m_s) and math.isfinite(steer_rad)):
            raise ValueError(f"command must be finite, got speed {speed_m_s}, steering {steer_rad}")
        dv = self.max_accel_m_s2 * dt_s
        ds = self.max_steer_rate_rad_s * dt_s
        # Plain float clamps, not numpy: this runs every control period.
        speed = self.speed_m_s + min(max(speed_m_s - self.speed_m_s, -dv), dv)
        steer = self.steer_rad + min(max(steer_rad - self.steer_rad, -ds), ds)
        self.speed_m_s, self.steer_rad = apply_command(self._model, data, self.ids, speed, steer)
        return self.speed_m_s, self.steer_rad


# --------------------------------------------------------------------------- test floor


def add_proving_ground(
    spec: mujoco.MjSpec,
    friction: float = 1.0,
    low_adhesion: tuple[tuple[float, float, float], ...] = (),
    *,
    x_range_m: tuple[float, float] = (-100.0, 400.0),
    half_width_m: float = 100.0,
) -> None:
    """A flat floor (top at z = 0) for vehicle tests and benchmarks, built like the world's
    floor: boxes with ``priority=1`` so their friction governs the wheel contacts.

    ``low_adhesion`` lists (x_start, x_end, friction) strips across the whole width; the
    floor between them has ``friction``. Strips must lie inside ``x_range_m`` and not overlap.
    """
    x0, x1 = x_range_m
    cuts = sorted(low_adhesion)
    pieces: list[tuple[float, float, float]] = []
    x = x0
    for a, b, mu in cuts:
        if not (x <= a < b <= x1):
            raise ValueError(
                f"low-adhesion strip ({a}, {b}) must lie in {x_range_m}, sorted and apart"
            )
        if a > x:
            pieces.append((x, a, friction))
        pieces.append((a, b, mu))
        x = b
    if x < x1:
        pieces.append((x, x1, friction))
    for i, (a, b, mu) in enumerate(pieces):
        if not (mu > 0.0):
            raise ValueError(f"friction must be > 0, got {mu}")
        spec.worldbody.add_geom(
            name=f"proving_ground/floor_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * (b - a), half_width_m, 0.5],
            pos=[0.5 * (a + b), 0.0, -0.5],
            priority=1,
            condim=3,
            friction=[mu, 0.005, 0.0001],
            rgba=[0.3, 0.3, 0.32, 1.0] if mu == friction else [0.2, 0.25, 0.35, 1.0],
        )


def build_proving_ground(
    vehicle_cfg: VehicleConfig | None = None,
    sensors_cfg: SensorConfig | None = None,
    *,
    friction: float = 1.0,
    low_adhesion: tuple[tuple[float, float, float], ...] = (),
    start_xy: tuple[float, float] = (0.0, 0.0),
    start_heading_rad: float = 0.0,
    dynamics: VehicleDynamics | None = None,
) -> tuple[mujoco.MjModel, mujoco.MjData, VehicleHandles]:
    """The vehicle alone on a flat floor (see add_proving_ground), compiled, settled and
    with the clock at 0: for vehicle tests, benchmarks and quick experiments."""
    spec = mujoco.MjSpec()
    add_proving_ground(spec, friction, low_adhesion)
    spec.worldbody.add_light(name="proving_ground/sun", pos=[0.0, 0.0, 50.0], dir=[0.0, 0.0, -1.0])
    handles = add_vehicle(
        spec,
        VehicleConfig() if vehicle_cfg is None else vehicle_cfg,
        start_xy,
        start_heading_rad,
        sensors_cfg,
        dynamics,
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    settle(model, data, handles)
    return model, data, handles


def settle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    vehicle: VehicleHandles | VehicleIds,
    duration_s: float = 0.5,
) -> None:
    """Hold the vehicle still (zero command) for ``duration_s`` so the tyres take their
    static load, then restart the clock at t = 0 and run mj_forward. Call after placing
    the vehicle, before the first sensor sample (else the first IMU samples show the
    landing)."""
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"duration_s must be >= 0, got {duration_s}")
    apply_command(model, data, vehicle, 0.0, 0.0)
    mujoco.mj_forward(model, data)
    n_steps = round(duration_s / model.opt.timestep)
    if n_steps:
        mujoco.mj_step(model, data, n_steps)
    data.time = 0.0
    mujoco.mj_forward(model, data)


def place_vehicle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    handles: VehicleHandles,
    start_xy: tuple[float, float],
    start_heading_rad: float,
    *,
    start_z_m: float = 0.0,
) -> None:
    """Move the vehicle (at rest, wheels straight) to a new start pose in an existing
    model, e.g. at an env reset; follow with :func:`settle`. Clears the solver warm start
    too, so the same placement always gives the same state, bit for bit (other bodies'
    state is the caller's: ``mujoco.mj_resetData`` first for a full reset)."""
    if not all(math.isfinite(v) for v in (*start_xy, start_heading_rad, start_z_m)):
        raise ValueError(f"start pose must be finite, got {start_xy}, {start_heading_rad}")
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, handles.free_joint)
    if joint < 0:
        raise KeyError(f"model has no joint {handles.free_joint!r}")
    qadr, vadr = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
    half = 0.5 * start_heading_rad
    data.qpos[qadr : qadr + 7] = [*start_xy, start_z_m, math.cos(half), 0.0, 0.0, math.sin(half)]
    data.qvel[vadr : vadr + 6] = 0.0
    for name in (*handles.steer_joints, *handles.wheel_joints):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        data.qpos[model.jnt_qposadr[j]] = 0.0
        data.qvel[model.jnt_dofadr[j]] = 0.0
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(model, data)
