"""Writing rosbag2 bags (MCAP or sqlite3 storage) that ``ros2 bag play`` restores.

What it is for: every bag this package writes -- the offline ``process``
output, the demo's recording, a converted motion clip -- goes through
:class:`BagWriter`, so they all carry what rosbag2 itself writes. The writer is
``rosbags.rosbag2.Writer`` (version 9 metadata, as Jazzy writes), with one
addition to its MCAP storage. What Jazzy's ``rosbag2_storage_mcap`` writes, and
what a file from here holds:

* header profile ``ros2``; schemas named ``pkg/msg/Type`` with encoding
  ``ros2msg`` (the ``.msg`` text and its dependencies, separated by ``====``
  lines and ``MSG: pkg/Type`` headers); channels with message encoding ``cdr``;
* channel metadata ``offered_qos_profiles`` (the YAML of the publisher's QoS,
  metadata version 9: ``history: keep_last``, ``reliability: reliable``, ...)
  and ``topic_type_hash`` (``RIHS01_...``): rosbags writes the first, the
  storage class below adds the second;
* a metadata record named ``rosbag2`` whose ``serialized_metadata`` is the
  YAML of the bag's metadata (what a bag directory has in ``metadata.yaml``),
  so a bare ``.mcap`` file plays and ``ros2 bag info`` reads it;
* messages with ``log_time`` = the receive time, sequence 0, in chunks, with
  message indexes, a statistics record and the summary offsets.

Nothing in the file depends on the wall clock: the same messages give the same
bytes.

A bag is written to a temporary directory next to its destination and moved in
place by :meth:`BagWriter.close`; an error or an interrupt removes the
temporary files (:meth:`BagWriter.abort`, also what leaving a ``with`` block on
an exception does), so a file with the destination's name is always complete.

    from muscle_ros.io.mcap_bag import write_joint_states
    write_joint_states("clip.mcap", stamps_ns, ["elbow_flexion"], positions)

    with BagWriter("out.mcap") as bag:          # or "out_dir" for a bag directory
        bag.add_topic("/joint_states", JOINT_STATE, QOS_SENSOR_DATA)
        bag.write("/joint_states", t_ns, bag.serialize(msg, JOINT_STATE))
"""
from __future__ import annotations

import os
import shutil
import tempfile
import threading
from io import BytesIO
from pathlib import Path

import numpy as np

__all__ = ["BagWriter", "write_joint_states", "joint_state_cdr", "typestore", "qos",
           "QOS_SENSOR_DATA", "QOS_RELIABLE", "QOS_LATCHED",
           "JOINT_STATE", "MARKER", "MARKER_ARRAY", "DIAGNOSTIC_ARRAY", "CLOCK"]

JOINT_STATE = "sensor_msgs/msg/JointState"
MARKER = "visualization_msgs/msg/Marker"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK = "rosgraph_msgs/msg/Clock"

_TYPESTORE = None


def typestore():
    """The ROS 2 Jazzy message types (rosbags' typestore, built once)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def qos(reliable: bool = True, transient_local: bool = False, depth: int = 10):
    """A ``rosbags.interfaces.Qos`` (keep last ``depth``; deadline, lifespan and
    lease unspecified, liveliness automatic) as ``offered_qos_profiles`` entry."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, int(depth),
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


class _Lazy:
    """A QoS built on first use (rosbags is imported only when a bag is written)."""

    def __init__(self, **kw):
        self.kw, self.value = kw, None

    def get(self):
        if self.value is None:
            self.value = qos(**self.kw)
        return self.value


#: rclpy's ``qos_profile_sensor_data`` (best effort, depth 5): the node's input.
QOS_SENSOR_DATA = _Lazy(reliable=False, depth=5)
#: Reliable, volatile, depth 10: markers and diagnostics.
QOS_RELIABLE = _Lazy(reliable=True, depth=10)
#: Reliable, transient local, depth 1: the latched MarkerArray (late subscribers).
QOS_LATCHED = _Lazy(reliable=True, transient_local=True, depth=1)


def _qos_value(q):
    return q.get() if isinstance(q, _Lazy) else q


def _storage_plugins():
    """rosbags' storage writers, the MCAP one with ``topic_type_hash`` added."""
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

    class Rosbag2McapWriter(McapWriter):
        """rosbags' MCAP storage, with the channel metadata rosbag2_storage_mcap
        writes (Jazzy): ``offered_qos_profiles`` and ``topic_type_hash``."""

        def add_connection(self, connection, offered_qos_profiles: str) -> None:
            metadata = BytesIO()
            for key, value in (("offered_qos_profiles", offered_qos_profiles),
                               ("topic_type_hash", connection.digest)):
                write_string(metadata, key)
                write_string(metadata, value)
            self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format,
                                         metadata.getvalue()))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    return {StoragePlugin.SQLITE3: Sqlite3Writer, StoragePlugin.MCAP: Rosbag2McapWriter}


