"""A scene's skeleton as a URDF document, for robot_state_publisher and RViz.

``muscle-ros urdf SCENE > arm.urdf`` writes :func:`scene_urdf`: one ``<link>`` per
bone, each with a simple visual of the bone (a cylinder from the bone's origin to
each child joint, a small sphere on a bone without children), and one ``<joint>``
per scene joint with its origin, axis, limits and mimic. Numbers are written with
17 significant digits, so :func:`muscle_ros.io.urdf.skeleton_from_urdf` reads back
the same kinematics (forward kinematics equal to rounding, about 1e-16).

When the scene's ``frame_id`` is not the root bone's name, a link of that name is
added as the root, joined to the root bone by a fixed joint at the identity: the
muscle markers are in ``frame_id`` and the root bone's frame is that frame, so TF
then joins the two and RViz's RobotModel draws the bones under the muscles.

What URDF needs and a scene does not have is filled in and marked in a comment:
``effort`` and ``velocity`` of ``<limit>`` (nominal, the scene has no joint
dynamics); a revolute joint without limits becomes ``continuous``; an open limit of
a prismatic joint becomes +-1000 m. URDF has no rest posture: the scene's ``rest``
values are listed in a comment.
"""
from __future__ import annotations

import math
import os
from xml.sax.saxutils import quoteattr

import numpy as np

from ..model.spec import SceneSpec, SkeletonSpec
from .scene_file import load_scene_file

__all__ = ["scene_urdf", "skeleton_urdf", "BONE_RADIUS", "END_RADIUS"]

#: Radius (m) of the cylinder drawn for a bone, and of the sphere of a bone without children.
BONE_RADIUS = 0.008
END_RADIUS = 0.012
#: Nominal <limit effort velocity> (N or N m, m/s or rad/s): URDF requires them.
NOMINAL_EFFORT, NOMINAL_VELOCITY = 100.0, 10.0
#: Stand-in for an open prismatic limit (m); the URDF reader's largest coordinate.
OPEN_LIMIT = 1000.0
_SHORTEST_BONE = 1e-6


def _num(x: float) -> str:
    """A float with 17 significant digits (round-trips exactly), no '-0'."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float))


def _bone_visuals(bone: str, child_offsets) -> list[str]:
    """<visual> elements for a bone: a cylinder to each child joint's origin."""
    out = []
    for i, d in enumerate(child_offsets):
        d = np.asarray(d, dtype=float)
        length = float(np.linalg.norm(d))
        if length < _SHORTEST_BONE:
            continue
        # URDF cylinders lie along their z axis: rpy turning z onto d
        pitch = math.atan2(math.hypot(d[0], d[1]), d[2])
        yaw = math.atan2(d[1], d[0])
        out.append(
            f'    <visual name={quoteattr(f"{bone}_bone_{i}")}>\n'
            f'      <origin xyz="{_vec(d / 2)}" rpy="0 {_num(pitch)} {_num(yaw)}"/>\n'
            f'      <geometry><cylinder radius="{_num(BONE_RADIUS)}" '
            f'length="{_num(length)}"/></geometry>\n'
            f'      <material name="bone"/>\n'
            f'    </visual>')
    if not child_offsets:                 # an end bone (the hand): a small sphere
        out.append(f'    <visual name={quoteattr(f"{bone}_end")}>\n'
                   f'      <geometry><sphere radius="{_num(END_RADIUS)}"/></geometry>\n'
                   f'      <material name="bone"/>\n'
                   f'    </visual>')
    return out


