"""`minesim export`: a dataset folder becomes a rosbag2 bag whose every message decodes, with
rosbags and with the mcap package, to the folder's values (docs/ros2.md)."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability

from localizer.errors import BagError, DatasetError
from localizer.io.dataset import load_dataset
from localizer.io.images import decode_jpeg
from localizer.io.ros2 import conventions as conv
from localizer.io.trajectory import parse_stamp_ns
from localizer.pipeline.offline import START_COVARIANCE
from minesim.app.cli import main
from minesim.app.export import (
    WheelOdometry,
    _calibration,
    export_rosbag2,
    wheel_odometry,
)
from minesim.dataset import DatasetRecorder

ROOT = Path(__file__).resolve().parents[3]
N, EVERY = 60, 10  # IMU/odometry/truth rows; a frame every EVERY rows
T0_NS = 1_234_567_890_123  # drive time of the first row: 1234.567890123 s, not float-exact
STEP_NS = 10_000_000
WHEELBASE = 3.0
K = [[500.0, 0.0, 31.5], [0.0, 500.0, 23.5], [0.0, 0.0, 1.0]]
# A camera pitched down 3 deg, as the default vehicle's: its rotation read back through its
# quaternion is not the same floats, so the bag must carry the RAW one's quaternion.
T_BODY_CAM = [
    [0.0, -0.052335956242943835, 0.9986295347545738, 4.05],
    [-0.9999999999999999, 0.0, 0.0, 0.0],
    [0.0, -0.9986295347545738, -0.052335956242943835, 2.0],
    [0.0, 0.0, 0.0, 1.0],
]
T_BODY_IMU = [[1.0, 0, 0, 1.5], [0, 1.0, 0, 0.0], [0, 0, 1.0, 1.0], [0, 0, 0, 1.0]]
META = {
    "scenario": "unit",
    "seed": 3,
    "vehicle": {"wheelbase_m": WHEELBASE},
    "imu": {
        "rate_hz": 100.0,
        "gyro_noise_density_rad_s_rthz": 1e-4,
        "accel_noise_density_m_s2_rthz": 1e-3,
        "T_body_imu": T_BODY_IMU,
    },
    "odometry": {
        "rate_hz": 100.0,
        "speed_noise_m_s": 0.01,
        "speed_quantum_m_s": 0.01,
        "steering_noise_rad": 0.002,
        "steering_quantum_rad": 0.001,
    },
    "camera": {"width_px": 64, "height_px": 48, "K": K, "T_body_cam": T_BODY_CAM},
}
GT_YAW = math.pi / 2  # the truth drives north at 10 m/s, facing north: 10 m/s forward
GT_Q = (0.0, 0.0, math.sin(GT_YAW / 2), math.cos(GT_YAW / 2))


def _record(root: Path, meta: dict[str, Any] = META) -> None:
    rng = np.random.default_rng(5)
    with DatasetRecorder(root, meta) as rec:
        for i in range(N):
            t = T0_NS + i * STEP_NS
            rec.write_imu(t, rng.normal(size=3), rng.normal(size=3) + np.array([0.0, 0.0, 9.81]))
            rec.write_odometry(t, 2.0 + rng.normal(), 0.1 * rng.normal())
            rec.write_groundtruth(t, [1.0, 2.0 + 0.1 * i, 0.5], GT_Q)
            if i % EVERY == 0:
                rec.write_frame(t, rng.integers(0, 255, size=(48, 64, 3), dtype=np.uint8))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("export") / "ds"
    _record(root)
    return root


@pytest.fixture(scope="module")
def bag(dataset: Path) -> Path:
    out = dataset.parent / "bag"
    summary = export_rosbag2(dataset, out)
    assert summary.path == out and summary.bag_bytes > 0
    assert summary.duration_s == pytest.approx((N - 1) * STEP_NS / 1e9)
    return out


def _read(bag: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, Any]]:
    """topic -> [(log time, message)] in bag order, and topic -> connection (rosbags)."""
    out: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        for conn, log_ns, raw in reader.messages():
            out[conn.topic].append((log_ns, reader.deserialize(raw, conn.msgtype)))
    return dict(out), conns


def _stamp(msg: Any) -> int:
    return msg.header.stamp.sec * conv.NS + msg.header.stamp.nanosec


def test_tum_times_parse_to_exact_nanoseconds() -> None:
    """The one TUM stamp parser (localizer.io.trajectory), which the dataset reader's
    gt_t_ns and so the exported truth stamps come from."""
    assert parse_stamp_ns("1234.567890123") == 1_234_567_890_123
    assert parse_stamp_ns("0.000000000") == 0
    assert parse_stamp_ns("12.5") == 12_500_000_000
    assert parse_stamp_ns("7") == 7 * conv.NS
    for bad in ("1.2e3", "-1.0", "1.0000000001", "x", ""):
        with pytest.raises(ValueError):
            parse_stamp_ns(bad)


def test_every_message_decodes_to_the_dataset_values(dataset: Path, bag: Path) -> None:
    ds = load_dataset(dataset)
    msgs, conns = _read(bag)
    n_frames = len(ds.frame_files)
    assert {t: len(v) for t, v in msgs.items()} == {
        conv.TOPIC_TF_STATIC: 1,
        conv.TOPIC_INITIAL_POSE: 1,
        conv.TOPIC_IMU: N,
        conv.TOPIC_WHEEL_ODOM: N,
        conv.TOPIC_STEERING: N,
        conv.TOPIC_IMAGE_COMPRESSED: n_frames,
        conv.TOPIC_CAMERA_INFO: n_frames,
        conv.TOPIC_GT_POSE: N,
        conv.TOPIC_GT_ODOM: N,
    }
    stamps = [conv.stamp_ns(int(t)) for t in ds.imu_t_ns]
    assert stamps[0] == conv.EPOCH_NS + T0_NS

    imu = [m for _, m in msgs[conv.TOPIC_IMU]]
    assert [_stamp(m) for m in imu] == stamps
    assert {m.header.frame_id for m in imu} == {conv.IMU_FRAME}
    gyro = [[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in imu]
    acc = [[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
           for m in imu]  # fmt: skip
    np.testing.assert_array_equal(gyro, ds.imu[:, :3])
    np.testing.assert_array_equal(acc, ds.imu[:, 3:])
    m = imu[0]
    assert m.orientation_covariance[0] == -1.0
    np.testing.assert_allclose(
        m.angular_velocity_covariance, np.diag([(1e-4 * 10) ** 2] * 3).ravel()
    )
    np.testing.assert_allclose(m.linear_acceleration_covariance, np.diag([1e-6 * 100] * 3).ravel())

    odo = [m for _, m in msgs[conv.TOPIC_WHEEL_ODOM]]
    assert [_stamp(m) for m in odo] == stamps
    assert {(m.header.frame_id, m.child_frame_id) for m in odo} == {
        (conv.ODOM_FRAME, conv.BASE_FRAME)
    }
    v, steer = ds.odom[:, 0], ds.odom[:, 1]
    np.testing.assert_array_equal([m.twist.twist.linear.x for m in odo], v)
    np.testing.assert_array_equal(
        [m.twist.twist.angular.z for m in odo], v * np.tan(steer) / WHEELBASE
    )
    assert odo[0].twist.covariance[0] == pytest.approx(0.01**2 + 0.01**2 / 12)
    var_x = [m.pose.covariance[0] for m in odo]
    assert var_x[0] == 0.0 and np.all(np.diff(var_x) >= 0) and var_x[-1] > 0  # it grows
    joints = [m for _, m in msgs[conv.TOPIC_STEERING]]
    assert [_stamp(m) for m in joints] == stamps
    assert all(list(m.name) == [conv.STEERING_JOINT] for m in joints)
    np.testing.assert_array_equal([m.position[0] for m in joints], steer)
    assert all(len(m.position) == 1 and len(m.velocity) == len(m.effort) == 0 for m in joints)

    frames = [m for _, m in msgs[conv.TOPIC_IMAGE_COMPRESSED]]
    infos = [m for _, m in msgs[conv.TOPIC_CAMERA_INFO]]
    frame_stamps = [conv.stamp_ns(int(t)) for t in ds.frame_t_ns]
    assert [_stamp(m) for m in frames] == [_stamp(m) for m in infos] == frame_stamps
    for m, name in zip(frames, ds.frame_files, strict=True):
        assert m.format == "jpeg" and m.header.frame_id == conv.CAMERA_FRAME
        assert bytes(m.data) == (dataset / "cam0" / "data" / name).read_bytes()
    info = infos[0]
    assert (info.width, info.height, info.distortion_model) == (64, 48, "plumb_bob")
    np.testing.assert_array_equal(info.k, np.ravel(K))
    np.testing.assert_array_equal(info.d, np.zeros(5))
    np.testing.assert_array_equal(info.r, np.eye(3).ravel())
    np.testing.assert_array_equal(info.p, np.hstack([K, np.zeros((3, 1))]).ravel())

    gt_ns = [conv.stamp_ns(T0_NS + i * STEP_NS) for i in range(N)]  # exact, not via floats
    poses = [m for _, m in msgs[conv.TOPIC_GT_POSE]]
    assert [_stamp(m) for m in poses] == gt_ns
    got = [
        [m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
         m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w]
        for m in poses
    ]  # fmt: skip
    np.testing.assert_array_equal(got, ds.gt)
    gt_odo = [m for _, m in msgs[conv.TOPIC_GT_ODOM]]
    assert [_stamp(m) for m in gt_odo] == gt_ns and gt_odo[0].header.frame_id == conv.MAP_FRAME
    assert gt_odo[5].child_frame_id == conv.BASE_FRAME
    lin = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y] for m in gt_odo])
    np.testing.assert_allclose(lin, np.tile([10.0, 0.0], (N, 1)), atol=1e-9)  # body frame
    assert max(abs(m.twist.twist.angular.z) for m in gt_odo) < 1e-12

    (log_ns, init), = msgs[conv.TOPIC_INITIAL_POSE]  # fmt: skip
    assert _stamp(init) == log_ns == gt_ns[0] and init.header.frame_id == conv.MAP_FRAME
    p = init.pose.pose
    np.testing.assert_array_equal(
        [p.position.x, p.position.y, p.position.z, p.orientation.z, p.orientation.w],
        ds.gt[0, [0, 1, 2, 5, 6]],
    )
    cov = np.zeros(36)
    cov[[0, 7, 35]] = np.diag(START_COVARIANCE)
    np.testing.assert_array_equal(init.pose.covariance, cov)

    # /tf_static: one latched message at the first stamp; the camera's rotation read back
    # through its quaternion is load_dataset's T_body_cam bit for bit.
    (log_ns, tf), = msgs[conv.TOPIC_TF_STATIC]  # fmt: skip
    assert log_ns == stamps[0]
    (qos,) = conns[conv.TOPIC_TF_STATIC].ext.offered_qos_profiles
    assert qos.durability == QosDurability.TRANSIENT_LOCAL and qos.depth == 1
    by_child = {t.child_frame_id: t for t in tf.transforms}
    assert set(by_child) == {conv.IMU_FRAME, conv.CAMERA_FRAME}
    assert {t.header.frame_id for t in tf.transforms} == {conv.BASE_FRAME}
    cam = by_child[conv.CAMERA_FRAME].transform
    q = [cam.rotation.x, cam.rotation.y, cam.rotation.z, cam.rotation.w]
    T = conv.rigid_from_quaternion([cam.translation.x, cam.translation.y, cam.translation.z], q)
    assert ds.meta.camera is not None
    np.testing.assert_array_equal(T, ds.meta.camera.T_body_cam)
    assert not np.array_equal(T[:3, :3], np.array(T_BODY_CAM)[:3, :3])  # the test can fail
    imu_tf = by_child[conv.IMU_FRAME].transform
    assert (imu_tf.translation.x, imu_tf.translation.y, imu_tf.translation.z) == (1.5, 0.0, 1.0)
    assert (imu_tf.rotation.x, imu_tf.rotation.y, imu_tf.rotation.z, imu_tf.rotation.w) == (
        0.0, 0.0, 0.0, 1.0,
    )  # fmt: skip

    # Stamp order across topics; every log time is its message's header stamp.
    with AnyReader([bag]) as reader:
        log_times = [t for _, t, _ in reader.messages()]
    assert log_times == sorted(log_times)
    for topic, items in msgs.items():
        if topic != conv.TOPIC_TF_STATIC:
            assert all(t == _stamp(m) for t, m in items), topic


def test_the_mcap_package_decodes_the_bag(dataset: Path, bag: Path) -> None:
    ds = load_dataset(dataset)
    counts: dict[str, int] = defaultdict(int)
    with (bag / "bag.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert {ch.compression for ch in summary.chunk_indexes} == {"zstd"}
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == conv.TOPIC_IMAGE_COMPRESSED:
                name = ds.frame_files[counts[channel.topic] - 1]
                assert bytes(decoded.data) == (dataset / "cam0" / "data" / name).read_bytes()
            elif channel.topic == conv.TOPIC_IMU:
                i = counts[channel.topic] - 1
                assert message.log_time == conv.stamp_ns(int(ds.imu_t_ns[i]))
                stamp = decoded.header.stamp
                assert stamp.sec * conv.NS + stamp.nanosec == message.log_time
                assert decoded.angular_velocity.z == ds.imu[i, 2]
            elif channel.topic == conv.TOPIC_STEERING:
                assert list(decoded.position) == [ds.odom[counts[channel.topic] - 1, 1]]
    assert counts[conv.TOPIC_IMU] == N and counts[conv.TOPIC_GT_ODOM] == N
    assert counts[conv.TOPIC_IMAGE_COMPRESSED] == len(ds.frame_files)


def test_sqlite3_jazzy_and_raw_images_read_back(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "sq"
    summary = export_rosbag2(dataset, out, storage="sqlite3", distro="jazzy", raw_images=True)
    assert (out / "sq.db3").is_file()
    meta = (out / "metadata.yaml").read_text()
    assert "version: 9" in meta and "storage_identifier: sqlite3" in meta
    msgs, _ = _read(out)
    assert summary.counts == {t: len(v) for t, v in msgs.items()}
    ds = load_dataset(dataset)
    raw = [m for _, m in msgs[conv.TOPIC_IMAGE_RAW]]
    assert len(raw) == len(ds.frame_files)
    for m, name in zip(raw, ds.frame_files, strict=True):
        assert (m.encoding, m.width, m.height, m.step) == ("rgb8", 64, 48, 64 * 3)
        rgb = decode_jpeg((dataset / "cam0" / "data" / name).read_bytes())
        np.testing.assert_array_equal(np.asarray(m.data).reshape(48, 64, 3), rgb)
    np.testing.assert_array_equal(
        [m.angular_velocity.x for _, m in msgs[conv.TOPIC_IMU]], ds.imu[:, 0]
    )


def test_exporting_twice_gives_identical_bags(dataset: Path, bag: Path, tmp_path: Path) -> None:
    again = tmp_path / "bag"  # the same bag name: the MCAP file's name is inside it
    export_rosbag2(dataset, again)
    assert (again / "bag.mcap").read_bytes() == (bag / "bag.mcap").read_bytes()
    assert (again / "metadata.yaml").read_bytes() == (bag / "metadata.yaml").read_bytes()


def test_wheel_odometry_drives_a_circle(tmp_path: Path) -> None:
    """Constant speed and steering: the dead-reckoned pose runs on the circle of radius
    L / tan(steering) (an independent closed form, not the exporter's recursion)."""
    with DatasetRecorder(tmp_path / "ds", META):
        pass  # only meta.yaml: the calibration
    cal = _calibration(load_dataset(tmp_path / "ds"))
    t = np.arange(1001, dtype=np.int64) * STEP_NS
    v, steer = 2.0, 0.2
    odo: WheelOdometry = wheel_odometry(t, np.full(t.size, v), np.full(t.size, steer), cal)
    R = WHEELBASE / math.tan(steer)
    theta = v * (t[-1] / 1e9) / R
    assert odo.yaw_rad[-1] == pytest.approx(theta, abs=1e-12)
    # The midpoint rule's only error is arc against chord, dtheta^2 / 24 of the 20 m driven
    # (1.5e-6 m); without the midpoint heading it would be dtheta / 2 of it (1.3 cm).
    assert odo.x_m[-1] == pytest.approx(R * math.sin(theta), abs=1e-5)
    assert odo.y_m[-1] == pytest.approx(R * (1 - math.cos(theta)), abs=1e-5)
    assert np.all(np.diff(odo.cov_xyyaw[:, 2, 2]) > 0)  # heading variance grows


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"storage": "rosbag1"}, BagError, "unknown storage 'rosbag1'"),
        ({"distro": "iron"}, BagError, "unknown distro 'iron'"),
    ],
)
def test_unknown_storage_or_distro_writes_nothing(
    dataset: Path, tmp_path: Path, kwargs: dict[str, str], error: type, match: str
) -> None:
    with pytest.raises(error, match=match):
        export_rosbag2(dataset, tmp_path / "out", **kwargs)
    assert _listing(tmp_path) == []