class BagWriter:
    """A rosbag2 bag, written atomically.

    path : ``X.mcap`` -> one MCAP file (the rosbag2 metadata inside it); any
        other path -> a rosbag2 directory (``metadata.yaml`` and ``X.mcap`` or,
        with ``storage="sqlite3"``, ``X.db3``), as ``ros2 bag record`` writes.
    overwrite : replace an existing destination (default: refuse, FileExistsError).

    :meth:`add_topic` each topic, :meth:`write` CDR bytes (thread-safe),
    :meth:`close` to finish and move the bag in place (``abort`` discards it).
    ``count`` : topic -> messages written.
    """

    def __init__(self, path, storage: str = "mcap", overwrite: bool = False):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = Path(path)
        self.single_file = self.path.suffix == ".mcap"
        if storage not in ("mcap", "sqlite3"):
            raise ValueError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")
        if self.single_file and storage != "mcap":
            raise ValueError(f"{self.path}: a .mcap file has MCAP storage")
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists already (not overwritten)")
        parent = self.path.parent
        parent.mkdir(parents=True, exist_ok=True)
        stem = self.path.stem if self.single_file else self.path.name
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial",
                                          dir=parent))
        self._bag_dir = self._tmp / stem
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self._bag_dir, version=9, storage_plugin=plugin)
        self._writer.STORAGE_PLUGINS = _storage_plugins()
        self._lock = threading.Lock()
        self._connections = {}
        self.count = {}
        self._open = False
        try:
            self._writer.open()
            self._open = True
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise

    # -- topics and messages ------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, offered_qos=QOS_RELIABLE,
                  msgdef: str | None = None) -> None:
        """Declare ``topic`` of ``msgtype`` (``pkg/msg/Type``) offered with
        ``offered_qos`` (a ``rosbags.interfaces.Qos`` or one of the ``QOS_*``
        constants). ``msgdef``: the ros2msg schema text; default the typestore's."""
        ts = typestore()
        kw = {"typestore": ts} if msgdef is None else {"msgdef": msgdef,
                                                        "rihs01": ts.hash_rihs01(msgtype)}
        with self._lock:
            if topic in self._connections:
                raise ValueError(f"topic {topic} added twice")
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, offered_qos_profiles=[_qos_value(offered_qos)], **kw)
            self.count[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """One message: ``data`` the CDR bytes, ``t_ns`` its receive time (ns since
        the epoch, or bag time). Ignored after :meth:`close`/:meth:`abort`."""
        with self._lock:
            if not self._open:
                return
            self._writer.write(self._connections[topic], int(t_ns), data)
            self.count[topic] += 1

    @staticmethod
    def serialize(msg, msgtype: str) -> bytes:
        """CDR bytes of a rosbags message object (``typestore().types[msgtype](...)``)."""
        return bytes(typestore().serialize_cdr(msg, msgtype))

    # -- finishing ----------------------------------------------------------
    def close(self) -> Path:
        """Finish the bag and move it to ``path``; returns ``path``."""
        with self._lock:
            if not self._open:
                raise RuntimeError(f"{self.path}: the bag was already closed or aborted")
            self._open = False
            try:
                self._writer.close()
                if self.single_file:
                    os.replace(self._bag_dir / f"{self._bag_dir.name}.mcap", self.path)
                else:
                    if self.path.exists():
                        shutil.rmtree(self.path) if self.path.is_dir() else self.path.unlink()
                    os.replace(self._bag_dir, self.path)
            finally:
                shutil.rmtree(self._tmp, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Discard what was written; ``path`` is left as it was."""
        with self._lock:
            if self._open:
                self._open = False
                try:
                    self._writer.abort()
                except Exception:            # noqa: BLE001 - removing it anyway
                    pass
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


def joint_state_cdr(sec: int, nanosec: int, names, positions, frame_id: str = "") -> bytes:
    """CDR bytes of one ``sensor_msgs/JointState`` (positions only: velocity and
    effort empty, as a position-only driver sends)."""
    ts = typestore()
    T = ts.types
    msg = T[JOINT_STATE](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=int(sec), nanosec=int(nanosec)), frame_id=frame_id),
        name=list(names), position=np.asarray(positions, dtype=np.float64),
        velocity=np.zeros(0), effort=np.zeros(0))
    return bytes(ts.serialize_cdr(msg, JOINT_STATE))


def write_joint_states(path, stamps_ns, names, positions, topic: str = "/joint_states",
                       storage: str = "mcap", overwrite: bool = False) -> Path:
    """Write a JointState stream as a rosbag2 bag; returns ``path``.

    stamps_ns : (N,) int   header stamps and receive times, ns
    names : (J,) str       joint names, every message
    positions : (N, J)     rad or m; every value must be finite
    path, storage, overwrite : as :class:`BagWriter` (``.mcap``: one file).
    The topic is offered with the sensor-data QoS the node subscribes with.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    q = np.asarray(positions, dtype=np.float64)
    names = [str(n) for n in names]
    if q.ndim != 2 or q.shape != (len(stamps), len(names)):
        raise ValueError(f"positions must be ({len(stamps)}, {len(names)}), got {q.shape}")
    if not np.isfinite(q).all():
        raise ValueError("positions hold non-finite values")
    if len(stamps) and (stamps < 0).any():
        raise ValueError("stamps must be >= 0 ns")
    with BagWriter(path, storage=storage, overwrite=overwrite) as bag:
        bag.add_topic(topic, JOINT_STATE, QOS_SENSOR_DATA)
        for t, row in zip(stamps.tolist(), q):
            bag.write(topic, t, joint_state_cdr(t // 1_000_000_000, t % 1_000_000_000, names, row))
    return Path(path)
