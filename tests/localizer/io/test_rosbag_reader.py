"""localizer.io.ros2.reader and .topics: our bags read back as the dataset folder reads,
bit for bit; foreign layouts through a topic map; every bad input a BagError naming the
topic or file; out-of-order and duplicated stamps dropped and reported."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from localizer.errors import BagError
from localizer.io.dataset import load_dataset
from localizer.io.ros2 import conventions as C  # noqa: N812
from localizer.io.ros2.reader import load_rosbag
from localizer.io.ros2.topics import DEFAULT_TOPICS, TopicMap, load_topic_map
from localizer.pipeline.offline import DatasetRecording
from localizer.testing import rosbags_io as rb
from localizer.types import CameraFrame

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE_TOPICS = ROOT / "docs" / "examples" / "topics_ouster_vehicle.yaml"


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return rb.write_straight_dataset(tmp_path_factory.mktemp("ds") / "straight")


@pytest.fixture(scope="module")
def our_bag(dataset_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return rb.export_dataset_bag(dataset_dir, tmp_path_factory.mktemp("bag") / "straight")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_our_bag_gives_the_dataset_messages_bit_for_bit(
    dataset_dir: Path, tmp_path: Path, storage: str
) -> None:
    bag = load_rosbag(rb.export_dataset_bag(dataset_dir, tmp_path / "bag", storage))
    ds = DatasetRecording(load_dataset(dataset_dir), str(dataset_dir))
    assert bag.warnings == () and bag.notes == ()
    pairs = list(zip(ds.messages(), bag.messages(), strict=True))
    assert len(pairs) == 300 + 300 + 5
    for a, b in pairs:
        assert type(a) is type(b) and type(a.t_s) is type(b.t_s)
        if isinstance(a, CameraFrame):
            assert a.t_s == b.t_s and b.encoded == Path(a.image_path).read_bytes()
        else:
            assert a == b
    ca, cb = ds.camera, bag.camera
    assert ca is not None and cb is not None
    for name in ("K", "T_body_cam", "distortion"):
        assert np.array_equal(getattr(ca, name), getattr(cb, name)), name
    assert (ca.width_px, ca.height_px, ca.rate_hz) == (cb.width_px, cb.height_px, cb.rate_hz)
    ta, tb = ds.ground_truth, bag.ground_truth
    assert ta is not None and tb is not None
    for name in ("t_s", "x_m", "y_m", "theta_rad"):
        assert np.array_equal(getattr(ta, name), getattr(tb, name)), name
    sa, sb = ds.start_pose, bag.start_pose
    assert sa is not None and sb is not None and bag.start_source.startswith("initial pose")
    assert (sa.t_s, sa.x_m, sa.y_m, sa.theta_rad) == (sb.t_s, sb.x_m, sb.y_m, sb.theta_rad)
    assert np.array_equal(sa.covariance, sb.covariance)
    assert bag.time_origin_ns == C.EPOCH_NS


def test_a_single_mcap_file_reads_like_its_folder(our_bag: Path) -> None:
    (mcap,) = our_bag.glob("*.mcap")
    a, b = load_rosbag(our_bag), load_rosbag(mcap)
    assert np.array_equal(a.imu, b.imu) and np.array_equal(a.odom_t_ns, b.odom_t_ns)


def _foreign_bag(path: Path, *, odom_stamps: list[int] | None = None) -> Path:
    """A small bag as a vehicle's drivers record it: other names, a rotated IMU with an
    orientation, odometry without steering, a LiDAR cloud nobody reads."""
    base = 1_690_000_000_250_000_000
    R_base_imu = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # yaw 90, flip
    q_imu = C.quaternion_from_rotation(R_base_imu)
    b = rb.BagBuilder()
    b.add("/tf_static", "tf2_msgs/msg/TFMessage", base, rb.tf_msg(base, [
        ("base_link", "os_sensor", (0.5, 0.0, 1.8), (0.0, 0.0, 0.0, 1.0)),
        ("os_sensor", "os_imu", (0.0, 0.0, 0.03), q_imu)]))
    stamps = odom_stamps or [base + k * 10_000_000 for k in range(20)]
    for k, ns in enumerate(stamps):
        log_ns = base + k * 10_000_000 + 1_000_000  # received in order, whatever the stamp
        gyro_base = np.array([0.001 * k, -0.002, 0.05])
        accel_base = np.array([0.1, 0.2, 9.81])
        b.add("/os/imu", "sensor_msgs/msg/Imu", log_ns, rb.imu_msg(
            ns, "os_imu", R_base_imu.T @ gyro_base, R_base_imu.T @ accel_base,
            q=(0.0, 0.0, 0.38268343, 0.92387953), q_cov0=0.01))
        v = 0.05 if k < 3 else 2.0
        b.add("/vehicle/odom", "nav_msgs/msg/Odometry", log_ns,
              rb.odometry_msg(ns, "odom", "base_link", v, 0.05))
    fields = [rb.T["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d, count=1)
              for n, o, d in (("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7),
                              ("t", 16, 6), ("ring", 20, 4))]
    cloud = rb.T["sensor_msgs/msg/PointCloud2"](
        header=rb.header(base, "os_lidar"), height=1, width=4, fields=fields,
        is_bigendian=False, point_step=24, row_step=96, data=np.zeros(96, np.uint8),
        is_dense=True)
    b.add("/os/points", "sensor_msgs/msg/PointCloud2", base, cloud)
    return b.write(path)


def _foreign_map(**changes: object) -> TopicMap:
    kw: dict[str, object] = dict(imu="/os/imu", wheel_odometry="/vehicle/odom", steering=None,
                                 wheelbase_m=3.0, image=None, camera_info=None,
                                 initial_pose=None, ground_truth=None, time_origin_ns="first",
                                 source="test map")
    kw.update(changes)
    return TopicMap(**kw)  # type: ignore[arg-type]


def test_a_foreign_bag_maps_rotates_the_imu_and_derives_the_steering(tmp_path: Path) -> None:
    rec = load_rosbag(_foreign_bag(tmp_path / "bag"), _foreign_map())
    # time: the first stamp floored to a whole second is the origin
    assert rec.time_origin_ns == 1_690_000_000 * C.NS
    assert rec.imu_t_ns[0] == 250_000_000 and rec.imu_t_ns[1] == 260_000_000
    # IMU in the base frame through the two-link /tf_static chain
    np.testing.assert_allclose(rec.imu[5, :3], [0.005, -0.002, 0.05], atol=1e-12)
    np.testing.assert_allclose(rec.imu[5, 3:], [0.1, 0.2, 9.81], atol=1e-12)
    # steering = atan(yaw_rate L / v) above 0.1 m/s, else 0
    assert rec.odom[0, 1] == 0.0
    assert rec.odom[5, 1] == math.atan(0.05 * 3.0 / 2.0)
    assert rec.camera is None and rec.start_pose is None and rec.ground_truth is None
    assert len(rec.notes) == 1 and "/os/points (sensor_msgs/msg/PointCloud2)" in rec.notes[0]


def test_out_of_order_and_duplicated_stamps_are_dropped_and_reported(tmp_path: Path) -> None:
    base = 1_690_000_000_250_000_000
    stamps = [base + k * 10_000_000 for k in (0, 1, 2, 2, 1, 3, 4)]
    rec = load_rosbag(_foreign_bag(tmp_path / "bag", odom_stamps=stamps), _foreign_map())
    assert rec.imu_t_ns.tolist() == [250_000_000 + k * 10_000_000 for k in (0, 1, 2, 3, 4)]
    text = "\n".join(rec.warnings)
    assert "/os/imu: message 3 dropped (duplicated stamp)" in text
    assert "/os/imu: message 4 dropped (stamp out of order)" in text
    assert "/vehicle/odom: message 3 dropped (duplicated stamp)" in text


def test_odometry_without_steering_at_its_stamp_is_dropped_and_reported(
    dataset_dir: Path, tmp_path: Path
) -> None:
    bag = rb.export_dataset_bag(dataset_dir, tmp_path / "src")
    src = load_rosbag(bag)
    b = rb.BagBuilder()
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        skipped = 0
        for conn, ns, raw in reader.messages():
            if conn.topic == C.TOPIC_STEERING and skipped < 2 and ns > C.EPOCH_NS + 10**9:
                skipped += 1
                continue
            b.add(conn.topic, conn.msgtype, ns, reader.deserialize(raw, conn.msgtype))
    rec = load_rosbag(b.write(tmp_path / "dst"))
    assert len(rec.odom_t_ns) == len(src.odom_t_ns) - 2
    assert any(w.startswith(f"{C.TOPIC_WHEEL_ODOM}: messages 101, 102 dropped (no")
               for w in rec.warnings), rec.warnings


def test_missing_topic_wrong_type_and_unknown_names_are_bag_errors(our_bag: Path) -> None:
    with pytest.raises(BagError, match=r"topic /nope \(imu, from test\) is not in the bag"):
        load_rosbag(our_bag, TopicMap(imu="/nope", source="test"))
    with pytest.raises(BagError, match=rf"topic {C.TOPIC_WHEEL_ODOM} \(imu\) has type"
                                       r" nav_msgs/msg/Odometry; expected sensor_msgs/msg/Imu"):
        load_rosbag(our_bag, TopicMap(imu=C.TOPIC_WHEEL_ODOM, wheel_odometry=C.TOPIC_IMU))
    with pytest.raises(BagError, match=r"ground_truth.*not in the bag"):
        load_rosbag(our_bag, TopicMap(ground_truth="/gnss/pose"))
    with pytest.raises(BagError, match="no /tf_static chain from 'base_link' to 'cam_x'"):
        load_rosbag(our_bag, TopicMap(camera_frame="cam_x"))


def test_truncated_corrupted_and_unknown_storage_bags_name_the_file(
    our_bag: Path, tmp_path: Path
) -> None:
    truncated = shutil.copytree(our_bag, tmp_path / "truncated")
    (mcap,) = truncated.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=str(truncated)):
        load_rosbag(truncated)
    corrupted = shutil.copytree(our_bag, tmp_path / "corrupted")
    (mcap,) = corrupted.glob("*.mcap")
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3 : len(data) // 3 + 4000] = b"\xa5" * 4000
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match=str(corrupted)):
        rec = load_rosbag(corrupted)
        list(rec.messages())
    plugin = shutil.copytree(our_bag, tmp_path / "plugin")
    meta = plugin / "metadata.yaml"
    meta.write_text(meta.read_text().replace("storage_identifier: mcap",
                                             "storage_identifier: foo"))
    with pytest.raises(BagError, match=rf"{plugin}/metadata.yaml: .*'foo' not supported"):
        load_rosbag(plugin)
    with pytest.raises(BagError, match="no such bag"):
        load_rosbag(tmp_path / "absent")


def test_topic_map_files_are_validated_naming_file_and_key(tmp_path: Path) -> None:
    good = load_topic_map(EXAMPLE_TOPICS)
    assert good.steering is None and good.wheelbase_m is not None
    assert good.time_origin_ns == "first" and good.image is not None
    assert good.offset_ns(good.image) == -20_000_000
    cases = {
        "imu: {topic: /a}\nwheel_odometry: {topic: /b}\ncamera: null\nsteering: null\n":
            "steering: without a steering topic .* needs wheelbase_m",
        "imu: {topic: /a}\nwheel_odometry: {topic: /b}\ncamera: null\nsteering: null\n"
        "wheelbase_m: 3\nbogus: 1\n": r"unknown key\(s\) \['bogus'\]; allowed: imu",
        "imu: {topc: /a}\nwheel_odometry: {topic: /b}\ncamera: null\nsteering: null\n"
        "wheelbase_m: 3\n": r"imu: unknown key\(s\) \['topc'\]; allowed: topic, frame",
        "imu: {topic: /a}\nwheel_odometry: {topic: /b}\ncamera: null\nsteering: null\n"
        "wheelbase_m: 3\ntime_origin_ns: 1.5\n": "time_origin_ns: expected an integer",
        "imu: {topic: /a}\nwheel_odometry: {topic: /b}\ncamera: null\nsteering: null\n"
        "wheelbase_m: 3\ntime_offsets_s: {/c: 0.1}\n": "time_offsets_s: '/c' is not a mapped",
        "imu: {topic: /a}\nwheel_odometry: {topic: /b}\ncamera: null\nsteering: null\n"
        "wheelbase_m: 3\ntime_offsets_s: {/a: 1e-10}\n": "not a whole number of nanoseconds",
        "wheel_odometry: {topic: /b}\n": "imu: missing",
    }
    for k, (text, message) in enumerate(cases.items()):
        path = tmp_path / f"map{k}.yaml"
        path.write_text(text)
        with pytest.raises(BagError, match=rf"{path}: .*{message}"):
            load_topic_map(path)
    assert DEFAULT_TOPICS.imu == C.TOPIC_IMU and DEFAULT_TOPICS.time_origin_ns == C.EPOCH_NS


def test_a_sensor_frame_that_is_the_root_above_base_link_is_found() -> None:
    """/tf_static may hang base_link below the sensor (imu_link -> base_link): the chain
    base -> imu is then that transform inverted."""
    from localizer.io.ros2.reader import _chain

    T_imu_base = np.eye(4)
    T_imu_base[:3, 3] = (0.5, -0.2, 1.0)
    T_imu_base[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    tf = {"base_link": ("imu_link", T_imu_base)}
    got = _chain(tf, "base_link", "imu_link", Path("bag"), "imu")
    np.testing.assert_allclose(got, np.linalg.inv(T_imu_base), atol=1e-12)
