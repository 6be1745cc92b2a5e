"""The Ackermann vehicle: kinematics helpers, the built model, and its physical behaviour
on a flat proving ground (dry floor friction 1.0, a wet strip of 0.3)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from minesim.errors import GeometryError
from minesim.scenario import OdometryConfig, SensorConfig, VehicleConfig
from minesim.sensors.messages import GroundTruthMessage, OdometryMessage
from minesim.sensors.suite import SensorSuite
from minesim.vehicle import (
    VehicleController,
    VehicleDynamics,
    ackermann_angles,
    add_proving_ground,
    add_vehicle,
    apply_command,
    bicycle_steering_from_wheels,
    build_proving_ground,
    place_vehicle,
    rear_wheel_rates,
    settle,
)

L, T = 3.0, 1.8  # the default wheelbase and track
# An ECU without any error: its speed is exactly mean(rear wheel rate) x nominal radius.
EXACT_ODOMETRY = OdometryConfig(
    radius_scale_error_sigma=0.0,
    speed_noise_m_s=0.0,
    speed_quantum_m_s=0.0,
    steering_bias_sigma_rad=0.0,
    steering_noise_rad=0.0,
    steering_quantum_rad=0.0,
)
QUIET = SensorConfig(odometry=EXACT_ODOMETRY)


# --------------------------------------------------------------------------- kinematics


@pytest.mark.parametrize("delta_deg", [2.0, 10.0, 25.0, 35.0, -2.0, -10.0, -35.0])
def test_ackermann_inner_wheel_turns_more_and_both_share_the_turn_centre(delta_deg: float) -> None:
    delta = math.radians(delta_deg)
    left, right = ackermann_angles(delta, L, T)
    inner, outer = (left, right) if delta > 0 else (right, left)
    assert abs(inner) > abs(delta) > abs(outer) > 0.0
    assert math.copysign(1.0, inner) == math.copysign(1.0, outer) == math.copysign(1.0, delta)
    # cot(outer) - cot(inner) = track / wheelbase (signed for a left turn)
    assert 1 / math.tan(abs(outer)) - 1 / math.tan(abs(inner)) == pytest.approx(T / L, rel=1e-12)
    # Each front wheel's axle line meets the rear-axle line (x = 0) at the bicycle's centre.
    turn_centre_y = L / math.tan(delta)
    for angle, y_wheel in ((left, T / 2), (right, -T / 2)):
        # wheel at (L, y_wheel), axle direction (-sin a, cos a): x = 0 after t = L / sin a
        assert y_wheel + L * math.cos(angle) / math.sin(angle) == pytest.approx(turn_centre_y)


def test_ackermann_straight_ahead_and_round_trip() -> None:
    assert ackermann_angles(0.0, L, T) == (0.0, 0.0)
    for delta in np.linspace(-0.6, 0.6, 13):
        left, right = ackermann_angles(float(delta), L, T)
        assert bicycle_steering_from_wheels(left, right, L, T) == pytest.approx(delta, abs=1e-12)


def test_ackermann_rejects_an_inner_wheel_past_ninety_degrees() -> None:
    with pytest.raises(ValueError, match="inner wheel"):
        ackermann_angles(math.radians(80.0), L, T)


def test_rear_wheel_rates_follow_each_wheels_own_radius() -> None:
    delta, v, r = math.radians(20.0), 3.0, 0.45
    left, right = rear_wheel_rates(v, delta, L, T, r)
    radius = L / math.tan(delta)
    assert 0.5 * (left + right) * r == pytest.approx(v)
    assert left / right == pytest.approx((radius - T / 2) / (radius + T / 2))
    assert rear_wheel_rates(v, 0.0, L, T, r) == (v / r, v / r)


# --------------------------------------------------------------------------- the model


def test_model_has_the_required_options_actuators_and_sensors() -> None:
    model, _, handles = build_proving_ground(sensors_cfg=QUIET)
    assert model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    ids = handles.resolve(model)
    assert model.body_subtreemass[ids.chassis_body] == pytest.approx(VehicleConfig().mass_kg)
    for name in handles.steer_actuators:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_AFFINE  # position servo
        assert model.actuator_biasprm[i, 1] == -model.actuator_gainprm[i, 0]
    for name in handles.drive_actuators:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert model.actuator_biasprm[i, 1] == 0.0 < model.actuator_gainprm[i, 0]  # velocity
        assert model.actuator_biasprm[i, 2] == -model.actuator_gainprm[i, 0]
    for name in handles.wheel_geoms:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert model.geom_priority[g] == 0 and model.geom_condim[g] == 3
    assert np.all(model.sensor_noise == 0.0)
    assert len(handles.headlamps) == 2
    for name in handles.headlamps:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_LIGHT, name)
        assert model.light_castshadow[i] == 0
        assert model.light_type[i] == mujoco.mjtLightType.mjLIGHT_SPOT
    # The steering joints reach the inner wheel's full-lock angle (radians after compiling).
    inner_max = ackermann_angles(math.radians(35.0), L, T)[0]
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, handles.steer_joints[0])
    assert model.jnt_range[j, 1] > inner_max


def test_add_vehicle_rejects_a_chassis_too_short_for_its_wheels() -> None:
    with pytest.raises(GeometryError, match="length_m"):
        add_vehicle(mujoco.MjSpec(), VehicleConfig(length_m=3.5), (0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="wheel_collision"):
        VehicleDynamics(wheel_collision="box")


def test_vehicle_starts_at_the_requested_pose_and_rests_on_the_floor() -> None:
    model, data, handles = build_proving_ground(start_xy=(5.0, -2.0), start_heading_rad=1.0)
    ids = handles.resolve(model)
    p = data.sensordata[ids.position_adr : ids.position_adr + 3]
    assert p[0] == pytest.approx(5.0, abs=1e-3) and p[1] == pytest.approx(-2.0, abs=1e-3)
    assert abs(p[2]) < 2e-3  # body origin on the floor, the tyres barely compressed
    w, _, _, z = data.sensordata[ids.quat_adr : ids.quat_adr + 4]
    assert 2.0 * math.atan2(z, w) == pytest.approx(1.0, abs=1e-3)


def test_apply_command_clips_to_the_limits_and_rejects_nan() -> None:
    model, data, handles = build_proving_ground()
    speed, steer = apply_command(model, data, handles, 99.0, -2.0)
    assert speed == VehicleDynamics().max_speed_m_s
    assert steer == pytest.approx(-math.radians(35.0))
    ids = handles.resolve(model)
    left, right = ackermann_angles(steer, L, T)
    assert data.ctrl[ids.steer_actuators[0]] == pytest.approx(left)
    assert data.ctrl[ids.steer_actuators[1]] == pytest.approx(right)
    with pytest.raises(ValueError, match="finite"):
        apply_command(model, data, handles, math.nan, 0.0)


def test_controller_limits_the_rate_of_the_command() -> None:
    model, data, handles = build_proving_ground()
    dyn = VehicleDynamics()
    controller = VehicleController(model, handles, dyn)
    speed, steer = controller.apply(data, 5.0, 0.5, dt_s=0.1)
    assert speed == pytest.approx(dyn.max_accel_m_s2 * 0.1)
    assert steer == pytest.approx(dyn.max_steer_rate_rad_s * 0.1)
    for _ in range(100):
        speed, steer = controller.apply(data, 5.0, 0.5, dt_s=0.1)
    assert (speed, steer) == pytest.approx((5.0, 0.5))
    controller.reset()
    assert (controller.speed_m_s, controller.steer_rad) == (0.0, 0.0)


# --------------------------------------------------------------------------- behaviour


def _drive(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    suite: SensorSuite,
    speed_m_s: float,
    steer_rad: float,
    seconds: float,
) -> tuple[list[GroundTruthMessage], list[OdometryMessage]]:
    truth: list[GroundTruthMessage] = []
    odometry: list[OdometryMessage] = []
    end_ns = data.time * 1e9 + seconds * 1e9
    while data.time * 1e9 < end_ns - 1:
        apply_command(model, data, suite.ids, speed_m_s, steer_rad)
        for msg in suite.advance(model, data):
            if isinstance(msg, GroundTruthMessage):
                truth.append(msg)
            elif isinstance(msg, OdometryMessage):
                odometry.append(msg)
    return truth, odometry


def _slip(truth: list[GroundTruthMessage], odometry: list[OdometryMessage]) -> np.ndarray:
    """ECU wheel speed minus the true forward speed of the body origin, per sample."""
    assert [t.t_ns for t in truth] == [o.t_ns for o in odometry]
    pairs = zip(truth, odometry, strict=True)
    return np.array([o.speed_m_s - t.velocity_body_m_s[0] for t, o in pairs])


def test_wheel_speed_is_exact_on_dry_floor_and_slips_when_accelerating_hard_on_wet() -> None:
    wet = ((20.0, 200.0, 0.3),)
    # Dry: accelerate gently to 4 m/s, then hold it.
    model, data, handles = build_proving_ground(
        sensors_cfg=QUIET, low_adhesion=wet, start_xy=(-90, 0)
    )
    suite = SensorSuite(model, handles, VehicleConfig(), QUIET, np.random.default_rng(0))
    for k in range(40):
        _drive(model, data, suite, 0.1 * (k + 1), 0.0, 0.1)
    truth, odometry = _drive(model, data, suite, 4.0, 0.0, 5.0)
    assert truth[-1].position_m[0] < 20.0  # still on the dry floor
    dry_cruise = _slip(truth, odometry)
    assert np.mean(np.abs(dry_cruise)) < 0.005
    speeds = np.array([t.velocity_body_m_s[0] for t in truth])
    assert speeds.mean() == pytest.approx(4.0, abs=0.02)
    assert speeds[100:].std() < 1e-3  # a steady command gives a steady speed (no wobble)

    # Full-throttle step from rest (5 m/s at once): dry grips, wet spins the rear wheels.
    def launch(start_x: float) -> tuple[np.ndarray, float]:
        model, data, handles = build_proving_ground(
            sensors_cfg=QUIET, low_adhesion=wet, start_xy=(start_x, 0.0)
        )
        suite = SensorSuite(model, handles, VehicleConfig(), QUIET, np.random.default_rng(0))
        truth, odometry = _drive(model, data, suite, 5.0, 0.0, 1.5)
        return _slip(truth, odometry), truth[-1].velocity_body_m_s[0]

    dry_slip, dry_speed = launch(-90.0)
    wet_slip, wet_speed = launch(30.0)
    assert np.max(np.abs(dry_slip)) < 0.05
    assert np.mean(wet_slip) > 1.0  # the ECU reads far more than the vehicle does
    assert np.mean(wet_slip) > 50 * np.mean(np.abs(dry_slip))
    # and the vehicle itself gains clearly less speed: the wheels' spin is not motion
    assert wet_speed < 0.7 * dry_speed


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_turning_radius_at_full_lock_never_goes_below_r_min(direction: float) -> None:
    cfg = VehicleConfig()
    model, data, handles = build_proving_ground(sensors_cfg=QUIET)
    suite = SensorSuite(model, handles, cfg, QUIET, np.random.default_rng(0))
    _drive(model, data, suite, 1.0, direction * math.radians(cfg.max_steer_deg), 3.0)
    # Command far beyond full lock: the limit must hold.
    truth, _ = _drive(model, data, suite, 1.0, direction * 1.5, 30.0)  # > one lap
    xy = np.array([t.position_m[:2] for t in truth])
    # Algebraic circle fit: x^2 + y^2 = 2 a x + 2 b y + c.
    A = np.c_[2.0 * xy, np.ones(len(xy))]
    (a, b, c), *_ = np.linalg.lstsq(A, (xy**2).sum(axis=1), rcond=None)
    radius = math.sqrt(c + a * a + b * b)
    r_min = cfg.min_turn_radius_m
    distances = np.linalg.norm(xy - (a, b), axis=1)
    assert distances.min() >= r_min * (1.0 - 1e-3)
    assert radius == pytest.approx(r_min, rel=0.02)  # and full lock really is reached
    # Turn direction: a left turn (positive steering) has its centre on the left.
    heading = truth[0].yaw_rad
    to_centre = np.array([a, b]) - xy[0]
    left = np.array([-math.sin(heading), math.cos(heading)])
    assert np.sign(to_centre @ left) == direction
    assert all(abs(t.steering_rad) <= math.radians(cfg.max_steer_deg) + 1e-3 for t in truth)


def test_add_proving_ground_rejects_overlapping_strips() -> None:
    with pytest.raises(ValueError, match="low-adhesion strip"):
        add_proving_ground(mujoco.MjSpec(), 1.0, ((0.0, 10.0, 0.3), (5.0, 20.0, 0.3)))


def test_place_and_settle_give_the_same_state_every_time() -> None:
    model, data, handles = build_proving_ground()
    apply_command(model, data, handles, 3.0, 0.3)
    mujoco.mj_step(model, data, 500)  # drive somewhere first
    states = []
    for _ in range(2):
        place_vehicle(model, data, handles, (10.0, 5.0), -0.5)
        settle(model, data, handles)
        states.append((data.time, data.qpos.copy(), data.qvel.copy()))
    assert states[0][0] == states[1][0] == 0.0
    np.testing.assert_array_equal(states[0][1], states[1][1])
    np.testing.assert_array_equal(states[0][2], states[1][2])
    assert states[0][1][:2] == pytest.approx([10.0, 5.0], abs=1e-3)


def test_cylinder_wheel_contacts_remain_available() -> None:
    model, data, handles = build_proving_ground(
        dynamics=VehicleDynamics(wheel_collision="cylinder")
    )
    for name in handles.wheel_geoms:
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert data.ncon == 8  # MuJoCo: one contact at each rim edge
    apply_command(model, data, handles, 2.0, 0.0)
    mujoco.mj_step(model, data, 1000)
    ids = handles.resolve(model)
    assert data.sensordata[ids.velocity_adr] == pytest.approx(2.0, abs=0.02)