def test_existing_output_is_kept_without_force_and_replaced_with_it(
    dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(BagError, match="exists; pass --force"):
        export_rosbag2(dataset, out)
    assert _listing(out) == ["keep.txt"] and _listing(tmp_path) == ["out"]
    export_rosbag2(dataset, out, force=True)
    assert _listing(out) == ["metadata.yaml", "out.mcap"] and _listing(tmp_path) == ["out"]


def test_a_folder_that_is_no_dataset_writes_nothing(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match=r"not a dataset \(no meta\.yaml\)"):
        export_rosbag2(tmp_path / "empty", tmp_path / "out")
    assert _listing(tmp_path) == ["empty"]


def test_a_frame_missing_mid_way_leaves_no_bag_and_no_temp(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    _record(root)
    ds = load_dataset(root)
    (root / "cam0" / "data" / ds.frame_files[3]).unlink()
    with pytest.raises(DatasetError, match=ds.frame_files[3]):
        export_rosbag2(root, tmp_path / "out")
    assert _listing(tmp_path) == ["ds"]


def test_cli_export_prints_the_summary_and_exits_2_on_bad_input(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "b"
    assert main(["export", str(dataset), "--rosbag2", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert f"-> {out}" in text and "MB" in text
    assert f"{conv.TOPIC_IMU} " in text and f" {N}\n" in text
    for argv, needle in [
        (["--rosbag2", str(out)], "exists; pass --force"),
        (["--rosbag2", str(tmp_path / "c"), "--storage", "zip"], "unknown storage 'zip'"),
        (["--rosbag2", str(tmp_path / "c"), "--distro", "iron"], "unknown distro 'iron'"),
    ]:
        assert main(["export", str(dataset), *argv]) == 2
        err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert len(err) == 1 and needle in err[0], err
    assert main(["export", str(tmp_path / "nothing"), "--rosbag2", str(tmp_path / "c")]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "not a dataset" in err[0], err
    assert _listing(tmp_path) == ["b"]


def test_cli_drive_to_a_bag_removes_its_temporary_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "drive_bag"
    argv = ["drive", str(ROOT / "scenarios" / "short.yaml"), "--rosbag2", str(out)]
    status = main([*argv, "--max-time", "0.3", "--no-camera", "--quiet"])
    assert status == 1  # stopped before the end of the route, as asked
    assert _listing(tmp_path) == ["drive_bag"]  # the temporary dataset folder is gone
    msgs, _ = _read(out)
    assert len(msgs[conv.TOPIC_IMU]) in (30, 31) and len(msgs[conv.TOPIC_TF_STATIC]) == 1
    assert conv.TOPIC_IMAGE_COMPRESSED not in msgs
    assert "dataset:" not in capsys.readouterr().out


def test_an_interrupted_recording_exports_its_whole_rows(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    rec = DatasetRecorder(root, META)  # never closed: meta.yaml says complete: false
    for i in range(5):
        t = T0_NS + i * STEP_NS
        rec.write_imu(t, [0.0, 0.0, 0.1], [0.0, 0.0, 9.81])
        rec.write_odometry(t, 1.0, 0.0)
        rec.write_groundtruth(t, [float(i), 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    with open(root / "groundtruth.tum", "a", encoding="utf-8") as f:
        f.write("1234.6178901")  # torn mid-row by the crash
    summary = export_rosbag2(root, tmp_path / "bag")
    assert any("truncated" in w for w in summary.warnings)
    msgs, _ = _read(tmp_path / "bag")
    assert [_stamp(m) for _, m in msgs[conv.TOPIC_GT_POSE]] == [
        conv.stamp_ns(T0_NS + i * STEP_NS) for i in range(5)
    ]
    assert len(msgs[conv.TOPIC_IMU]) == 5
