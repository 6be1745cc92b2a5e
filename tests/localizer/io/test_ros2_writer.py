"""localizer.io.ros2.writer: bags appear atomically, estimates round-trip, names are checked."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability

from localizer.errors import BagError, DatasetError
from localizer.evaluation.metrics import PlanarTrajectory
from localizer.io.ros2 import conventions as conv
from localizer.io.ros2.writer import (
    BagWriter,
    check_topic_name,
    estimate_topic,
    header_msg,
    write_pose_estimates,
)


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _traj(n: int, t0: float = 0.0, dt: float = 0.01) -> PlanarTrajectory:
    t = t0 + dt * np.arange(n)
    return PlanarTrajectory(t, np.cos(t), np.sin(t), np.linspace(-3.0, 3.0, n))


def test_bag_error_is_a_dataset_error() -> None:
    assert issubclass(BagError, DatasetError)


def test_pose_estimates_round_trip(tmp_path: Path) -> None:
    ests = {"ours": _traj(50), "ekf_fixes": _traj(30, t0=0.005, dt=0.02)}
    out = write_pose_estimates(tmp_path / "est", ests)
    assert out == tmp_path / "est" and _listing(out) == ["est.mcap", "metadata.yaml"]
    got: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([out]) as reader:
        assert {c.msgtype for c in reader.connections} == {
            "geometry_msgs/msg/PoseWithCovarianceStamped"
        }
        for conn, log_ns, raw in reader.messages():
            got.setdefault(conn.topic, []).append((log_ns, reader.deserialize(raw, conn.msgtype)))
    log_times = [t for items in got.values() for t, _ in items]
    assert sorted(got) == ["/localizer/ekf_fixes/pose", "/localizer/ours/pose"]
    for name, traj in ests.items():
        items = got[f"{conv.TOPIC_ESTIMATE_PREFIX}/{name}/pose"]
        stamps = [m.header.stamp.sec * conv.NS + m.header.stamp.nanosec for _, m in items]
        want = [conv.EPOCH_NS + round(t * 1e9) for t in traj.t_s.tolist()]
        assert stamps == want == [t for t, _ in items]
        poses = [m.pose.pose for _, m in items]
        np.testing.assert_array_equal([p.position.x for p in poses], traj.x_m)
        np.testing.assert_array_equal([p.position.y for p in poses], traj.y_m)
        yaw = [2.0 * math.atan2(p.orientation.z, p.orientation.w) for p in poses]
        np.testing.assert_allclose(yaw, traj.theta_rad, rtol=0, atol=1e-12)
        assert all(p.orientation.x == p.orientation.y == p.position.z == 0.0 for p in poses)
        cov = np.zeros(36)
        cov[0] = -1.0  # "unknown"
        for _, m in items:
            assert m.header.frame_id == conv.MAP_FRAME
            np.testing.assert_array_equal(m.pose.covariance, cov)
    with AnyReader([out]) as reader:
        assert [t for _, t, _ in reader.messages()] == sorted(log_times)  # stamp order


def test_pose_estimates_take_a_time_origin(tmp_path: Path) -> None:
    out = write_pose_estimates(tmp_path / "e", {"ours": _traj(3)}, time_origin_ns=5 * conv.NS)
    with AnyReader([out]) as reader:
        assert [t for _, t, _ in reader.messages()] == [5 * conv.NS + k * 10_000_000 for k in
                                                        range(3)]  # fmt: skip


@pytest.mark.parametrize("name", ["", "2d", "a/b", "a__b", "has space", "ünï", "a-b"])
def test_a_method_name_that_makes_no_topic_name_is_refused(tmp_path: Path, name: str) -> None:
    with pytest.raises(BagError, match="method name"):
        write_pose_estimates(tmp_path / "e", {"ours": _traj(3), name: _traj(3)})
    assert _listing(tmp_path) == []


def test_topic_names() -> None:
    for ok in ("/imu/data", "/a_b/c1", conv.TOPIC_IMAGE_COMPRESSED, estimate_topic("ekf_fixes")):
        assert check_topic_name(ok) == ok
    for bad in ("imu", "/", "/a//b", "/a/", "/1a", "/a__b", "/a b"):
        with pytest.raises(BagError):
            check_topic_name(bad)


def test_stamps_that_collide_at_ns_resolution_are_refused(tmp_path: Path) -> None:
    t = np.array([0.0, 1e-10, 1.0])
    traj = PlanarTrajectory(t, np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(BagError, match="estimate 1"):
        write_pose_estimates(tmp_path / "e", {"ours": traj})
    assert _listing(tmp_path) == []


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"storage": "bag"}, "unknown storage 'bag'"), ({"distro": "rolling"}, "unknown distro")],
)
def test_unknown_storage_or_distro(tmp_path: Path, kwargs: dict[str, str], match: str) -> None:
    with pytest.raises(BagError, match=match):
        BagWriter(tmp_path / "b", **kwargs)
    assert _listing(tmp_path) == []


def test_an_error_while_writing_leaves_no_bag_and_no_temp(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / "b")
    with pytest.raises(RuntimeError), bag:
        bag.add_topic("/x", "geometry_msgs/msg/PoseStamped")
        assert _listing(tmp_path) == [f".b.tmp-{os.getpid()}"]  # not yet at b
        raise RuntimeError("mid-way")
    assert _listing(tmp_path) == []


def test_an_existing_bag_is_kept_without_force_and_replaced_with_it(tmp_path: Path) -> None:
    write_pose_estimates(tmp_path / "b", {"ours": _traj(3)})
    before = (tmp_path / "b" / "b.mcap").read_bytes()
    with pytest.raises(BagError, match="exists; pass --force"):
        write_pose_estimates(tmp_path / "b", {"ours": _traj(5)})
    assert (tmp_path / "b" / "b.mcap").read_bytes() == before
    write_pose_estimates(tmp_path / "b", {"ours": _traj(5)}, force=True)
    assert (tmp_path / "b" / "b.mcap").read_bytes() != before
    assert _listing(tmp_path) == ["b"]


def test_a_failed_replace_keeps_the_old_bag(tmp_path: Path) -> None:
    write_pose_estimates(tmp_path / "b", {"ours": _traj(3)})
    before = (tmp_path / "b" / "b.mcap").read_bytes()
    bag = BagWriter(tmp_path / "b", force=True)
    with pytest.raises(BagError, match="not added"), bag:
        bag.write("/never_added", conv.EPOCH_NS, None)
    assert (tmp_path / "b" / "b.mcap").read_bytes() == before
    assert _listing(tmp_path) == ["b"]


def test_topics_messages_and_qos(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b", storage="sqlite3", distro="jazzy") as bag:
        bag.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        bag.add_topic("/p", "geometry_msgs/msg/PoseStamped")
        with pytest.raises(BagError, match="/p: added twice"):
            bag.add_topic("/p", "geometry_msgs/msg/PoseStamped")
        with pytest.raises(BagError, match="unknown message type"):
            bag.add_topic("/q", "geometry_msgs/msg/NoSuchThing")
        with pytest.raises(BagError, match="/p: message 0 does not serialize"):
            bag.write("/p", conv.EPOCH_NS, "not a message")
        ts = bag.typestore
        pose = ts.types["geometry_msgs/msg/PoseStamped"](
            header=header_msg(ts, conv.EPOCH_NS + 1_500_000_001, "map"),
            pose=ts.types["geometry_msgs/msg/Pose"](
                position=ts.types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0),
                orientation=ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )
        bag.write("/p", conv.EPOCH_NS + 1_500_000_001, pose)
        bag.write("/tf_static", conv.EPOCH_NS, ts.types["tf2_msgs/msg/TFMessage"](transforms=[]))
        assert bag.counts == {"/tf_static": 1, "/p": 1}
    with AnyReader([tmp_path / "b"]) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
        (msg,) = [reader.deserialize(r, c.msgtype) for c, _, r in reader.messages()
                  if c.topic == "/p"]  # fmt: skip
    assert qos["/tf_static"].durability == QosDurability.TRANSIENT_LOCAL
    assert qos["/tf_static"].depth == 1
    assert qos["/p"].durability == QosDurability.VOLATILE
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_001, 500_000_001)
    assert msg.pose.position.z == 3.0


def test_header_stamps_outside_the_time_range_are_refused(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b") as bag:
        with pytest.raises(BagError, match="outside"):
            header_msg(bag.typestore, -1, "map")
        with pytest.raises(BagError, match="outside"):
            header_msg(bag.typestore, 2**31 * conv.NS, "map")
