"""Write rosbag2 bags (docs/ros2.md): the one place that opens a bag for writing.

:class:`BagWriter` wraps :class:`rosbags.rosbag2.Writer` with what every bag of ours needs:

* storage ``"mcap"`` (zstd chunk compression: rosbags' ``CompressionMode.STORAGE``, which
  compresses each ~1 MiB MCAP chunk; ``FILE`` would zstd the whole file, ``MESSAGE`` each
  payload) or ``"sqlite3"`` (uncompressed: rosbags' sqlite3 storage has no storage-side
  compression); distro ``"humble"`` (metadata version 8, typestore ``ROS2_HUMBLE``) or
  ``"jazzy"`` (9, ``ROS2_JAZZY``), as :mod:`localizer.io.ros2.conventions` lists them;
* atomic output: the bag is written into a temporary sibling folder and renamed onto ``path``
  only when everything was written; on any error (or Ctrl-C) the temporary folder is removed
  and an existing ``path`` is left as it was. An existing ``path`` is an error unless
  ``force``;
* QoS: every topic is offered reliable, volatile, keep-last 10 (a reliable publisher on
  playback serves reliable and best-effort subscribers alike); a ``latched`` topic
  (``/tf_static``) is reliable, transient-local, keep-last 1;
* messages are serialized as CDR with the distro's typestore; the bag's log time of a
  message is the stamp the caller passes (ours: the header stamp).

:func:`write_pose_estimates` writes localization results as
``geometry_msgs/msg/PoseWithCovarianceStamped`` (one topic per method).
"""

from __future__ import annotations

import heapq
import math
import os
import re
import shutil
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, Final

import numpy as np
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from localizer.errors import BagError
from localizer.evaluation.metrics import PlanarTrajectory
from localizer.io.ros2.conventions import (
    EPOCH_NS,
    MAP_FRAME,
    METADATA_VERSIONS,
    MSG_POSE_WITH_COVARIANCE,
    NS,
    STORAGE_PLUGINS,
    TOPIC_ESTIMATE_PREFIX,
)

_STORES: Final = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}
_PLUGINS: Final = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_INFINITE: Final = QosTime(0, 0)  # rmw's "unspecified": the default (infinite) duration

QOS_DEFAULT: Final = Qos(
    QosHistory.KEEP_LAST,
    10,
    QosReliability.RELIABLE,
    QosDurability.VOLATILE,
    _INFINITE,
    _INFINITE,
    QosLiveliness.AUTOMATIC,
    _INFINITE,
    False,
)
QOS_LATCHED: Final = Qos(
    QosHistory.KEEP_LAST,
    1,
    QosReliability.RELIABLE,
    QosDurability.TRANSIENT_LOCAL,
    _INFINITE,
    _INFINITE,
    QosLiveliness.AUTOMATIC,
    _INFINITE,
    False,
)

# ROS 2 names (design article "Topic and Service name mapping"): tokens of letters, digits
# and underscores, none starting with a digit, no "__"; here always absolute ("/a/b").
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_MAX_STAMP_NS: Final = (2**31 - 1) * NS  # builtin_interfaces/Time.sec is an int32


def check_storage(storage: str) -> StoragePlugin:
    """The rosbags plugin of ``storage`` (one of ``conventions.STORAGE_PLUGINS``)."""
    if storage not in STORAGE_PLUGINS:
        raise BagError(f"unknown storage {storage!r}; expected one of {', '.join(STORAGE_PLUGINS)}")
    return _PLUGINS[storage]


def check_distro(distro: str) -> int:
    """The rosbag2 metadata version of ``distro`` (a key of ``conventions.METADATA_VERSIONS``)."""
    if distro not in METADATA_VERSIONS:
        raise BagError(f"unknown distro {distro!r}; expected one of {', '.join(METADATA_VERSIONS)}")
    return METADATA_VERSIONS[distro]


def typestore_for(distro: str) -> Typestore:
    """The rosbags typestore of ``distro``'s standard messages."""
    check_distro(distro)
    return get_typestore(_STORES[distro])


def check_topic_name(topic: str) -> str:
    """``topic`` if it is a valid absolute ROS 2 topic name, else :class:`BagError`."""
    tokens = topic[1:].split("/") if topic.startswith("/") else []
    if not tokens or not all(_TOKEN.fullmatch(t) and "__" not in t for t in tokens):
        raise BagError(
            f"{topic!r} is not a valid ROS 2 topic name (absolute; tokens of letters, digits"
            " and single underscores, none starting with a digit)"
        )
    return topic


