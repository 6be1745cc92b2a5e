"""Sensor fidelity: Allan deviation of the IMU noise model, the ECU odometry model, camera
geometry (K, T_body_cam, the MuJoCo camera, a rendered point), and the SensorSuite's
schedule, timestamps and determinism."""

from __future__ import annotations

import json
import math
import typing

import mujoco
import numpy as np
import pytest

from minesim.errors import ScenarioError
from minesim.scenario import (
    CameraConfig,
    ImuConfig,
    ImuGradeName,
    OdometryConfig,
    SensorConfig,
    VehicleConfig,
    scenario_from_dict,
)
from minesim.sensors.allan import (
    fit_white_and_random_walk,
    overlapping_allan_deviation,
    overlapping_allan_variance,
)
from minesim.sensors.camera import camera_from_config, camera_intrinsics
from minesim.sensors.grades import IMU_GRADES, imu_grade, random_walk_from_bias_instability
from minesim.sensors.imu import ImuNoiseModel, ImuNoiseParams
from minesim.sensors.messages import CameraTrigger, GroundTruthMessage, ImuMessage, OdometryMessage
from minesim.sensors.odometry import EcuOdometryModel, OdometryParams
from minesim.sensors.suite import SensorSuite, imu_params_from_config
from minesim.vehicle import add_proving_ground, add_vehicle, apply_command, build_proving_ground

GRAVITY = np.array([0.0, 0.0, 9.81])

# --------------------------------------------------------------------------- Allan deviation


def _static_imu(params: ImuNoiseParams, hours: int, rate_hz: int, seed: int) -> dict:
    """Run the noise model on a static IMU: the first 10 min at full rate (short tau) and
    1-s means of the whole run (long tau; exact for tau a multiple of 1 s), per sensor."""
    model = ImuNoiseModel(params, np.random.default_rng(seed))
    dt = 1.0 / rate_hz
    chunk = 3600 * rate_hz
    zero, g = np.zeros((chunk, 3)), np.tile(GRAVITY, (chunk, 1))
    out: dict = {"gyro_fast": None, "accel_fast": None, "gyro_1s": [], "accel_1s": []}
    for i in range(hours):
        gyro, accel = model.apply(zero, g, dt)
        if i == 0:
            out["gyro_fast"], out["accel_fast"] = gyro[: 600 * rate_hz], accel[: 600 * rate_hz]
        out["gyro_1s"].append(gyro.reshape(-1, rate_hz, 3).mean(axis=1))
        out["accel_1s"].append(accel.reshape(-1, rate_hz, 3).mean(axis=1))
    out["gyro_1s"] = np.concatenate(out["gyro_1s"])
    out["accel_1s"] = np.concatenate(out["accel_1s"])
    return out


