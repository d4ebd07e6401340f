"""``muscle-ros play-bvh``: a BVH clip, through a joint map, as a live JointState stream.

The angles come from :func:`muscle_ros.io.mocap.clip_joint_states` (all frames, before
the first message); this node only publishes them: one ``sensor_msgs/JointState`` per
clip frame on ``joint_states`` (reliable, depth 10, as joint_state_publisher offers;
the muscle node's best-effort subscription matches it), stamped with the node's
clock, every ``frame_time / rate`` s. With ``loop`` the clip starts again after its
last frame (the stamps keep increasing, so the muscle node sees no time jump).
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

__all__ = ["BvhPlayer", "play_bvh_main"]

DEPTH = 10


class BvhPlayer(Node):
    """Publishes the frames of a :class:`~muscle_ros.io.joint_map.MappedClip`.

    ``rate``: playback speed factor (1 = the clip's own timing); ``loop``: start again
    after the last frame; ``kwargs`` go to :class:`rclpy.node.Node`. ``done`` is True
    after the last frame of a clip played once; ``sent`` counts messages.
    """

    def __init__(self, mapped, frame_time: float, rate: float = 1.0, loop: bool = False,
                 node_name: str = "bvh_player", **kwargs):
        super().__init__(node_name, **kwargs)
        if not rate > 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.mapped, self.loop = mapped, loop
        self.sent, self.done, self._frame = 0, False, 0
        self._rows = [row.tolist() for row in mapped.positions]
        self._pub = self.create_publisher(JointState, "joint_states", DEPTH)
        self._timer = self.create_timer(frame_time / rate, self._tick)

    def _tick(self) -> None:
        if self.done:
            return
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(self.mapped.names)
        msg.position = self._rows[self._frame]
        self._pub.publish(msg)
        self.sent += 1
        self._frame += 1
        if self._frame == len(self._rows):
            if self.loop:
                self._frame = 0
            else:
                self.done = True
                self._timer.cancel()


def play_bvh_main(args) -> int:
    """Entry of ``muscle-ros play-bvh`` (``args``: clip, map, scene, rate, loop, ros_args)."""
    from ..io.bvh import BvhError, read_bvh
    from ..io.joint_map import JointMapError, load_joint_map, map_clip
    from ..io.scene_file import load_scene_file
    from ..io.bundled import bundled_scene_path
    from ..model.errors import SceneError
    try:
        clip = read_bvh(args.clip)
        mapped = map_clip(clip, load_joint_map(args.map),
                          load_scene_file(args.scene or bundled_scene_path()))
    except (BvhError, JointMapError, SceneError, OSError) as exc:
        print(f"muscle-ros play-bvh: {exc}", file=sys.stderr)
        return 1
    for w in mapped.warnings:
        print(f"muscle-ros play-bvh: warning: {w}", file=sys.stderr)
    rclpy.init(args=["play_bvh"] + list(getattr(args, "ros_args", [])))
    node = None
    try:
        node = BvhPlayer(mapped, clip.frame_time, args.rate, args.loop)
        print(f"publishing {clip.n_frames} frames of {args.clip} on "
              f"{node.resolve_topic_name('joint_states')} at {args.rate:g}x "
              f"({1.0 / clip.frame_time * args.rate:.1f} Hz){', looping' if args.loop else ''}; "
              "Ctrl-C stops", file=sys.stderr)
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                                # Ctrl-C: rclpy's handler shut the context down
    except ValueError as exc:
        print(f"muscle-ros play-bvh: {exc}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
