"""`localizer run`: a bag recorded elsewhere (its own topic names and frames) mapped with
docs/examples/topics_ouster_vehicle.yaml and localized; a run without ground truth; bad
input as one error line, exit 2 and nothing written; a dataset folder gives what
localize_dataset gives; --bag-out.

(Named test_localizer_cli.py: tests/minesim/app/test_cli.py holds the basename.)
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from localizer.cli import main
from localizer.io.ros2 import conventions as C  # noqa: N812
from localizer.pipeline.methods import select_methods
from localizer.pipeline.offline import localize_dataset
from localizer.testing import rosbags_io as rb
from localizer.testing.scenes import T_BODY_CAM, K

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE_TOPICS = ROOT / "docs" / "examples" / "topics_ouster_vehicle.yaml"
BASE_NS = 1_690_000_000_300_000_000  # the vehicle's clock (ROS time), not a whole second
DURATION_S = 6.0
N_FRAMES = 60
CAMERA_LATE_NS = 20_000_000  # the camera driver's stamps are late; the topic file says so


def _vehicle_bag(path: Path) -> Path:
    """The straight scene as a vehicle's drivers record it (names of EXAMPLE_TOPICS): an
    Ouster IMU mounted yawed 90 deg and upside down, with its own orientation estimate, an
    Ouster cloud with x, y, z, intensity, t (uint32 ns) and ring, a compressed camera whose
    optical frame hangs off camera_link, odometry without steering, RTK poses as truth."""
    R_base_imu = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    R_link_optical = T_BODY_CAM[:3, :3]
    b = rb.BagBuilder()
    b.add("/tf_static", "tf2_msgs/msg/TFMessage", BASE_NS, rb.tf_msg(BASE_NS, [
        ("base_link", "os_sensor", (0.5, 0.0, 1.8), (0.0, 0.0, 0.0, 1.0)),
        ("os_sensor", "os_imu", (0.006, -0.012, 0.008), C.quaternion_from_rotation(R_base_imu)),
        ("os_sensor", "os_lidar", (0.0, 0.0, 0.036), (0.0, 0.0, 1.0, 0.0)),
        ("base_link", "camera_link", T_BODY_CAM[:3, 3], (0.0, 0.0, 0.0, 1.0)),
        ("camera_link", "camera_optical_frame", (0.0, 0.0, 0.0),
         C.quaternion_from_rotation(R_link_optical))]))
    v = rb.SCENE_SPEED_M_S
    for k in range(round(DURATION_S * 100)):
        t = k * 10_000_000
        ns = BASE_NS + t
        gyro = R_base_imu.T @ np.array([0.0, 0.0, 0.0])
        accel = R_base_imu.T @ np.array([0.0, 0.0, 9.81])
        b.add("/ouster/imu", "sensor_msgs/msg/Imu", ns, rb.imu_msg(
            ns, "os_imu", gyro, accel, q=(1.0, 0.0, 0.0, 0.0), q_cov0=0.001))
        b.add("/vehicle/odom", "nav_msgs/msg/Odometry", ns,
              rb.odometry_msg(ns, "odom", "base_link", v, 0.0))
        x = rb.SCENE_X0_M + v * t / C.NS
        b.add("/rtk/odom", "nav_msgs/msg/Odometry", ns, rb.odometry_msg(
            ns, "map", "base_link", v, 0.0, rb.pose(x, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0))))
        if k % 10 == 0:
            cloud = rb.T["sensor_msgs/msg/PointCloud2"](
                header=rb.header(ns, "os_lidar"), height=1, width=2, is_bigendian=False,
                point_step=20, row_step=40, data=np.zeros(40, np.uint8), is_dense=True,
                fields=[rb.T["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d,
                                                           count=1)
                        for n, o, d in (("x", 0, 7), ("y", 4, 7), ("z", 8, 7),
                                        ("intensity", 12, 7), ("t", 16, 6), ("ring", 18, 4))])
            b.add("/ouster/points", "sensor_msgs/msg/PointCloud2", ns, cloud)
    for t, jpeg in rb.straight_scene_frames(N_FRAMES):
        ns = BASE_NS + t + CAMERA_LATE_NS
        b.add("/camera/image_raw/compressed", "sensor_msgs/msg/CompressedImage", ns,
              rb.compressed_msg(ns, "camera_optical_frame", jpeg))
        b.add("/camera/camera_info", "sensor_msgs/msg/CameraInfo", ns, rb.camera_info_msg(
            ns, "camera_optical_frame", 640, 480, K, [0.0] * 5))
    return b.write(path)


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("vehicle")
    return _vehicle_bag(root / "drive"), rb.write_prior_map(rb.straight_scene_map(),
                                                            root / "map")


def _run(*args: object) -> int:
    return main(["run", *(str(a) for a in args), "--quiet"])


def test_a_vehicle_bag_is_mapped_by_a_topic_file_and_localized(
    vehicle: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, map_dir = vehicle
    out = tmp_path / "out"
    assert _run(bag, "--topics", EXAMPLE_TOPICS, "--map", map_dir, "-o", out) == 0
    err = capsys.readouterr().err
    assert "unmapped topics, not read: /ouster/points (sensor_msgs/msg/PointCloud2)" in err
    assert "start pose from the first ground-truth pose (/rtk/odom)" in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["frames"] == N_FRAMES
    # the CompressedImage bytes reach the sign front end: plates read, fixes taken
    assert metrics["methods"]["ours"]["fixes_used"] > 0
    assert metrics["info"]["time_origin_ns"] == 1_690_000_000 * C.NS
    for name in ("ours", "dead_reckoning", "ekf_fixes", "particle_filter", "plain_can"):
        m = metrics["methods"][name]
        assert m["final_status"] and m["max_ae_m"] < 0.3, (name, m["max_ae_m"])
        assert m["angle_mean_ae_deg"] < 1.0, name
    est = np.loadtxt(out / "estimates" / "dead_reckoning.tum")
    assert est.shape[0] == round(DURATION_S * 100)
    assert est[0, 0] == pytest.approx(0.3)  # drive time: stamp minus the floored origin
    assert est[-1, 1] == pytest.approx(rb.SCENE_X0_M + rb.SCENE_SPEED_M_S * 5.99, abs=0.3)


def test_without_ground_truth_a_start_is_needed_and_no_errors_are_reported(
    vehicle: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, map_dir = vehicle
    topics = tmp_path / "topics.yaml"
    topics.write_text(EXAMPLE_TOPICS.read_text().replace("  topic: /rtk/odom", "  ").replace(
        "ground_truth:\n  ", "ground_truth: null\n"))
    args = ("--topics", topics, "--map", map_dir, "--no-signs", "--methods", "dead_reckoning")
    assert _run(bag, *args, "-o", tmp_path / "a") == 2
    assert "no start pose" in capsys.readouterr().err and not (tmp_path / "a").exists()
    out = tmp_path / "b"
    assert _run(bag, *args, "--start", f"{rb.SCENE_X0_M},0,0", "-o", out) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["ground_truth"] is None
    assert "max_ae_m" not in metrics["methods"]["dead_reckoning"]
    assert "no error metrics" in (out / "report.md").read_text()
    assert sorted(p.name for p in (out / "estimates").iterdir()) == ["dead_reckoning.tum"]
    # a TUM file in the bag's clock (ROS time) evaluates; one in drive time is refused
    rows = [f"{(BASE_NS + k * 10**7) // C.NS}.{(BASE_NS + k * 10**7) % C.NS:09d}"
            f" {rb.SCENE_X0_M + 0.02 * k} 0 0 0 0 0 1" for k in range(600)]
    tum = tmp_path / "truth.tum"
    tum.write_text("\n".join(rows) + "\n")
    assert _run(bag, *args, "--start", "5,0,0", "--ground-truth", tum, "-o", tmp_path / "c") == 0
    m = json.loads((tmp_path / "c" / "metrics.json").read_text())["methods"]["dead_reckoning"]
    assert m["max_ae_m"] < 0.3
    tum.write_text("\n".join(f"{k / 100:.2f} {5 + 0.02 * k} 0 0 0 0 0 1" for k in range(9)))
    capsys.readouterr()
    assert _run(bag, *args, "--start", "5,0,0", "--ground-truth", tum, "-o", tmp_path / "d") == 2
    assert "clock mismatch" in capsys.readouterr().err and not (tmp_path / "d").exists()


def _assert_bad_input(capsys: pytest.CaptureFixture[str], code: int, out: Path,
                      *needles: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("localizer: error: "), err
    for needle in needles:
        assert needle in err[0], (needle, err[0])
    assert not out.exists() and not list(out.parent.glob(f".{out.name}.tmp-*"))


def test_bad_input_is_one_error_line_exit_2_and_nothing_written(
    vehicle: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, map_dir = vehicle
    out = tmp_path / "out"
    code = _run(bag, "--map", map_dir, "-o", out)  # our default topics are not in it
    _assert_bad_input(capsys, code, out, str(bag), f"topic {C.TOPIC_IMU} (imu", "not in the bag")
    topics = tmp_path / "t.yaml"
    topics.write_text(EXAMPLE_TOPICS.read_text().replace("/vehicle/odom", "/ouster/imu", 1))
    code = _run(bag, "--topics", topics, "--map", map_dir, "-o", out)
    _assert_bad_input(capsys, code, out, "/ouster/imu", "wheel_odometry")
    broken = shutil.copytree(bag, tmp_path / "broken")
    (mcap,) = broken.glob("*.mcap")
    mcap.write_bytes(mcap.read_bytes()[:5000])
    code = _run(broken, "--topics", EXAMPLE_TOPICS, "--map", map_dir, "-o", out)
    _assert_bad_input(capsys, code, out, str(broken))
    code = _run(tmp_path / "nothing", "--map", map_dir, "-o", out)
    _assert_bad_input(capsys, code, out, "no such input")
    code = _run(bag, "--topics", EXAMPLE_TOPICS, "--map", map_dir, "-o", out, "--start", "1,2")
    _assert_bad_input(capsys, code, out, "--start")
    code = _run(bag, "--topics", EXAMPLE_TOPICS, "--map", map_dir, "-o", out, "--methods", "x")
    _assert_bad_input(capsys, code, out, "--methods")


def test_a_dataset_folder_gives_what_localize_dataset_gives(tmp_path: Path) -> None:
    ds = rb.write_straight_dataset(tmp_path / "ds", duration_s=2.0, n_frames=5)
    methods = ("ours", "dead_reckoning")
    localize_dataset(ds, tmp_path / "a", select_methods(list(methods)), None)
    assert _run(ds, "--map", ds / "map", "-o", tmp_path / "b", "--no-signs",
                "--methods", ",".join(methods)) == 0
    for name in (*methods, "groundtruth"):
        a = (tmp_path / "a" / "estimates" / f"{name}.tum").read_bytes()
        assert a == (tmp_path / "b" / "estimates" / f"{name}.tum").read_bytes(), name


def test_bag_out_holds_every_estimate_and_is_not_overwritten_without_force(
    vehicle: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, map_dir = vehicle
    out, bag_out = tmp_path / "out", tmp_path / "estimates_bag"
    args = (bag, "--topics", EXAMPLE_TOPICS, "--map", map_dir, "--no-signs",
            "--methods", "dead_reckoning", "-o", out, "--bag-out", bag_out)
    assert _run(*args) == 0
    from rosbags.highlevel import AnyReader

    topic = f"{C.TOPIC_ESTIMATE_PREFIX}/dead_reckoning/pose"
    with AnyReader([bag_out]) as reader:
        stamps = [ns for conn, ns, _ in reader.messages() if conn.topic == topic]
    assert len(stamps) == round(DURATION_S * 100)
    assert stamps[0] == BASE_NS and math.isclose(stamps[-1] - stamps[0], 5.99e9)
    capsys.readouterr()
    again = (*args[:-4], "-o", tmp_path / "out2", "--bag-out", bag_out)
    _assert_bad_input(capsys, _run(*again), tmp_path / "out2", "exists; pass --force")
    inside = (*args[:-4], "-o", tmp_path / "out3", "--bag-out", tmp_path / "out3" / "bag")
    _assert_bad_input(capsys, _run(*inside), tmp_path / "out3", "is inside -o")


def test_start_overrides_the_recordings_own_start_pose(
    vehicle: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, map_dir = vehicle
    out = tmp_path / "out"
    assert _run(bag, "--topics", EXAMPLE_TOPICS, "--map", map_dir, "--no-signs",
                "--methods", "dead_reckoning", "--start", "3,4,90", "-o", out) == 0
    assert "start pose from --start" in capsys.readouterr().err
    first = (out / "estimates" / "dead_reckoning.tum").read_text().splitlines()[1].split()
    assert (float(first[1]), float(first[2])) == pytest.approx((3.0, 4.0), abs=0.05)
