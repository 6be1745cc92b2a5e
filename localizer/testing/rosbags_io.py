"""Test support: write rosbag2 recordings with rosbags' Writer directly.

:func:`export_dataset_bag` writes a dataset folder the way docs/ros2.md's conventions say
(the topics, frames and stamps a reader of our bags relies on), so the reader's tests do
not depend on ``minesim export``; :class:`BagBuilder` writes any bag message by message
(e.g. one "recorded elsewhere", with other topic names and frames).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from localizer.io.ros2 import conventions as C  # noqa: N812
from localizer.pipeline.start import START_COVARIANCE

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
T = TYPESTORE.types


def stamp(ns: int) -> Any:
    return T["builtin_interfaces/msg/Time"](sec=ns // C.NS, nanosec=ns % C.NS)


def header(ns: int, frame: str) -> Any:
    return T["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame)


def vec3(x: float, y: float, z: float) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))


def quat(q: Any) -> Any:
    x, y, z, w = (float(v) for v in q)
    return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def pose(x: float, y: float, z: float, q: Any) -> Any:
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
        orientation=quat(q),
    )


def imu_msg(ns: int, frame: str, gyro: Any, accel: Any, q: Any = (0.0, 0.0, 0.0, 1.0),
            q_cov0: float = -1.0) -> Any:
    cov = np.zeros(9)
    cov[0] = q_cov0
    return T["sensor_msgs/msg/Imu"](
        header=header(ns, frame), orientation=quat(q), orientation_covariance=cov,
        angular_velocity=vec3(*gyro), angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vec3(*accel), linear_acceleration_covariance=np.zeros(9))


def odometry_msg(ns: int, frame: str, child: str, v: float, yaw_rate: float,
                 p: Any = None) -> Any:
    p = p if p is not None else pose(0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0))
    twist = T["geometry_msgs/msg/Twist"](linear=vec3(v, 0.0, 0.0),
                                         angular=vec3(0.0, 0.0, yaw_rate))
    return T["nav_msgs/msg/Odometry"](
        header=header(ns, frame), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def joint_msg(ns: int, name: str, position: float) -> Any:
    return T["sensor_msgs/msg/JointState"](
        header=header(ns, ""), name=[name], position=np.array([position], dtype=float),
        velocity=np.zeros(0), effort=np.zeros(0))


def compressed_msg(ns: int, frame: str, data: bytes) -> Any:
    return T["sensor_msgs/msg/CompressedImage"](
        header=header(ns, frame), format="jpeg", data=np.frombuffer(data, dtype=np.uint8))


def camera_info_msg(ns: int, frame: str, width: int, height: int, K: Any, D: Any) -> Any:
    K = np.asarray(K, dtype=float).reshape(9)
    P = np.zeros((3, 4))
    P[:, :3] = K.reshape(3, 3)
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                do_rectify=False)
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(ns, frame), height=height, width=width, distortion_model="plumb_bob",
        d=np.asarray(D, dtype=float), k=K, r=np.eye(3).reshape(9), p=P.reshape(12),
        binning_x=0, binning_y=0, roi=roi)


def tf_msg(ns: int, links: list[tuple[str, str, Any, Any]]) -> Any:
    """A TFMessage of (parent, child, translation xyz, quaternion xyzw) links."""
    return T["tf2_msgs/msg/TFMessage"](transforms=[
        T["geometry_msgs/msg/TransformStamped"](
            header=header(ns, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=vec3(*t), rotation=quat(q)))
        for parent, child, t, q in links])


def pose_cov_msg(ns: int, frame: str, p: Any, cov: Any) -> Any:
    return T["geometry_msgs/msg/PoseWithCovarianceStamped"](
        header=header(ns, frame),
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=p, covariance=np.asarray(cov, dtype=float).reshape(36)))


def pose_stamped_msg(ns: int, frame: str, p: Any) -> Any:
    return T["geometry_msgs/msg/PoseStamped"](header=header(ns, frame), pose=p)


class BagBuilder:
    """Collects (topic, type, log ns, message) and writes them, in the order added."""

    def __init__(self) -> None:
        self.items: list[tuple[str, str, int, Any]] = []

    def add(self, topic: str, msgtype: str, ns: int, msg: Any) -> None:
        self.items.append((topic, msgtype, ns, msg))

    def write(self, path: Path, storage: str = "mcap", version: int = 8) -> Path:
        """The bag at ``path`` (MCAP with zstd chunks, or sqlite3), rosbag2 ``version``."""
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=version, storage_plugin=plugin)
        if storage == "mcap":  # zstd chunks, as the bags we export
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with writer:
            conns: dict[str, Any] = {}
            for topic, msgtype, ns, msg in self.items:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
                writer.write(conns[topic], ns, TYPESTORE.serialize_cdr(msg, msgtype))
        return path


def _gt_ns(text: str) -> int:
    sec, _, frac = text.partition(".")
    return int(sec) * C.NS + int(frac.ljust(9, "0"))


def export_dataset_bag(dataset_dir: Path, path: Path, storage: str = "mcap") -> Path:
    """A dataset folder as a bag of our conventions (stamps EPOCH_NS + t, the topics and
    frames of ``conventions``); bag log time = header stamp. Test support only."""
    meta = yaml.safe_load((dataset_dir / "meta.yaml").read_text())
    b = BagBuilder()
    imu = [r.split(",") for r in (dataset_dir / "imu0/data.csv").read_text().splitlines()
           if r and not r.startswith("#")]
    odom = [r.split(",") for r in (dataset_dir / "odom0/data.csv").read_text().splitlines()
            if r and not r.startswith("#")]
    cams = [r.split(",") for r in (dataset_dir / "cam0/data.csv").read_text().splitlines()
            if r and not r.startswith("#")]
    gts = [r.split() for r in (dataset_dir / "groundtruth.tum").read_text().splitlines()
           if r and not r.startswith("#")]
    first = C.stamp_ns(min(int(imu[0][0]), int(odom[0][0])))
    cam = meta["camera"]
    Tbc = np.asarray(cam["T_body_cam"], dtype=float)
    b.add(C.TOPIC_TF_STATIC, "tf2_msgs/msg/TFMessage", first, tf_msg(first, [
        (C.BASE_FRAME, C.IMU_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        (C.BASE_FRAME, C.CAMERA_FRAME, Tbc[:3, 3], C.quaternion_from_rotation(Tbc[:3, :3]))]))
    g0 = gts[0]
    g0_ns = C.stamp_ns(_gt_ns(g0[0]) - 0)
    cov = np.zeros((6, 6))
    cov[0, 0], cov[1, 1], cov[5, 5] = np.diag(START_COVARIANCE)
    b.add(C.TOPIC_INITIAL_POSE, "geometry_msgs/msg/PoseWithCovarianceStamped", g0_ns,
          pose_cov_msg(g0_ns, C.MAP_FRAME, pose(*map(float, g0[1:4]), list(map(float, g0[4:]))),
                       cov))
    L = float(meta["vehicle"]["wheelbase_m"])
    events: list[tuple[int, int, Any]] = []
    for r in imu:
        events.append((int(r[0]), 0, ("imu", r)))
    for r in odom:
        events.append((int(r[0]), 1, ("odom", r)))
    for r in cams:
        events.append((int(r[0]), 2, ("cam", r)))
    for r in gts:
        events.append((_gt_ns(r[0]), 3, ("gt", r)))
    events.sort(key=lambda e: (e[0], e[1]))
    for t, _rank, (kind, r) in events:
        ns = C.stamp_ns(t)
        if kind == "imu":
            v = [float(x) for x in r[1:]]
            b.add(C.TOPIC_IMU, "sensor_msgs/msg/Imu", ns, imu_msg(ns, C.IMU_FRAME, v[:3], v[3:]))
        elif kind == "odom":
            v, s = float(r[1]), float(r[2])
            b.add(C.TOPIC_WHEEL_ODOM, "nav_msgs/msg/Odometry", ns,
                  odometry_msg(ns, C.ODOM_FRAME, C.BASE_FRAME, v, v * math.tan(s) / L))
            b.add(C.TOPIC_STEERING, "sensor_msgs/msg/JointState", ns,
                  joint_msg(ns, C.STEERING_JOINT, s))
        elif kind == "cam":
            data = (dataset_dir / "cam0/data" / r[1]).read_bytes()
            b.add(C.TOPIC_IMAGE_COMPRESSED, "sensor_msgs/msg/CompressedImage", ns,
                  compressed_msg(ns, C.CAMERA_FRAME, data))
            b.add(C.TOPIC_CAMERA_INFO, "sensor_msgs/msg/CameraInfo", ns, camera_info_msg(
                ns, C.CAMERA_FRAME, int(cam["width_px"]), int(cam["height_px"]), cam["K"],
                cam.get("distortion", [0.0] * 5)))
        else:
            p = pose(*map(float, r[1:4]), list(map(float, r[4:])))
            b.add(C.TOPIC_GT_POSE, "geometry_msgs/msg/PoseStamped", ns,
                  pose_stamped_msg(ns, C.MAP_FRAME, p))
    return b.write(path, storage)


# ---------------------------------------------------------------------- a straight scene
SCENE_SPEED_M_S = 2.0
SCENE_X0_M = 5.0
SCENE_WHEELBASE_M = 3.0


def straight_scene_map() -> Any:
    """The prior map of the straight scene: four plates along a 60 m roadway."""
    from localizer.testing.scenes import straight_roadway_map, wall_plate

    plates = [wall_plate(1, "K0+010", 12.0, "left"), wall_plate(2, "K0+016", 16.0, "right"),
              wall_plate(3, "K0+020", 20.0, "left"), wall_plate(4, "K0+024", 24.0, "right")]
    return straight_roadway_map(plates, length_m=60.0)


def write_prior_map(prior: Any, folder: Path) -> Path:
    """A PriorMap as the folder load_prior_map reads (landmarks, boundary, dictionary)."""
    import json

    folder.mkdir(parents=True)
    (folder / "dictionary.txt").write_text("\n".join(prior.dictionary) + "\n")
    landmarks = [{"id": lm.id, "label": lm.label, "kind": lm.kind,
                  "position_m": [float(v) for v in lm.position_m],
                  "normal": [float(v) for v in lm.normal], "mounting_height_m":
                  lm.mounting_height_m, "width_m": lm.width_m, "height_m": lm.height_m}
                 for lm in prior.landmarks]
    (folder / "landmarks.json").write_text(json.dumps({"format_version": 1,
                                                       "landmarks": landmarks}))
    b = prior.boundary
    features = [{"type": "Feature", "properties": {"role": role},
                 "geometry": {"type": "LineString", "coordinates": xy.tolist()}}
                for role, xy in (("left_wall", b.left_xy_m), ("right_wall", b.right_xy_m))]
    (folder / "boundary.geojson").write_text(json.dumps({"type": "FeatureCollection",
                                                         "features": features}))
    return folder


def straight_scene_frames(n_frames: int, rate_hz: float = 10.0) -> list[tuple[int, bytes]]:
    """(t_ns, JPEG) camera frames of the straight scene's plates as the vehicle passes."""
    from localizer.io.images import encode_jpeg
    from localizer.perception.matching import PlanarPose
    from localizer.testing.scenes import BLACK, YELLOW, frame_with, in_image, project

    prior = straight_scene_map()
    out = []
    for k in range(n_frames):
        t_ns = round(k * C.NS / rate_hz)
        body = PlanarPose(SCENE_X0_M + SCENE_SPEED_M_S * t_ns / C.NS, 0.0, 0.0)
        plates = []
        for lm in prior.landmarks:
            uv = project(lm, body)
            if in_image(uv):
                plates.append((lm.label, YELLOW, BLACK, lm.width_m, uv))
        out.append((t_ns, encode_jpeg(frame_with(plates, seed=k))))
    return out