def estimate_topic(method: str) -> str:
    """The topic of a method's pose estimates, ``TOPIC_ESTIMATE_PREFIX/<method>/pose``."""
    if "/" in method:
        raise BagError(f"method name {method!r} contains '/'")
    try:
        return check_topic_name(f"{TOPIC_ESTIMATE_PREFIX}/{method}/pose")
    except BagError:
        raise BagError(
            f"method name {method!r} does not make a valid ROS 2 topic name (letters, digits"
            " and single underscores, not starting with a digit)"
        ) from None


def time_msg(typestore: Typestore, stamp_ns: int) -> Any:
    """``builtin_interfaces/msg/Time`` of an integer stamp [ns since the Unix epoch]."""
    stamp = int(stamp_ns)
    if not 0 <= stamp <= _MAX_STAMP_NS:
        raise BagError(f"stamp {stamp} ns is outside builtin_interfaces/Time's range")
    sec, nanosec = divmod(stamp, NS)
    return typestore.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def header_msg(typestore: Typestore, stamp_ns: int, frame_id: str) -> Any:
    """``std_msgs/msg/Header`` with the stamp [ns since the Unix epoch] and frame id."""
    return typestore.types["std_msgs/msg/Header"](
        stamp=time_msg(typestore, stamp_ns), frame_id=frame_id
    )


def yaw_quaternion(typestore: Typestore, yaw_rad: float) -> Any:
    """``geometry_msgs/msg/Quaternion`` of a rotation about z, as ``write_tum`` writes it
    (x = y = 0, z = sin(yaw/2), w = cos(yaw/2))."""
    h = 0.5 * float(yaw_rad)
    return typestore.types["geometry_msgs/msg/Quaternion"](
        x=0.0, y=0.0, z=math.sin(h), w=math.cos(h)
    )