def _pooled_avar(samples: np.ndarray, dt: float, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Allan variance averaged over the three (independent, identical) axes."""
    tau, avar = overlapping_allan_variance(samples, dt, m)
    return tau, avar.mean(axis=1)


def _long_tau_cluster_sizes(n: int) -> np.ndarray:
    return np.unique(np.logspace(0.0, math.log10(n // 10), 60).astype(int))


def test_allan_deviation_recovers_the_default_grade_noise_density_and_random_walk() -> None:
    params = imu_grade("industrial_mems")
    run = _static_imu(params, hours=6, rate_hz=100, seed=11)
    for sensor, n_true, k_true in (
        ("gyro", params.gyro_noise_density_rad_s_rthz, params.gyro_random_walk_rad_s2_rthz),
        ("accel", params.accel_noise_density_m_s2_rthz, params.accel_random_walk_m_s3_rthz),
    ):
        # Noise density: the Allan deviation at tau = 1 s (white noise dominates there).
        _, avar_1s = _pooled_avar(run[f"{sensor}_fast"], 0.01, np.array([100]))
        assert math.sqrt(avar_1s[0]) == pytest.approx(n_true, rel=0.2)
        assert math.sqrt(avar_1s[0]) == pytest.approx(n_true, rel=0.05)  # in fact much closer
        # Random walk: the +1/2 slope well past the crossover tau_c = sqrt(3) N / K.
        samples = run[f"{sensor}_1s"]
        tau, avar = _pooled_avar(samples, 1.0, _long_tau_cluster_sizes(len(samples)))
        tau_c = math.sqrt(3.0) * n_true / k_true
        window = (tau >= 5.0 * tau_c) & (tau <= len(samples) / 20)
        assert window.sum() >= 5
        slope = np.polyfit(np.log(tau[window]), 0.5 * np.log(avar[window]), 1)[0]
        assert slope == pytest.approx(0.5, abs=0.15)  # few independent clusters at long tau
        # K = sigma(tau) sqrt(3 / tau), with the small white-noise share N^2/tau removed.
        k_est = math.sqrt(np.mean(3.0 * (avar[window] - n_true**2 / tau[window]) / tau[window]))
        assert k_est == pytest.approx(k_true, rel=0.2)


def test_allan_fit_recovers_the_adis16448_figures_of_euroc() -> None:
    params = imu_grade("adis16448")
    run = _static_imu(params, hours=4, rate_hz=100, seed=5)
    for sensor, n_true, k_true in (
        ("gyro", params.gyro_noise_density_rad_s_rthz, params.gyro_random_walk_rad_s2_rthz),
        ("accel", params.accel_noise_density_m_s2_rthz, params.accel_random_walk_m_s3_rthz),
    ):
        fast_tau, fast_avar = _pooled_avar(
            run[f"{sensor}_fast"], 0.01, np.array([1, 2, 5, 10, 20, 50])
        )
        samples = run[f"{sensor}_1s"]
        slow_tau, slow_avar = _pooled_avar(samples, 1.0, _long_tau_cluster_sizes(len(samples)))
        n_est, k_est = fit_white_and_random_walk(
            np.concatenate([fast_tau, slow_tau]), np.concatenate([fast_avar, slow_avar])
        )
        assert n_est == pytest.approx(n_true, rel=0.2)
        assert k_est == pytest.approx(k_true, rel=0.2)


def test_noise_density_does_not_depend_on_the_sample_rate() -> None:
    """sigma_d = sigma / sqrt(dt): at 200 Hz the Allan deviation at 1 s is unchanged."""
    params = imu_grade("industrial_mems")
    model = ImuNoiseModel(params, np.random.default_rng(3))
    n = 200 * 1200  # 20 min at 200 Hz
    gyro, _ = model.apply(np.zeros((n, 3)), np.tile(GRAVITY, (n, 1)), 1.0 / 200)
    _, avar = _pooled_avar(gyro, 1.0 / 200, np.array([200]))
    assert math.sqrt(avar[0]) == pytest.approx(params.gyro_noise_density_rad_s_rthz, rel=0.1)


def test_overlapping_adev_of_white_noise_falls_as_one_over_sqrt_tau() -> None:
    rng = np.random.default_rng(0)
    sigma, dt = 0.3, 0.01
    y = rng.standard_normal(200_000) * sigma / math.sqrt(dt)  # density 0.3 per sqrt(Hz)
    tau, adev = overlapping_allan_deviation(y, dt, [1, 10, 100])
    np.testing.assert_allclose(adev, sigma / np.sqrt(tau), rtol=0.05)
    with pytest.raises(ValueError, match="cluster_sizes"):
        overlapping_allan_variance(y[:10], dt, [6])


def test_bias_random_walk_reproduces_the_datasheet_bias_instability_floor() -> None:
    n_density, instability = 1.2e-4, math.radians(10.0) / 3600.0
    k = random_walk_from_bias_instability(n_density, instability)
    tau = np.logspace(-2, 5, 20001)
    adev = np.sqrt(n_density**2 / tau + k**2 * tau / 3.0)
    assert adev.min() == pytest.approx(0.664 * instability, rel=1e-3)


# --------------------------------------------------------------------------- IMU model


def test_turn_on_bias_is_drawn_once_with_the_configured_spread() -> None:
    params = ImuNoiseParams(
        0.0, 0.0, 0.0, 0.0, gyro_turn_on_bias_rad_s=1e-3, accel_turn_on_bias_m_s2=0.05
    )
    model = ImuNoiseModel(params, np.random.default_rng(1))
    gyro, accel = model.apply(np.ones((500, 3)), np.tile(GRAVITY, (500, 1)), 0.01)
    np.testing.assert_array_equal(gyro, np.tile(1.0 + model.gyro_turn_on_bias_rad_s, (500, 1)))
    np.testing.assert_array_equal(accel, np.tile(GRAVITY + model.accel_turn_on_bias_m_s2, (500, 1)))
    draws = np.array(
        [
            ImuNoiseModel(params, np.random.default_rng(s)).gyro_turn_on_bias_rad_s
            for s in range(400)
        ]
    )
    assert draws.std() == pytest.approx(1e-3, rel=0.1)
    assert abs(draws.mean()) < 2e-4


def test_imu_model_is_deterministic_and_batch_equals_sample_by_sample() -> None:
    params = imu_grade("automotive_mems")
    n = 2500  # crosses two refills of the default 1024-sample block
    true_gyro = np.random.default_rng(9).standard_normal((n, 3))
    batch = ImuNoiseModel(params, np.random.default_rng(42)).apply(true_gyro, true_gyro, 0.01)
    single = ImuNoiseModel(params, np.random.default_rng(42))
    one_by_one = [single.apply(true_gyro[i], true_gyro[i], 0.01) for i in range(n)]
    np.testing.assert_array_equal(batch[0], np.array([g for g, _ in one_by_one]))
    np.testing.assert_array_equal(batch[1], np.array([a for _, a in one_by_one]))
    other = ImuNoiseModel(params, np.random.default_rng(43)).apply(true_gyro, true_gyro, 0.01)
    assert not np.array_equal(batch[0], other[0])
    with pytest.raises(ValueError, match="shape"):
        single.apply(np.zeros(3), np.zeros((2, 3)), 0.01)
    with pytest.raises(ValueError, match="dt_s"):
        single.apply(np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="gyro_noise_density"):
        ImuNoiseParams(-1.0, 0.0, 0.0, 0.0)


def test_grade_names_match_the_scenario_schema() -> None:
    assert set(typing.get_args(ImuGradeName)) == set(IMU_GRADES)
    assert imu_grade("adis16448").gyro_noise_density_rad_s_rthz == pytest.approx(1.7e-4, rel=0.01)
    assert imu_grade("industrial_mems").gyro_noise_density_rad_s_rthz == pytest.approx(
        1.2e-4, rel=0.02
    )
    with pytest.raises(KeyError, match="known grades"):
        imu_grade("tactical")
    cfg = ImuConfig(grade="adis16448", gyro_noise_density_rad_s_rthz=5e-4)
    params = imu_params_from_config(cfg)
    assert params.gyro_noise_density_rad_s_rthz == 5e-4
    assert (
        params.accel_noise_density_m_s2_rthz == imu_grade("adis16448").accel_noise_density_m_s2_rthz
    )


# --------------------------------------------------------------------------- odometry model


def test_odometry_uses_the_actual_wheel_rotation_times_the_nominal_radius() -> None:
    params = OdometryParams(
        wheel_radius_m=0.45,
        radius_scale_error_sigma=0.01,
        speed_noise_m_s=0.0,
        speed_quantum_m_s=0.0,
        steering_bias_sigma_rad=0.004,
        steering_noise_rad=0.0,
        steering_quantum_rad=0.0,
    )
    model = EcuOdometryModel(params, np.random.default_rng(2))
    eps, bias = model.radius_scale_error, model.steering_bias_rad
    for rates, steer in (((10.0, 12.0), 0.1), ((-4.0, -4.0), -0.2), ((0.0, 0.0), 0.0)):
        speed, steering = model.measure(rates, steer)
        assert speed == pytest.approx(np.mean(rates) * 0.45 * (1.0 + eps), rel=1e-12)
        assert steering == pytest.approx(steer + bias, abs=1e-15)
    draws = np.array(
        [EcuOdometryModel(params, np.random.default_rng(s)).radius_scale_error for s in range(400)]
    )
    assert draws.std() == pytest.approx(0.01, rel=0.1)


def test_odometry_noise_and_quantization() -> None:
    noisy = OdometryParams(
        wheel_radius_m=0.45,
        speed_noise_m_s=0.05,
        speed_quantum_m_s=0.0,
        steering_noise_rad=0.01,
        steering_quantum_rad=0.0,
    )
    model = EcuOdometryModel(noisy, np.random.default_rng(4))
    readings = np.array([model.measure((10.0, 10.0), 0.2) for _ in range(20000)])
    assert readings[:, 0].std() == pytest.approx(0.05, rel=0.05)
    assert readings[:, 1].std() == pytest.approx(0.01, rel=0.05)
    quantized = EcuOdometryModel(OdometryParams(wheel_radius_m=0.45), np.random.default_rng(4))
    for _ in range(200):
        speed, steering = quantized.measure((7.77, 7.9), 0.1234)
        assert speed / 0.01 == pytest.approx(round(speed / 0.01), abs=1e-9)
        assert steering / 0.001 == pytest.approx(round(steering / 0.001), abs=1e-9)


# --------------------------------------------------------------------------- camera


@pytest.mark.parametrize("size_fovy", [None, (320, 240, 70.0), (1280, 720, 30.0)],
                         ids=["scenario default", "small wide", "hd narrow"])
def test_intrinsics_follow_the_vertical_field_of_view(size_fovy: tuple | None) -> None:
    cfg = CameraConfig()
    width, height, fovy_deg = size_fovy or (cfg.width_px, cfg.height_px, cfg.fovy_deg)
    K = camera_intrinsics(width, height, fovy_deg)
    # Square pixels, no skew, the principal point at the image centre (OpenCV's pixel
    # centres at integers: the centre of a W-pixel row is (W - 1) / 2).
    assert K[0, 0] == K[1, 1] and K[0, 1] == K[1, 0] == 0.0
    np.testing.assert_allclose(K[:2, 2], [(width - 1) / 2, (height - 1) / 2])
    np.testing.assert_array_equal(K[2], [0.0, 0.0, 1.0])
    # The rays through the image's top and bottom edges (rows -0.5 and H - 0.5) are
    # fovy / 2 above and below the optical axis: fovy spans the full image height.
    edges = np.array([[K[0, 2], -0.5, 1.0], [K[0, 2], height - 0.5, 1.0]])
    rays = np.linalg.solve(K, edges.T)  # columns: camera-frame directions
    angles = np.degrees(np.arctan2(rays[1], rays[2]))
    np.testing.assert_allclose(angles, [-fovy_deg / 2, fovy_deg / 2], rtol=1e-12)


def test_t_body_cam_maps_the_optical_axis_forward_and_projects_known_points() -> None:
    vehicle = VehicleConfig()
    level = camera_from_config(CameraConfig(pitch_deg=0.0), vehicle)
    R, t = level.T_body_cam[:3, :3], level.T_body_cam[:3, 3]
    np.testing.assert_allclose(R @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # z_cam = forward
    np.testing.assert_allclose(R @ [1, 0, 0], [0, -1, 0], atol=1e-12)  # x_cam = right
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, -1], atol=1e-12)  # y_cam = down
    assert t[2] == pytest.approx(2.0) and t[0] > vehicle.wheelbase_m  # on the front, 2 m up
    K = level.K
    ahead = t + np.array([10.0, 0.0, 0.0])
    (uv,), (depth,) = level.project_body_points(ahead)
    np.testing.assert_allclose(uv, K[:2, 2], atol=1e-9)
    assert depth == pytest.approx(10.0)
    (uv_left_up,), _ = level.project_body_points(t + np.array([10.0, 1.0, 0.5]))
    assert uv_left_up[0] == pytest.approx(K[0, 2] - K[0, 0] * 0.1)  # left -> smaller u
    assert uv_left_up[1] == pytest.approx(K[1, 2] - K[1, 1] * 0.05)  # up -> smaller v
    # Pitched down 3 deg: a point at lens height straight ahead is above the image centre.
    pitched = camera_from_config(CameraConfig(pitch_deg=3.0), vehicle)
    (uv,), _ = pitched.project_body_points(t + np.array([10.0, 0.0, 0.0]))
    assert uv[1] == pytest.approx(K[1, 2] - K[1, 1] * math.tan(math.radians(3.0)))
    # Turned left 10 deg: a point straight ahead is right of the centre.
    turned = camera_from_config(CameraConfig(pitch_deg=0.0, yaw_deg=10.0), vehicle)
    (uv,), _ = turned.project_body_points(t + np.array([10.0, 0.0, 0.0]))
    assert uv[0] == pytest.approx(K[0, 2] + K[0, 0] * math.tan(math.radians(10.0)))


def test_mujoco_camera_agrees_with_t_body_cam() -> None:
    cam_cfg = CameraConfig(yaw_deg=-7.0, pitch_deg=4.0, position_body_m=(3.9, 0.3, 2.1))
    model, data, handles = build_proving_ground(
        sensors_cfg=SensorConfig(camera=cam_cfg), start_xy=(3.0, 4.0), start_heading_rad=0.7
    )
    pinhole = camera_from_config(cam_cfg, VehicleConfig())
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, handles.chassis_body)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, handles.camera)
    R_wb, p_wb = data.xmat[body].reshape(3, 3), data.xpos[body]
    R_wc = R_wb @ pinhole.T_body_cam[:3, :3]
    # MuJoCo camera: x right, y up, looking along -z == OpenCV's (x, -y, -z).
    np.testing.assert_allclose(
        data.cam_xmat[cam].reshape(3, 3), R_wc @ np.diag([1, -1, -1]), atol=1e-9
    )
    np.testing.assert_allclose(
        data.cam_xpos[cam], p_wb + R_wb @ pinhole.T_body_cam[:3, 3], atol=1e-9
    )
    assert model.cam_fovy[cam] == pytest.approx(cam_cfg.fovy_deg)


def test_rendered_marker_lands_where_k_and_t_body_cam_project_it() -> None:
    cam_cfg = CameraConfig(width_px=320, height_px=240, yaw_deg=4.0, pitch_deg=3.0)
    spec = mujoco.MjSpec()
    add_proving_ground(spec, 1.0)
    handles = add_vehicle(spec, VehicleConfig(), (0.0, 0.0), 0.0, SensorConfig(camera=cam_cfg))
    spec.add_material(name="glow", rgba=[1, 0, 0, 1], emission=1.0, specular=0.0)
    marker = np.array([15.0, 2.0, 2.8])  # world = body frame: the vehicle sits at the origin
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.3, 0, 0],
        pos=marker.tolist(),
        material="glow",
        contype=0,
        conaffinity=0,
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, cam_cfg.height_px, cam_cfg.width_px) as renderer:
        renderer.update_scene(data, handles.camera)
        image = renderer.render()
    red = (image[:, :, 0] > 150) & (image[:, :, 1] < 60) & (image[:, :, 2] < 60)
    assert red.sum() > 50
    v, u = np.nonzero(red)
    (uv,), (depth,) = camera_from_config(cam_cfg, VehicleConfig()).project_body_points(marker)
    assert depth > 0
    # Within a third of a pixel: the (W-1)/2 principal point, not W/2, is what MuJoCo renders.
    assert u.mean() == pytest.approx(uv[0], abs=0.3)
    assert v.mean() == pytest.approx(uv[1], abs=0.3)


# --------------------------------------------------------------------------- the suite


def _run_suite(seed: int, sensors: SensorConfig, seconds: float = 1.0) -> list:
    model, data, handles = build_proving_ground(sensors_cfg=sensors)
    suite = SensorSuite(model, handles, VehicleConfig(), sensors, np.random.default_rng(seed))
    messages = list(suite.poll(model, data))
    while data.time < seconds - 1e-9:
        apply_command(model, data, suite.ids, 2.0, 0.2)
        messages.extend(suite.advance(model, data))
    return messages


def test_suite_emits_every_stream_on_schedule_with_exact_nanosecond_stamps() -> None:
    messages = _run_suite(0, SensorConfig(), seconds=1.0)
    by_type: dict[type, list[int]] = {}
    for msg in messages:
        by_type.setdefault(type(msg), []).append(msg.t_ns)
    ten_ms = list(range(0, 1_000_000_001, 10_000_000))
    assert by_type[GroundTruthMessage] == ten_ms
    assert by_type[ImuMessage] == ten_ms
    assert by_type[OdometryMessage] == ten_ms
    assert by_type[CameraTrigger] == list(range(0, 1_000_000_001, 100_000_000))
    # Within one time stamp: ground truth, IMU, odometry, camera.
    first = [type(m) for m in messages[:4]]
    assert first == [GroundTruthMessage, ImuMessage, OdometryMessage, CameraTrigger]


def test_suite_is_deterministic_per_seed_and_noise_never_touches_physics() -> None:
    sensors = SensorConfig()
    a, b, c = _run_suite(7, sensors), _run_suite(7, sensors), _run_suite(8, sensors)
    assert a == b
    imu = [m for m in a if isinstance(m, ImuMessage)]
    assert imu != [m for m in c if isinstance(m, ImuMessage)]
    assert [m for m in a if isinstance(m, GroundTruthMessage)] == [
        m for m in c if isinstance(m, GroundTruthMessage)
    ]
    # Each sensor has its own stream: other odometry noise leaves the IMU samples alone.
    other_odometry = SensorConfig(odometry=OdometryConfig(speed_noise_m_s=0.5))
    d = _run_suite(7, other_odometry)
    assert [m for m in d if isinstance(m, ImuMessage)] == imu
    assert [m for m in d if isinstance(m, OdometryMessage)] != [
        m for m in a if isinstance(m, OdometryMessage)
    ]


def test_static_vehicle_imu_reads_zero_rate_and_plus_g_on_z() -> None:
    sensors = SensorConfig(imu=ImuConfig(grade="ideal"))
    model, data, handles = build_proving_ground(sensors_cfg=sensors, start_heading_rad=2.0)
    suite = SensorSuite(model, handles, VehicleConfig(), sensors, np.random.default_rng(0))
    imu = []
    while data.time < 1.0:
        apply_command(model, data, suite.ids, 0.0, 0.0)
        imu += [m for m in suite.advance(model, data) if isinstance(m, ImuMessage)]
    gyro = np.array([m.gyro_rad_s for m in imu])
    accel = np.array([m.accel_m_s2 for m in imu])
    assert np.abs(gyro).max() < 1e-6
    np.testing.assert_allclose(accel, np.tile([0.0, 0.0, 9.81], (len(imu), 1)), atol=0.01)


def test_describe_is_plain_data_with_the_calibration() -> None:
    model, _, handles = build_proving_ground()
    suite = SensorSuite(model, handles, VehicleConfig(), SensorConfig(), np.random.default_rng(0))
    info = json.loads(json.dumps(suite.describe()))
    assert np.array(info["camera"]["K"]).shape == (3, 3)
    assert np.array(info["camera"]["T_body_cam"]).shape == (4, 4)
    assert info["imu"]["grade"] == "industrial_mems"
    assert len(info["imu"]["drawn_gyro_turn_on_bias_rad_s"]) == 3
    assert info["odometry"]["driven_wheels"] == "rear"


def test_sensor_rates_must_be_whole_physics_steps() -> None:
    route = {"segments": [{"type": "straight", "length_m": 100.0}]}
    ok = scenario_from_dict(
        {"name": "t", "route": route, "sensors": {"imu": {"grade": "adis16448"}}}
    )
    assert ok.sensors.imu.grade == "adis16448"
    with pytest.raises(ScenarioError, match=r"sensors\.imu.*rate_hz 300"):
        scenario_from_dict({"name": "t", "route": route, "sensors": {"imu": {"rate_hz": 300.0}}})
    with pytest.raises(ScenarioError, match=r"sensors\.imu\.grade"):
        scenario_from_dict({"name": "t", "route": route, "sensors": {"imu": {"grade": "nope"}}})
