"""Motion capture to joint states: a BVH clip through a joint map, into a bag.

    mapped = clip_joint_states("clip.bvh", "config/maps/arm_mixamo.yaml")
    bvh_to_bag("clip.bvh", "config/maps/arm_mixamo.yaml", "clip_bag")

:func:`clip_joint_states` reads the clip (:mod:`.bvh`), the map (:mod:`.joint_map`)
and the scene, and returns the scene joint angles of every frame;
:func:`write_joint_states` writes them as ``sensor_msgs/JointState`` messages into a
rosbag2 bag (a folder with ``metadata.yaml``; MCAP or sqlite3 storage), as
``ros2 bag record`` would. The bag is written into a temporary folder next to
``out`` and renamed when complete, so no half-written bag ever has the final name.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .bundled import bundled_scene_path
from .bvh import read_bvh
from .joint_map import MappedClip, load_joint_map, map_clip
from .scene_file import load_scene_file

__all__ = ["clip_joint_states", "write_joint_states", "bvh_to_bag", "JOINT_STATES_TOPIC",
           "STORAGES"]

JOINT_STATES_TOPIC = "/joint_states"
STORAGES = ("mcap", "sqlite3")
#: The QoS the bag says its joint states were offered with: what robot_state_publisher's
#: and joint_state_publisher's publishers offer (reliable, volatile, keep last 10).
_QOS = dict(history="KEEP_LAST", depth=10, reliability="RELIABLE", durability="VOLATILE")


def clip_joint_states(clip_path, map_path, scene_path=None) -> MappedClip:
    """The scene joint angles of every frame of a BVH clip (see :func:`.joint_map.map_clip`).
    ``scene_path``: the scene file (default the bundled arm scene). Raises
    :class:`.bvh.BvhError`, :class:`.joint_map.JointMapError` or
    :class:`~muscle_ros.model.errors.SceneError`."""
    clip = read_bvh(clip_path)
    jmap = load_joint_map(map_path)
    spec = load_scene_file(scene_path or bundled_scene_path())
    return map_clip(clip, jmap, spec)


def _stamp(ns: int) -> tuple[int, int]:
    return ns // 1_000_000_000, ns % 1_000_000_000


def write_joint_states(out, stamps_ns, names, positions, topic: str = JOINT_STATES_TOPIC,
                       storage: str = "mcap") -> Path:
    """Write one ``sensor_msgs/JointState`` per row into a new rosbag2 bag ``out``.

    stamps_ns : (F,) int, ns (header stamp and log time); names : (J,) str;
    positions : (F, J) float, rad or m, all finite. ``out`` must not exist. Returns
    the bag's path.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, \
        QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    out = Path(out)
    positions = np.asarray(positions, dtype=np.float64)
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    if positions.ndim != 2 or positions.shape != (len(stamps_ns), len(names)):
        raise ValueError(f"positions must be (frames, joints) = ({len(stamps_ns)}, "
                         f"{len(names)}), found {positions.shape}")
    if not np.isfinite(positions).all():
        raise ValueError("positions hold non-finite numbers; nothing written")
    if storage not in STORAGES:
        raise ValueError(f"unknown storage '{storage}' (expected one of {', '.join(STORAGES)})")
    if out.exists() or out.is_symlink():
        raise FileExistsError(f"{out} exists already; remove it or choose another name")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{parent}: no such folder for the bag")

    ts = get_typestore(Stores.ROS2_JAZZY)
    joint_state = ts.types["sensor_msgs/msg/JointState"]
    header = ts.types["std_msgs/msg/Header"]
    time = ts.types["builtin_interfaces/msg/Time"]
    zero = QosTime(0, 0)
    qos = Qos(QosHistory[_QOS["history"]], _QOS["depth"], QosReliability[_QOS["reliability"]],
              QosDurability[_QOS["durability"]], zero, zero, QosLiveliness.AUTOMATIC, zero,
              False)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=parent))
    try:
        staged = tmp / out.name            # the storage file is named after the bag folder
        names = [str(n) for n in names]
        empty = np.zeros(0)
        with Writer(staged, version=9, storage_plugin=plugin) as writer:
            conn = writer.add_connection(topic, joint_state.__msgtype__, typestore=ts,
                                         offered_qos_profiles=[qos])
            for ns, row in zip(stamps_ns.tolist(), positions):
                sec, nsec = _stamp(int(ns))
                msg = joint_state(header=header(stamp=time(sec=sec, nanosec=nsec), frame_id=""),
                                  name=names, position=row.copy(), velocity=empty,
                                  effort=empty)
                writer.write(conn, int(ns), ts.serialize_cdr(msg, joint_state.__msgtype__))
        os.rename(staged, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def bvh_to_bag(clip_path, map_path, out, scene_path=None, storage: str = "mcap",
               topic: str = JOINT_STATES_TOPIC, start: float = 0.0) -> MappedClip:
    """Convert a BVH clip into a bag of joint states (frame k stamped ``start + k *
    frame_time`` s). Returns what :func:`clip_joint_states` found (warnings included)."""
    mapped = clip_joint_states(clip_path, map_path, scene_path)
    stamps = np.round((start + mapped.times) * 1e9).astype(np.int64)
    write_joint_states(out, stamps, mapped.names, mapped.positions, topic, storage)
    return mapped


def read_joint_states(bag, topic: str = JOINT_STATES_TOPIC):
    """(stamps_ns (F,) int, names, positions (F, J)) of a bag's JointState messages (every
    message must name the same joints); for checking what :func:`write_joint_states` wrote."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    stamps, rows, names = [], [], None
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            raise ValueError(f"{bag}: no topic {topic} (topics: "
                             f"{sorted({c.topic for c in reader.connections})})")
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if names is None:
                names = list(msg.name)
            elif list(msg.name) != names:
                raise ValueError(f"{bag}: the joint names change between messages")
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            rows.append(np.asarray(msg.position, dtype=np.float64))
    return np.array(stamps, dtype=np.int64), names or [], np.array(rows).reshape(len(rows), -1)