class BagWriter:
    """A rosbag2 bag being written: ``with BagWriter(path, ...) as bag:`` add topics, write
    messages; the bag appears at ``path`` when the block ends without an error.

    Raises :class:`BagError` (before anything is written) for an unknown storage or distro
    and for an existing ``path`` without ``force``; :meth:`add_topic` and :meth:`write`
    raise it naming the topic for an invalid topic name, an unknown message type, a topic
    added twice or never added, and a message that does not serialize.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        storage: str = "mcap",
        distro: str = "humble",
        force: bool = False,
    ) -> None:
        self.path = Path(path)
        self.storage = storage
        self.distro = distro
        self.force = force
        self._plugin = check_storage(storage)
        self._version = check_distro(distro)
        if self.path.exists() and not force:
            raise BagError(f"{self.path} exists; pass --force to replace it")
        self.typestore = typestore_for(distro)
        self._tmp_parent = self.path.parent / f".{self.path.name}.tmp-{os.getpid()}"
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> BagWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(self._tmp_parent, ignore_errors=True)
        self._tmp_parent.mkdir()
        # The bag folder inside the temporary one has the final name: rosbags names the
        # storage file after its folder (OUT/OUT.mcap), and metadata.yaml records it.
        writer = Writer(
            self._tmp_parent / self.path.name, version=self._version, storage_plugin=self._plugin
        )
        if self._plugin is StoragePlugin.MCAP:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            writer.open()
        except BaseException:
            shutil.rmtree(self._tmp_parent, ignore_errors=True)
            raise
        self._writer = writer
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            if exc_type is not None:
                writer.abort()
                return
            writer.close()
            self._replace(self._tmp_parent / self.path.name)
        finally:
            shutil.rmtree(self._tmp_parent, ignore_errors=True)

    def _replace(self, done: Path) -> None:
        old = self.path.parent / f".{self.path.name}.old-{os.getpid()}"
        if self.path.exists():
            if not self.force:
                raise BagError(f"{self.path} appeared while the bag was written; not replaced")
            self.path.rename(old)
        done.rename(self.path)
        if old.is_dir():
            shutil.rmtree(old)
        elif old.exists():
            old.unlink()

    # ------------------------------------------------------------------ topics, messages
    def add_topic(self, topic: str, msgtype: str, *, latched: bool = False) -> None:
        """Register ``topic`` with its ROS 2 message type (``"pkg/msg/Name"``); ``latched``
        offers it transient-local with depth 1 (``/tf_static``)."""
        writer = self._open_writer()
        check_topic_name(topic)
        if topic in self._connections:
            raise BagError(f"{topic}: added twice")
        if msgtype not in self.typestore.types:
            raise BagError(f"{topic}: unknown message type {msgtype!r} in the {self.distro} store")
        qos = QOS_LATCHED if latched else QOS_DEFAULT
        self._connections[topic] = writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=[qos]
        )
        self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, message: Any) -> None:
        """Serialize ``message`` (a typestore message of the topic's type) and write it
        with log time ``stamp_ns`` [ns since the Unix epoch]."""
        writer = self._open_writer()
        conn = self._connections.get(topic)
        if conn is None:
            raise BagError(f"{topic}: not added to the bag")
        try:
            data = self.typestore.serialize_cdr(message, conn.msgtype)
        except Exception as err:  # rosbags raises plain errors on a wrong field
            raise BagError(
                f"{topic}: message {self.counts[topic]} does not serialize as {conn.msgtype}:"
                f" {err!r}"
            ) from None
        writer.write(conn, int(stamp_ns), data)
        self.counts[topic] += 1

    def _open_writer(self) -> Writer:
        if self._writer is None:
            raise BagError(f"{self.path}: the bag is not open (use it as a context manager)")
        return self._writer


def bag_size_bytes(path: str | Path) -> int:
    """Bytes of every file in a bag folder."""
    return sum(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())


def write_pose_estimates(
    path: str | Path,
    estimates: Mapping[str, PlanarTrajectory],
    *,
    storage: str = "mcap",
    distro: str = "humble",
    time_origin_ns: int = EPOCH_NS,
    force: bool = False,
) -> Path:
    """Write each method's planar estimate as ``geometry_msgs/msg/PoseWithCovarianceStamped``
    on ``TOPIC_ESTIMATE_PREFIX/<method>/pose`` in ``MAP_FRAME``; returns ``path``.

    Stamp = ``time_origin_ns + round(t_s * 1e9)`` [ns] (integer); position (x, y, 0); the
    yaw as a z-quaternion (as ``write_tum``). Our methods state a confidence, not a
    covariance, so the covariance is "unknown": ``covariance[0] = -1``, the rest 0.
    Messages go in stamp order across the topics (ties: the methods' order in
    ``estimates``). Raises :class:`BagError` for a method name that makes no valid topic
    name or estimate times that are not strictly increasing once rounded to ns; nothing is
    written then.
    """
    topics = {name: estimate_topic(name) for name in estimates}
    stamps: dict[str, np.ndarray] = {}
    for name, traj in estimates.items():
        st = int(time_origin_ns) + np.round(np.asarray(traj.t_s, dtype=float) * 1e9).astype(
            np.int64
        )
        bad = np.flatnonzero(np.diff(st) <= 0)
        if bad.size:
            raise BagError(
                f"{topics[name]}: estimate {int(bad[0]) + 1} has the stamp of the one before"
                " (times closer than 1 ns or not increasing)"
            )
        stamps[name] = st
    with BagWriter(path, storage=storage, distro=distro, force=force) as bag:
        ts = bag.typestore
        pose_cov = ts.types[MSG_POSE_WITH_COVARIANCE]
        pose_with_cov = ts.types["geometry_msgs/msg/PoseWithCovariance"]
        pose_t = ts.types["geometry_msgs/msg/Pose"]
        point_t = ts.types["geometry_msgs/msg/Point"]
        for name in estimates:
            bag.add_topic(topics[name], MSG_POSE_WITH_COVARIANCE)

        def stream(rank: int, name: str) -> Iterator[tuple[int, int, str, float, float, float]]:
            traj = estimates[name]
            for st, x, y, th in zip(
                stamps[name].tolist(),
                traj.x_m.tolist(),
                traj.y_m.tolist(),
                traj.theta_rad.tolist(),
                strict=True,
            ):
                yield st, rank, name, x, y, th

        merged = heapq.merge(
            *(stream(i, n) for i, n in enumerate(estimates)), key=lambda item: (item[0], item[1])
        )
        for st, _rank, name, x, y, th in merged:
            cov = np.zeros(36)
            cov[0] = -1.0
            msg = pose_cov(
                header=header_msg(ts, st, MAP_FRAME),
                pose=pose_with_cov(
                    pose=pose_t(
                        position=point_t(x=x, y=y, z=0.0), orientation=yaw_quaternion(ts, th)
                    ),
                    covariance=cov,
                ),
            )
            bag.write(topics[name], st, msg)
    return Path(path)
