"""Joint maps: which BVH segments drive which scene joints, and the angles they give.

A map file (YAML; format in ``doc/motion_capture.md``, examples in ``config/maps/``)::

    axes: {x: +Z, y: +X, z: +Y}      # each scene axis as a BVH axis
    rest:                            # the scene posture of the BVH rest pose (channels 0)
      shoulder_abduction: 1.5708
    groups:
      - joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation]
        segment: RightArm            # the BVH joint whose frame is the moved segment
        relative_to_parent_of: RightShoulder   # or relative_to: Spine2

Each group is a chain of one to three revolute scene joints (each below the one
before, through fixed joints only). Its angles come from the rotation ``Q`` of the BVH ``segment`` relative
to the BVH joint ``relative_to`` (an ancestor of it; ``relative_to_parent_of: X``
names X's parent), in every frame:

    G(angles) = K Q K^T G(rest angles),   K = W^T C

``G`` is the chain's rotation ``R(b1, a1) R(b2, a2) ...`` with the joints' axes ``b``
in the frame of the chain's parent bone at rest; ``C`` (from ``axes``) turns BVH
world coordinates into scene coordinates; ``W`` is the orientation of the chain's
parent bone at the map's ``rest`` posture. So the BVH rest pose is the map's rest
posture, and a segment's rotation away from it is the scene's. The angles of ``G``
come from :mod:`.joint_angles` (three joints: exact decomposition with gimbal-lock
detection; two: projection and twist; one: twist).

A BVH joint name in a map matches a clip's joint of that name, or one whose name ends
with ``:`` and that name (Mixamo's ``mixamorig:RightArm`` matches ``RightArm``).
Problems raise :class:`JointMapError` naming the map file and the place in it.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..model.errors import suggest
from ..model.skeleton import Skeleton
from ..model.spec import SceneSpec
from ..model.transforms import rpy_matrix
from . import joint_angles
from .bvh import BvhClip

__all__ = ["JointMapError", "JointMap", "MapGroup", "MappedClip", "load_joint_map",
           "map_clip", "REST_MISMATCH_DEG"]

#: Warn when a segment's bone direction at the BVH rest pose and the scene bone's at the
#: map's rest posture differ by more than this (a map written for another rest pose).
REST_MISMATCH_DEG = 30.0
_AXIS_NAMES = ("x", "y", "z")
_BVH_AXES = {"X": 0, "Y": 1, "Z": 2}
_GROUP_KEYS = ("joints", "segment", "relative_to", "relative_to_parent_of")


class JointMapError(ValueError):
    """A map that cannot be used: ``file: place: what``."""

    def __init__(self, detail: str, source: str | None = None, place: str | None = None):
        self.detail, self.source, self.place = detail, source, place
        head = source or "joint map"
        if place:
            head += f": {place}"
        super().__init__(f"{head}: {detail}")


@dataclass
class MapGroup:
    joints: list                      # scene joint names, parent first
    segment: str                      # BVH joint name (as written in the map)
    relative_to: str | None = None
    relative_to_parent_of: str | None = None
    place: str = ""                   # 'groups[i]'


@dataclass
class JointMap:
    source: str
    axes: np.ndarray                  # (3, 3) C: scene = C @ bvh
    rest: dict                        # scene joint -> rad
    groups: list
    warn_deg: float = joint_angles.WARN_DEG


@dataclass
class MappedClip:
    """A clip's angles for the scene.

    times : (F,) s; names : scene joints (J,) in scene order; positions : (F, J) rad.
    near_lock : {group label: frame indices within the warning distance of gimbal lock
    (or of the two-joint chain's degenerate direction)}; locked : the same for frames
    where the lock convention was applied; beyond_limits : {joint: frame count};
    warnings : every warning as a line of text.
    """

    times: np.ndarray
    names: list
    positions: np.ndarray
    near_lock: dict = field(default_factory=dict)
    locked: dict = field(default_factory=dict)
    beyond_limits: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


# ----------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------
def _axes_matrix(doc, source) -> np.ndarray:
    place = "axes"
    if not isinstance(doc, dict) or set(doc) != set(_AXIS_NAMES):
        raise JointMapError("expected a mapping {x: ..., y: ..., z: ...} giving each scene axis "
                            "as a BVH axis, e.g. {x: +Z, y: +X, z: +Y}", source, place)
    c = np.zeros((3, 3))
    for i, name in enumerate(_AXIS_NAMES):
        v = str(doc[name]).strip()
        sign = -1.0 if v.startswith("-") else 1.0
        letter = v.lstrip("+-").upper()
        if letter not in _BVH_AXES or len(v.lstrip("+-")) != 1:
            raise JointMapError(f"'{doc[name]}' is not a BVH axis (expected +X, -X, +Y, -Y, "
                                "+Z or -Z)", source, f"{place}.{name}")
        c[i, _BVH_AXES[letter]] = sign
    if abs(np.linalg.det(c) - 1.0) > 1e-9:
        raise JointMapError("these axes are not a right-handed rotation of the BVH axes (an axis "
                            "used twice, or a mirror)", source, place)
    return c


def load_joint_map(path: str | os.PathLike) -> JointMap:
    """Read and check a map file's structure (names are checked by :func:`map_clip`)."""
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else None
        raise JointMapError(f"not valid YAML ({getattr(exc, 'problem', exc)})", source,
                            where) from None
    except UnicodeDecodeError:
        raise JointMapError("not UTF-8 text", source) from None
    if not isinstance(doc, dict):
        raise JointMapError("expected a mapping with 'axes', 'rest' and 'groups'", source)
    unknown = set(doc) - {"axes", "rest", "groups", "warn_deg"}
    if unknown:
        key = sorted(map(str, unknown))[0]
        raise JointMapError(f"unknown key '{key}'{suggest(key, ['axes', 'rest', 'groups'])}",
                            source, key)
    if "axes" not in doc:
        raise JointMapError("missing 'axes'", source)
    axes = _axes_matrix(doc["axes"], source)
    rest = doc.get("rest") or {}
    if not isinstance(rest, dict):
        raise JointMapError("expected a mapping {scene joint: radians}", source, "rest")
    for k, v in rest.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise JointMapError(f"expected a finite number of radians, found {v!r}", source,
                                f"rest.{k}")
    groups_doc = doc.get("groups")
    if not isinstance(groups_doc, list) or not groups_doc:
        raise JointMapError("expected a non-empty list of groups", source, "groups")
    groups = []
    for i, g in enumerate(groups_doc):
        place = f"groups[{i}]"
        if not isinstance(g, dict):
            raise JointMapError("expected a mapping with 'joints' and 'segment'", source, place)
        bad = set(g) - set(_GROUP_KEYS)
        if bad:
            key = sorted(map(str, bad))[0]
            raise JointMapError(f"unknown key '{key}'{suggest(key, _GROUP_KEYS)}", source,
                                f"{place}.{key}")
        joints = g.get("joints")
        if isinstance(joints, str):
            joints = [joints]
        if not isinstance(joints, list) or not 1 <= len(joints) <= 3 \
                or not all(isinstance(j, str) for j in joints):
            raise JointMapError("expected a list of one to three scene joint names", source,
                                f"{place}.joints")
        seg = g.get("segment")
        if not isinstance(seg, str):
            raise JointMapError("expected the name of a BVH joint", source, f"{place}.segment")
        refs = [k for k in ("relative_to", "relative_to_parent_of") if k in g]
        if len(refs) != 1 or not isinstance(g[refs[0]], str):
            raise JointMapError("expected exactly one of 'relative_to' or "
                                "'relative_to_parent_of' naming a BVH joint", source, place)
        groups.append(MapGroup(list(joints), seg, g.get("relative_to"),
                               g.get("relative_to_parent_of"), place))
    warn = doc.get("warn_deg", joint_angles.WARN_DEG)
    if isinstance(warn, bool) or not isinstance(warn, (int, float)) or not 0 <= warn <= 45:
        raise JointMapError(f"expected degrees in [0, 45], found {warn!r}", source, "warn_deg")
    return JointMap(source, axes, {str(k): float(v) for k, v in rest.items()}, groups,
                    float(warn))


# ----------------------------------------------------------------------------
# Applying
# ----------------------------------------------------------------------------
def _bvh_joint(clip: BvhClip, name: str, jmap: JointMap, place: str) -> int:
    if name in clip.index:
        return clip.index[name]
    hits = [i for i, n in enumerate(clip.names) if n.endswith(":" + name)]
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise JointMapError(f"'{name}' matches several joints of {clip.source}: "
                            f"{[clip.names[i] for i in hits]}", jmap.source, place)
    short = [n.rsplit(":", 1)[-1] for n in clip.names]
    raise JointMapError(f"'{name}' is no joint of the BVH clip {clip.source}"
                        f"{suggest(name, short)}", jmap.source, place)


def _frames_text(frames: np.ndarray, limit: int = 8) -> str:
    """'3-9, 40, 44-46' (at most ``limit`` runs)."""
    frames = np.asarray(frames)
    runs, start = [], None
    for k, f in enumerate(frames):
        if start is None:
            start = f
        if k + 1 == len(frames) or frames[k + 1] != f + 1:
            runs.append(f"{start}" if start == f else f"{start}-{f}")
            start = None
    more = f", ... ({len(runs) - limit} more runs)" if len(runs) > limit else ""
    return ", ".join(runs[:limit]) + more


def map_clip(clip: BvhClip, jmap: JointMap, spec: SceneSpec) -> MappedClip:
    """The scene joint angles of every frame of ``clip`` (see the module text).

    Raises :class:`JointMapError` for names the scene or the clip does not have, joints
    that are not a chain of revolute joints, or a ``relative_to`` that is not an
    ancestor of the segment.
    """
    sk_spec = spec.skeleton
    by_name = {j.name: j for j in sk_spec.joints}
    skeleton = Skeleton(sk_spec)
    src = jmap.source
    driven = [n for n in skeleton.input_joints]
    for k in jmap.rest:
        if k not in skeleton.input_index:
            raise JointMapError(f"'{k}' is not a joint the scene drives{suggest(k, driven)} "
                                f"(scene joints: {', '.join(driven)})", src, f"rest.{k}")
    seen: dict = {}
    for g in jmap.groups:
        for i, name in enumerate(g.joints):
            place = f"{g.place}.joints[{i}]"
            if name not in by_name:
                raise JointMapError(f"'{name}' is no joint of the scene{suggest(name, driven)} "
                                    f"(scene joints: {', '.join(driven)})", src, place)
            j = by_name[name]
            if j.type not in ("revolute", "continuous") or j.mimic is not None:
                raise JointMapError(f"'{name}' is a {j.type}{' mimic' if j.mimic else ''} "
                                    "joint; a map drives revolute and continuous joints", src,
                                    place)
            if name in seen:
                raise JointMapError(f"'{name}' is in {seen[name]} already", src, place)
            seen[name] = g.place
            if i and _fixed_between(by_name[g.joints[i - 1]].child, j, sk_spec) is None:
                raise JointMapError(f"'{name}' does not follow '{g.joints[i - 1]}' in the scene "
                                    f"(its parent bone is '{j.parent}', not "
                                    f"'{by_name[g.joints[i - 1]].child}' or a bone fixed to "
                                    "it): list a chain, parent first", src, place)

    q_rest = skeleton.rest.copy()
    for k, v in jmap.rest.items():
        q_rest[skeleton.input_index[k]] = v
    world = skeleton.forward(q_rest)                  # (B, 4, 4) at the map's rest posture
    names = [n for n in skeleton.input_joints if n in seen]
    column = {n: i for i, n in enumerate(names)}
    out = MappedClip(clip.times, names, np.zeros((clip.n_frames, len(names))))
    for g in jmap.groups:
        seg = _bvh_joint(clip, g.segment, jmap, f"{g.place}.segment")
        if g.relative_to is not None:
            ref = _bvh_joint(clip, g.relative_to, jmap, f"{g.place}.relative_to")
        else:
            child = _bvh_joint(clip, g.relative_to_parent_of, jmap,
                               f"{g.place}.relative_to_parent_of")
            ref = int(clip.parents[child])
            if ref < 0:
                raise JointMapError(f"'{clip.names[child]}' is the root of the clip: it has no "
                                    "parent", src, f"{g.place}.relative_to_parent_of")
        try:
            clip.path(ref, seg)
        except ValueError as exc:
            raise JointMapError(f"{exc} in {clip.source}", src, g.place) from None
        if ref == seg:
            raise JointMapError("the segment and its reference are the same joint", src, g.place)

        joints = [by_name[n] for n in g.joints]
        origin = np.eye(3)
        axes = []
        for i, j in enumerate(joints):
            # fixed joints between two chain joints turn the later axes too
            between = _fixed_between(joints[i - 1].child, j, sk_spec) if i else []
            for f in between + [j]:
                origin = origin @ rpy_matrix(np.asarray(f.rpy))
            axes.append(origin @ np.asarray(j.axis))
        axes = np.array(axes)
        parent_world = world[skeleton.bone_index[joints[0].parent], :3, :3]
        k = parent_world.T @ jmap.axes
        rest_angles = np.array([q_rest[skeleton.input_index[n]] for n in g.joints])
        g_rest = joint_angles.chain_rotation(axes, rest_angles[None])[0]
        q = clip.relative_rotations(seg, ref)
        target = k @ q @ k.T @ g_rest
        limits = [(j.lower, j.upper) if j.type == "revolute" else (-math.inf, math.inf)
                  for j in joints]
        label = f"{g.place} ({', '.join(g.joints)} from {clip.names[seg]})"
        if len(joints) == 3:
            angles, near, locked = joint_angles.three_axis_angles(target, axes, limits,
                                                                  jmap.warn_deg)
            what = ("gimbal lock (the first and third axes line up; convention: the first "
                    "angle keeps its previous value, the third takes the rest)")
        elif len(joints) == 2:
            angles, near, locked = joint_angles.two_axis_angles(target, axes, limits,
                                                                jmap.warn_deg)
            what = ("the degenerate direction (the second axis along the first; the first "
                    "angle keeps its previous value)")
        else:
            angles = joint_angles.one_axis_angles(target, axes[0], limits)
            near = locked = np.zeros(clip.n_frames, dtype=bool)
        for i, n in enumerate(g.joints):
            out.positions[:, column[n]] = angles[:, i]
        if near.any():
            frames = np.flatnonzero(near)
            out.near_lock[label] = frames
            out.warnings.append(f"{label}: {len(frames)} frame(s) within {jmap.warn_deg:g} deg "
                                f"of {what}: frames {_frames_text(frames)}"
                                + (f"; exactly locked in {int(locked.sum())}" if locked.any()
                                   else ""))
        if locked.any():
            out.locked[label] = np.flatnonzero(locked)
        mismatch = _rest_mismatch(clip, seg, skeleton, sk_spec, joints, world, jmap.axes)
        if mismatch is not None and mismatch > REST_MISMATCH_DEG:
            out.warnings.append(f"{label}: at the BVH rest pose the segment points "
                                f"{mismatch:.0f} deg away from the scene bone at the map's rest "
                                "posture: is 'rest' right for this clip (T-pose or A-pose)?")
    for i, n in enumerate(names):
        j = by_name[n]
        if j.type == "revolute":
            v = out.positions[:, i]
            count = int(((v < j.lower - 1e-9) | (v > j.upper + 1e-9)).sum())
            if count:
                out.beyond_limits[n] = count
                out.warnings.append(f"{n}: {count} frame(s) beyond the joint's limits "
                                    f"[{j.lower:g}, {j.upper:g}] rad (range "
                                    f"{v.min():.3f} .. {v.max():.3f}); the node clamps them")
    if not np.isfinite(out.positions).all():     # cannot happen for finite input; never written
        raise JointMapError("non-finite angles computed", src)
    return out


def _fixed_between(bone: str, joint, sk_spec) -> list | None:
    """The fixed joints (parent first) from ``bone`` down to ``joint``'s parent bone, or
    None when ``joint`` is not below ``bone`` through fixed joints only."""
    parent_joint = {j.child: j for j in sk_spec.joints}
    chain, cur = [], joint.parent
    while cur != bone:
        j = parent_joint.get(cur)
        if j is None or j.type != "fixed":
            return None
        chain.append(j)
        cur = j.parent
    return chain[::-1]


def _rest_mismatch(clip, seg, skeleton, sk_spec, joints, world, c) -> float | None:
    """Degrees between the BVH segment's bone (towards its children) at the BVH rest pose
    and the scene's bone after the chain at the map's rest posture; None if either has
    no length."""
    kids = clip.children(seg)
    if not kids:
        return None
    tip = c @ clip.offsets[kids].mean(axis=0)
    child_bone = joints[-1].child
    after = [j for j in sk_spec.joints if j.parent == child_bone]
    if not after:
        return None
    scene = world[skeleton.bone_index[child_bone], :3, :3] @ np.mean([j.xyz for j in after],
                                                                     axis=0)
    na, nb = np.linalg.norm(tip), np.linalg.norm(scene)
    if na < 1e-9 or nb < 1e-9:
        return None
    return math.degrees(math.acos(max(-1.0, min(1.0, float(tip @ scene) / (na * nb)))))