def skeleton_urdf(skeleton: SkeletonSpec, name: str, frame_id: str | None = None) -> str:
    """URDF text of ``skeleton`` (see the module text); ``frame_id``: the scene frame,
    added as the root link when it is not the root bone."""
    children: dict = {}
    for j in skeleton.joints:
        children.setdefault(j.parent, []).append(j)
    child_of = {j.child for j in skeleton.joints}
    root = next(b for b in skeleton.bones if b not in child_of)
    lines = ['<?xml version="1.0"?>',
             f"<!-- The skeleton of the muscle scene '{name}', written by `muscle-ros urdf`.",
             "     Links are the scene's bones, joints its joints (origin, axis, limits as in",
             "     the scene); <limit effort velocity> are nominal: the scene has no joint",
             "     dynamics. -->"]
    if skeleton.rest:
        rest = ", ".join(f"{k}={_num(v)}" for k, v in skeleton.rest.items())
        lines.append(f"<!-- the scene's rest posture (URDF has none): {rest} -->")
    lines.append(f"<robot name={quoteattr(name)}>")
    lines.append('  <material name="bone"><color rgba="0.93 0.9 0.82 1"/></material>')
    if frame_id and frame_id != root and frame_id not in skeleton.bones:
        lines.append(f"  <link name={quoteattr(frame_id)}/>")
    for bone in skeleton.bones:
        offsets = [j.xyz for j in children.get(bone, [])]
        visuals = _bone_visuals(bone, offsets)
        if visuals:
            lines.append(f"  <link name={quoteattr(bone)}>")
            lines.extend(visuals)
            lines.append("  </link>")
        else:
            lines.append(f"  <link name={quoteattr(bone)}/>")
    if frame_id and frame_id != root and frame_id not in skeleton.bones:
        lines += [f"  <!-- the scene frame '{frame_id}' is the root bone's frame -->",
                  f"  <joint name={quoteattr(f'{frame_id}_to_{root}')} type=\"fixed\">",
                  f"    <parent link={quoteattr(frame_id)}/>",
                  f"    <child link={quoteattr(root)}/>",
                  "  </joint>"]
    for j in skeleton.joints:
        jtype = j.type
        lower, upper = float(j.lower), float(j.upper)
        note = ""
        if jtype == "revolute" and not (math.isfinite(lower) or math.isfinite(upper)):
            jtype, note = "continuous", "revolute without limits in the scene"
        lines.append(f"  <joint name={quoteattr(j.name)} type=\"{jtype}\">"
                     + (f"  <!-- {note} -->" if note else ""))
        lines.append(f"    <parent link={quoteattr(j.parent)}/>")
        lines.append(f"    <child link={quoteattr(j.child)}/>")
        lines.append(f'    <origin xyz="{_vec(j.xyz)}" rpy="{_vec(j.rpy)}"/>')
        if jtype != "fixed":
            lines.append(f'    <axis xyz="{_vec(j.axis)}"/>')
        if jtype in ("revolute", "prismatic"):
            bound = OPEN_LIMIT if jtype == "prismatic" else math.pi * 1e3
            lo = lower if math.isfinite(lower) else -bound
            hi = upper if math.isfinite(upper) else bound
            lines.append(f'    <limit lower="{_num(lo)}" upper="{_num(hi)}" '
                         f'effort="{_num(NOMINAL_EFFORT)}" velocity="{_num(NOMINAL_VELOCITY)}"/>')
        if j.mimic is not None:
            lines.append(f"    <mimic joint={quoteattr(j.mimic)} multiplier="
                         f"\"{_num(j.multiplier)}\" offset=\"{_num(j.offset)}\"/>")
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def scene_urdf(scene, name: str | None = None) -> str:
    """URDF text of a scene's skeleton; ``scene``: a scene file path or a
    :class:`~muscle_ros.model.spec.SceneSpec`. ``name``: the robot name (default: the
    file name without extension, or 'muscle_scene')."""
    if isinstance(scene, SceneSpec):
        spec = scene
        name = name or "muscle_scene"
    else:
        spec = load_scene_file(scene)
        name = name or os.path.splitext(os.path.basename(os.fspath(scene)))[0]
    return skeleton_urdf(spec.skeleton, name, spec.frame_id)
