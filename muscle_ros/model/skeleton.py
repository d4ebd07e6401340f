"""Skeleton forward kinematics: URDF-style joints -> every bone's transform.

A :class:`Skeleton` is compiled once from a :class:`~.scene_file.SkeletonSpec`
into flat arrays (joints in topological order, parent indices, origins, axes);
:meth:`Skeleton.forward` maps a joint-position vector to the (B, 4, 4) bone
transforms in the root frame. Joint positions that a message leaves out keep
their last value; :class:`JointPositions` holds that state.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels
from .spec import SkeletonSpec
from .transforms import axis_angle_matrix, homogeneous, rpy_matrix

_REVOLUTE, _PRISMATIC, _FIXED = 0, 1, 2
_KIND = {"revolute": _REVOLUTE, "continuous": _REVOLUTE, "prismatic": _PRISMATIC,
         "fixed": _FIXED}


class Skeleton:
    """A kinematic tree compiled into arrays.

    Attributes (B bones, J joints in topological order)
    ----------
    bone_names : list[str] (B,)
    joint_names : list[str] (J,)      every joint of the tree, mimic and fixed ones too
    input_joints : list[str]          joints a joint stream drives (not fixed, not mimic)
    joint_child, joint_parent : (J,) int   bone indices
    joint_origin : (J, 4, 4) float    child frame in the parent frame at q = 0 (m)
    joint_axis : (J, 3) float         unit axis in the child frame
    joint_kind : (J,) int             0 revolute/continuous, 1 prismatic, 2 fixed
    lower, upper : (J,) float         limits (rad or m), +-inf where none
    """

    def __init__(self, spec: SkeletonSpec, keep_bones=None):
        """Compile ``spec``; with ``keep_bones`` (names), keep only those bones and
        their ancestors, so joints that move nothing of interest cost nothing."""
        child_joint = {j.child: j for j in spec.joints}
        root = next(b for b in spec.bones if b not in child_joint)
        if keep_bones is None:
            keep = set(spec.bones)
        else:
            keep = set()
            for b in keep_bones:
                while b not in keep:
                    keep.add(b)
                    if b not in child_joint:
                        break
                    b = child_joint[b].parent
            keep.add(root)
        children: dict[str, list] = {}
        for j in spec.joints:
            children.setdefault(j.parent, []).append(j)
        order, stack = [], [root]
        bones = []
        while stack:                      # depth-first: parents before children
            b = stack.pop()
            bones.append(b)
            for j in reversed(children.get(b, [])):
                if j.child in keep:
                    order.append(j)
                    stack.append(j.child)
        # keep the spec's bone order for readability, parents still first via joint order
        self.bone_names = [b for b in spec.bones if b in set(bones)]
        self.root = root
        index = {b: i for i, b in enumerate(self.bone_names)}
        self.bone_index = index
        self.joint_names = [j.name for j in order]
        self.joint_parent = np.array([index[j.parent] for j in order], dtype=np.intp)
        self.joint_child = np.array([index[j.child] for j in order], dtype=np.intp)
        self.joint_kind = np.array([_KIND[j.type] for j in order], dtype=np.intp)
        self.joint_axis = np.array([j.axis for j in order], dtype=np.float64).reshape(-1, 3)
        self.joint_origin = homogeneous(rpy_matrix(np.array([j.rpy for j in order]).reshape(-1, 3)),
                                        np.array([j.xyz for j in order]).reshape(-1, 3))
        self.lower = np.array([j.lower for j in order], dtype=np.float64)
        self.upper = np.array([j.upper for j in order], dtype=np.float64)
        # every driven joint keeps a value slot, pruned or not (a mimic may follow it)
        self.input_joints = [j.name for j in spec.joints
                             if j.type != "fixed" and j.mimic is None]
        self.input_index = {n: i for i, n in enumerate(self.input_joints)}
        # q_joint = multiplier * q_input[source] + offset (mimic) or q_input[self] (others)
        src, mul, off = [], [], []
        for j in order:
            if j.mimic is not None:
                src.append(self.input_index[j.mimic])
                mul.append(j.multiplier)
                off.append(j.offset)
            elif j.type == "fixed":
                src.append(len(self.input_joints))      # the constant 0 slot
                mul.append(0.0)
                off.append(0.0)
            else:
                src.append(self.input_index[j.name])
                mul.append(1.0)
                off.append(0.0)
        self._src = np.array(src, dtype=np.intp)
        self._mul = np.array(mul, dtype=np.float64)
        self._off = np.array(off, dtype=np.float64)
        self._rev = self.joint_kind == _REVOLUTE
        self._pri = self.joint_kind == _PRISMATIC
        self.rest = np.array([spec.rest.get(n, 0.0) for n in self.input_joints], dtype=np.float64)
        # the input joints that move some kept bone
        self.moving_inputs = sorted({self.input_joints[s] for s, k in zip(src, self.joint_kind)
                                     if k != _FIXED})

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)

    def joint_values(self, q_input: np.ndarray) -> np.ndarray:
        """Input joint vector (len(input_joints),) -> per-joint values (J,), mimics applied."""
        return self._mul * np.append(q_input, 0.0)[self._src] + self._off

    def forward(self, q_input: np.ndarray) -> np.ndarray:
        """Bone transforms in the root frame.

        q_input : (len(input_joints),) float, rad or m.
        Returns (B, 4, 4) float; the root bone is the identity.
        """
        q = self.joint_values(np.asarray(q_input, dtype=np.float64))
        if kernels.AVAILABLE:
            return kernels.forward_kinematics(self.joint_origin, self.joint_axis, self.joint_kind,
                                              self.joint_parent, self.joint_child, q,
                                              self.bone_index[self.root],
                                              np.empty((self.n_bones, 4, 4)))
        return self.forward_reference(q)

    def forward_reference(self, q: np.ndarray) -> np.ndarray:
        """numpy reference of :meth:`forward`, from per-joint values (J,) (mimics applied)."""
        motion = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
        if self._rev.any():
            motion[self._rev, :3, :3] = axis_angle_matrix(self.joint_axis[self._rev], q[self._rev])
        if self._pri.any():
            motion[self._pri, :3, 3] = self.joint_axis[self._pri] * q[self._pri, None]
        local = self.joint_origin @ motion       # (J, 4, 4): child in parent
        out = np.empty((self.n_bones, 4, 4))
        out[self.bone_index[self.root]] = np.eye(4)
        for parent, child, t in zip(self.joint_parent.tolist(), self.joint_child.tolist(), local):
            out[child] = out[parent] @ t
        return out


class JointPositions:
    """The joint-position state: named updates, missing joints keep their last value.

    values : (len(skeleton.input_joints),) float, starts at the rest posture.
    """

    def __init__(self, skeleton: Skeleton):
        self.names = skeleton.input_joints
        self.index = skeleton.input_index
        self.values = skeleton.rest.copy()

    def set(self, positions: dict) -> tuple[list[str], list[str]]:
        """Apply ``{name: value}``; returns (unknown names, names with non-finite values).

        Unknown names are ignored; non-finite values are rejected and the joint
        keeps its last value.
        """
        unknown, bad = [], []
        for name, value in positions.items():
            i = self.index.get(name)
            if i is None:
                unknown.append(name)
                continue
            try:
                v = float(value)
            except (TypeError, ValueError):
                bad.append(name)
                continue
            if not math.isfinite(v):
                bad.append(name)
                continue
            self.values[i] = v
        return unknown, bad
