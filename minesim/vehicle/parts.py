"""The vehicle's named parts, each added to a ``mujoco.MjSpec`` by one function: chassis,
wheels, actuators, sensors, camera and headlamps (their frames, units and names in each
docstring)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from minesim.errors import GeometryError
from minesim.scenario import CameraConfig, HeadlampConfig, VehicleConfig
from minesim.sensors.camera import camera_from_config, vehicle_front_x_m
from minesim.vehicle.handles import WHEELS, VehicleDynamics
from minesim.vehicle.kinematics import ackermann_angles

# RGBA of the paint, the tyres and the cab glass
_YELLOW = (0.85, 0.62, 0.08, 1.0)
_TYRE = (0.08, 0.08, 0.08, 1.0)
_GLASS = (0.15, 0.2, 0.25, 1.0)


def per_wheel(stem: str) -> tuple[str, str, str, str]:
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


def check_buildable(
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


def add_chassis(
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


def add_wheels(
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


def add_actuators(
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
class SensorNames:
    gyro: str
    accel: str
    position: str
    quat: str
    velocity: str
    steer_angles: tuple[str, str]
    wheel_rates: tuple[str, str]


def add_sensors(spec: mujoco.MjSpec, p: str) -> SensorNames:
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
    return SensorNames(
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


def add_camera(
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


def add_headlamps(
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


