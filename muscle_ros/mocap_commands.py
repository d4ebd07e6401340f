"""The ``muscle-ros`` subcommands for motion capture and robots: ``bvh2bag``,
``play-bvh`` and ``urdf``. :func:`add_commands` registers them on the CLI's
subparsers; the work is done in :mod:`.io.mocap`, :mod:`.ros.bvh_player` and
:mod:`.io.urdf_export`.
"""
from __future__ import annotations

import argparse
import sys

__all__ = ["add_commands"]


def _clip_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("clip", help="BVH clip")
    p.add_argument("--map", required=True,
                   help="joint map YAML (config/maps/arm_mixamo.yaml, arm_collar.yaml; format: "
                        "doc/motion_capture.md)")
    p.add_argument("--scene", default=None, help="scene YAML (default: the bundled arm scene)")


def cmd_bvh2bag(args) -> int:
    from .io.bvh import BvhError
    from .io.joint_map import JointMapError
    from .io.mocap import bvh_to_bag
    from .model.errors import SceneError
    try:
        mapped = bvh_to_bag(args.clip, args.map, args.out, args.scene, storage=args.storage,
                            topic=args.topic)
    except (BvhError, JointMapError, SceneError, OSError, ValueError) as exc:
        print(f"muscle-ros bvh2bag: {exc}", file=sys.stderr)
        return 1
    for w in mapped.warnings:
        print(f"muscle-ros bvh2bag: warning: {w}", file=sys.stderr)
    print(f"wrote {args.out}: {len(mapped.times)} JointState messages on {args.topic} "
          f"({', '.join(mapped.names)}), {mapped.times[-1]:.3f} s")
    return 0


def cmd_play_bvh(args) -> int:
    from .ros.bvh_player import play_bvh_main
    return play_bvh_main(args)


def cmd_urdf(args) -> int:
    from .io.urdf_export import scene_urdf
    from .model.errors import SceneError
    from .io.bundled import bundled_scene_path
    try:
        text = scene_urdf(args.scene or bundled_scene_path(), name=args.name)
    except (SceneError, OSError, ValueError) as exc:
        print(f"muscle-ros urdf: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(text)
    return 0


def add_commands(sub) -> None:
    """Add ``bvh2bag``, ``play-bvh`` and ``urdf`` to the ``muscle-ros`` subparsers."""
    from .io.mocap import JOINT_STATES_TOPIC, STORAGES
    p = sub.add_parser("bvh2bag", help="convert a BVH clip into a bag of joint states",
                       description="Map a BVH clip onto the scene's joints (the map names the "
                                   "BVH segments of each scene joint chain) and write one "
                                   "sensor_msgs/JointState per frame into a rosbag2 bag, which "
                                   "`ros2 bag play` or `muscle-ros replay` publishes.")
    _clip_args(p)
    p.add_argument("--out", required=True, help="the bag to write (a new folder)")
    p.add_argument("--storage", choices=STORAGES, default="mcap", help="bag storage (mcap)")
    p.add_argument("--topic", default=JOINT_STATES_TOPIC,
                   help=f"topic of the joint states ({JOINT_STATES_TOPIC})")
    p.set_defaults(func=cmd_bvh2bag)

    p = sub.add_parser("play-bvh", help="publish a BVH clip live as joint states",
                       description="Map a BVH clip onto the scene's joints and publish one "
                                   "sensor_msgs/JointState per frame on joint_states, in the "
                                   "clip's timing (times --rate).")
    _clip_args(p)
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (1.0)")
    p.add_argument("--loop", action="store_true", help="start again after the last frame")
    p.set_defaults(func=cmd_play_bvh)

    p = sub.add_parser("urdf", help="print the scene's skeleton as a URDF",
                       description="Write the scene's skeleton as a URDF document to stdout: "
                                   "a link per bone with a simple visual for the bone, the "
                                   "joints with their axes and limits, for "
                                   "robot_state_publisher and RViz's RobotModel.")
    p.add_argument("scene", nargs="?", default=None,
                   help="scene YAML file (default: the bundled arm scene)")
    p.add_argument("--name", default=None, help="robot name (default: the scene file's name)")
    p.set_defaults(func=cmd_urdf)
