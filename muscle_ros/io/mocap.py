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

from pathlib import Path

import numpy as np

from .bundled import bundled_scene_path
from .bvh import read_bvh
from .joint_map import MappedClip, load_joint_map, map_clip
from .scene_file import load_scene_file

__all__ = ["clip_joint_states", "write_joint_states", "bvh_to_bag", "JOINT_STATES_TOPIC",
           "STORAGES"]

JOINT_STATES_TOPIC = "/joint_states"
#: Stamp (s) of a converted clip's first frame: any time after zero, which subscribers
#: (robot_state_publisher, this package's node) read as "no stamp".
DEFAULT_START_SEC = 1.0
STORAGES = ("mcap", "sqlite3")


def clip_joint_states(clip_path, map_path, scene_path=None) -> MappedClip:
    """The scene joint angles of every frame of a BVH clip (see :func:`.joint_map.map_clip`).
    ``scene_path``: the scene file (default the bundled arm scene). Raises
    :class:`.bvh.BvhError`, :class:`.joint_map.JointMapError` or
    :class:`~muscle_ros.model.errors.SceneError`."""
    clip = read_bvh(clip_path)
    jmap = load_joint_map(map_path)
    spec = load_scene_file(scene_path or bundled_scene_path())
    return map_clip(clip, jmap, spec)


def write_joint_states(out, stamps_ns, names, positions, topic: str = JOINT_STATES_TOPIC,
                       storage: str = "mcap") -> Path:
    """Write one ``sensor_msgs/JointState`` per row into a new rosbag2 bag ``out``, with
    the package's one bag writer (:func:`.mcap_bag.write_joint_states`: staged under a
    temporary name and renamed, rosbag2's metadata record and offered QoS).

    stamps_ns : (F,) int, ns (header stamp and log time); names : (J,) str;
    positions : (F, J) float, rad or m, all finite. ``out`` must not exist (a path
    ending in ``.mcap`` is one file, any other a rosbag2 folder). Returns the bag's path.
    """
    from .mcap_bag import write_joint_states as write_bag
    if storage not in STORAGES:
        raise ValueError(f"unknown storage '{storage}' (expected one of {', '.join(STORAGES)})")
    positions = np.asarray(positions, dtype=np.float64)
    if positions.size and not np.isfinite(positions).all():
        raise ValueError("positions hold non-finite numbers; nothing written")
    return write_bag(out, stamps_ns, names, positions, topic=topic, storage=storage)


def bvh_to_bag(clip_path, map_path, out, scene_path=None, storage: str = "mcap",
               topic: str = JOINT_STATES_TOPIC, start: float = DEFAULT_START_SEC
               ) -> MappedClip:
    """Convert a BVH clip into a bag of joint states (frame k stamped ``start + k *
    frame_time`` s; ``start`` > 0, since a zero stamp means "not stamped" to a
    JointState subscriber, which would then take its own clock for the first frame).
    Returns what :func:`clip_joint_states` found (warnings included)."""
    if not (start > 0.0 and np.isfinite(start)):
        raise ValueError(f"the first frame's stamp must be a positive time, got {start} s")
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
