"""The muscle node's skeleton from the ``robot_description`` topic.

With the node parameter ``use_robot_description`` (read-only, default false) the node
subscribes to ``robot_description`` (std_msgs/String, reliable, transient local, depth
1: what robot_state_publisher publishes, so a description published before the node
started still arrives). Each new description replaces the scene's skeleton and the
scene is compiled again, keeping the joint positions; the muscles stay bound to the
links of the same names. ``frame_id`` then defaults to the URDF's root link (when the
scene's own frame was its skeleton's root: a URDF scene without ``frame_id``). An
unusable description (bad XML or URDF, a link the muscles or fields need missing) is
refused with a warning naming the reason, and the node keeps the scene it has.

The node holds a :class:`RobotDescription` (``attach``) and builds its scenes through
:meth:`RobotDescription.load_scene`, which is the node's ``load_scene`` with the
latest description's skeleton.
"""
from __future__ import annotations

from dataclasses import replace

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ..io.urdf import UrdfError, skeleton_from_urdf
from ..model import SceneError
from ..model.spec import SceneSpec, SkeletonSpec
from .scene_loading import load_scene

__all__ = ["RobotDescription", "attach", "with_skeleton", "PARAMETER", "TOPIC"]

PARAMETER = "use_robot_description"
TOPIC = "robot_description"
SOURCE = "robot_description"


def _root(skeleton: SkeletonSpec) -> str:
    children = {j.child for j in skeleton.joints}
    return next(b for b in skeleton.bones if b not in children)


def with_skeleton(spec: SceneSpec, skeleton: SkeletonSpec) -> SceneSpec:
    """``spec`` with ``skeleton`` instead of its own.

    The scene's rest values are kept for the joints the new skeleton has; ``frame_id``
    follows the new root link when it was the old root link. Raises ValueError naming
    the bones the muscles or fields use and the skeleton does not have.
    """
    bones = set(skeleton.bones)
    missing = {}
    for m in spec.muscles:
        for node in m.nodes:
            for b in node.bones:
                if b not in bones:
                    missing.setdefault(b, set()).add(f"muscle '{m.name}'")
    for f in spec.fields:
        if f.bone not in bones:
            missing.setdefault(f.bone, set()).add(f"field '{f.name}'")
    if missing:
        items = "; ".join(f"'{b}' (used by {', '.join(sorted(u))})"
                          for b, u in sorted(missing.items()))
        raise ValueError(f"the description has no link {items}; its links: "
                         f"{', '.join(skeleton.bones)}")
    names = {j.name for j in skeleton.joints}
    rest = {k: v for k, v in spec.skeleton.rest.items() if k in names}
    new = SkeletonSpec(list(skeleton.bones), list(skeleton.joints), rest, skeleton.source)
    frame = spec.frame_id
    if frame == _root(spec.skeleton):
        frame = _root(new)
    return replace(spec, skeleton=new, frame_id=frame)


class RobotDescription:
    """The ``robot_description`` input of a muscle node (see the module text).

    skeleton : the latest accepted description's skeleton, None before one arrived.
    accepted, refused : counts; last_problem : why the last refused one was refused.
    """

    def __init__(self, node):
        self.node = node
        self.skeleton: SkeletonSpec | None = None
        self.text: str | None = None
        self.accepted = self.refused = 0
        self.last_problem = ""
        self.enabled = bool(node.declare_parameter(PARAMETER, False, ParameterDescriptor(
            description="Take the skeleton from the robot_description topic (URDF, transient "
                        "local) and re-compile the scene when it changes; the muscles bind to "
                        "links of the same names.", read_only=True)).value)
        self.subscription = None
        if self.enabled:
            qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             history=HistoryPolicy.KEEP_LAST)
            self.subscription = node.create_subscription(String, TOPIC, self._on_description,
                                                         qos)
            node.get_logger().info(f"taking the skeleton from "
                                   f"{self.subscription.topic_name} when it is published")

    def load_scene(self, scene_file: str = "", scene_yaml: str = "", muscles=None,
                   lod: float = 1.0):
        """The node's ``load_scene`` with the latest description's skeleton."""
        if self.skeleton is None:
            return load_scene(scene_file, scene_yaml, muscles, lod)
        skeleton = self.skeleton
        scene, label = load_scene(scene_file, scene_yaml, muscles, lod,
                                  adapt=lambda spec: with_skeleton(spec, skeleton))
        return scene, f"{label} + {SOURCE}"

    def _refuse(self, reason: str) -> None:
        self.refused += 1
        self.last_problem = reason
        self.node.get_logger().warning(f"{TOPIC} refused, keeping the current scene: {reason}")

    def _on_description(self, msg: String) -> None:
        text = msg.data
        if text == self.text:
            return                          # republished unchanged: nothing to compile
        try:
            skeleton = skeleton_from_urdf(text, source=TOPIC)
        except UrdfError as exc:
            self._refuse(str(exc))
            return
        node = self.node
        with node._lock:
            previous, self.skeleton = self.skeleton, skeleton
            try:
                new = node._build(node._cfg)
            except (SceneError, ValueError, KeyError, OSError) as exc:
                self.skeleton = previous
                self._refuse(str(exc).replace("\n", "; "))
                return
            node._install(new)
            self.text = text
            self.accepted += 1
        node.get_logger().info(f"skeleton from {TOPIC}: {len(skeleton.bones)} links, "
                               f"{len(skeleton.joints)} joints; scene re-compiled, frame "
                               f"'{node.frame_id}'")


def attach(node) -> RobotDescription:
    """Declare the parameter on ``node`` and subscribe when it is set."""
    return RobotDescription(node)