def write_straight_dataset(folder: Path, duration_s: float = 3.0, n_frames: int = 5) -> Path:
    """A dataset folder (docs/datasets.md) of the straight scene: 100 Hz IMU, odometry and
    ground truth (noise-free, constant speed, heading 0), ``n_frames`` camera frames."""
    from localizer.testing.scenes import T_BODY_CAM, K

    (folder / "imu0").mkdir(parents=True)
    (folder / "odom0").mkdir()
    (folder / "cam0" / "data").mkdir(parents=True)
    write_prior_map(straight_scene_map(), folder / "map")
    n = round(duration_s * 100)
    imu, odom, gt = ["#timestamp [ns],gx,gy,gz,ax,ay,az"], ["#timestamp [ns],v,steer"], []
    for i in range(n):
        t_ns = i * 10_000_000
        imu.append(f"{t_ns},{1e-4 * (i % 7)!r},{-2e-5 * (i % 3)!r},{3e-4 * (i % 5)!r},"
                   f"{0.01 * (i % 4)!r},0.0,9.81")
        odom.append(f"{t_ns},{SCENE_SPEED_M_S!r},{0.001 * ((i % 5) - 2)!r}")
        x = SCENE_X0_M + SCENE_SPEED_M_S * t_ns / C.NS
        gt.append(f"{t_ns // C.NS}.{t_ns % C.NS:09d} {x!r} 0.0 0.0 0.0 0.0 0.0 1.0")
    (folder / "imu0" / "data.csv").write_text("\n".join(imu) + "\n")
    (folder / "odom0" / "data.csv").write_text("\n".join(odom) + "\n")
    (folder / "groundtruth.tum").write_text("# t x y z qx qy qz qw\n" + "\n".join(gt) + "\n")
    cams = ["#timestamp [ns],filename"]
    for t_ns, jpeg in straight_scene_frames(n_frames):
        (folder / "cam0" / "data" / f"{t_ns}.jpg").write_bytes(jpeg)
        cams.append(f"{t_ns},{t_ns}.jpg")
    (folder / "cam0" / "data.csv").write_text("\n".join(cams) + "\n")
    meta = {
        "format_version": 1, "scenario": "straight", "seed": 0, "complete": True,
        "vehicle": {"wheelbase_m": SCENE_WHEELBASE_M},
        "imu": {"rate_hz": 100.0, "gyro_noise_density_rad_s_rthz": 1e-4,
                "accel_noise_density_m_s2_rthz": 1e-3},
        "odometry": {"rate_hz": 100.0, "speed_noise_m_s": 0.01},
        "camera": {"width_px": 640, "height_px": 480, "rate_hz": 10.0, "K": K.tolist(),
                   "distortion": [0.0] * 5, "T_body_cam": T_BODY_CAM.tolist()},
    }
    (folder / "meta.yaml").write_text(yaml.safe_dump(meta))
    return folder
