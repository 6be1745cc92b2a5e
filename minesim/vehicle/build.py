"""``add_vehicle``: the vehicle's parts added to a spec in order, with the physics options
it needs."""

from __future__ import annotations

import math

import mujoco

from minesim.physics import set_physics_options
from minesim.scenario import SensorConfig, VehicleConfig
from minesim.vehicle.handles import VehicleDynamics, VehicleHandles
from minesim.vehicle.parts import (
    add_actuators,
    add_camera,
    add_chassis,
    add_headlamps,
    add_sensors,
    add_wheels,
    check_buildable,
    per_wheel,
)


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
    check_buildable(cfg, dyn, start_xy, start_heading_rad, start_z_m)
    set_physics_options(spec)
    p = f"{name}/"
    chassis = add_chassis(
        spec, cfg, dyn, sensors_cfg.imu.position_body_m, p, start_xy, start_heading_rad, start_z_m
    )
    add_wheels(spec, chassis, cfg, dyn, p)
    steer_actuators, drive_actuators = add_actuators(spec, cfg, dyn, p)
    sensors = add_sensors(spec, p)
    camera = add_camera(chassis, cfg, sensors_cfg.camera, p)
    headlamps = add_headlamps(chassis, cfg, sensors_cfg.camera.headlamps, p)
    return VehicleHandles(
        prefix=p,
        chassis_body=p + "chassis",
        free_joint=p + "root",
        origin_site=p + "origin",
        imu_site=p + "imu",
        wheel_bodies=per_wheel(p + "wheel_"),
        wheel_geoms=per_wheel(p + "tyre_"),
        wheel_joints=per_wheel(p + "spin_"),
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


