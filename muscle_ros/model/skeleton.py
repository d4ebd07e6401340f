"""Skeleton forward kinematics: URDF-style joints -> every bone's transform.

A :class:`Skeleton` is compiled once from a :class:`~.spec.SkeletonSpec`
into flat arrays (joints in topological order, parent indices, origins, axes);
:meth:`Skeleton.forward` maps a joint-position vector to the (B, 4, 4) bone
transforms in the root frame (:func:`.kernels.forward_kinematics`).
:meth:`Skeleton.apply_positions` turns ``{name: value}`` into a new joint vector:
joints a message leaves out keep their last value; :meth:`Skeleton.clamp_to_limits`
clamps a joint vector to the input joints' limits (the ``clamp`` policy of
:class:`~.options.Options`).
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels
from .kernels import FIXED as _FIXED, PRISMATIC as _PRISMATIC, REVOLUTE as _REVOLUTE
from .spec import SkeletonSpec
from .transforms import homogeneous, rpy_matrix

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
    input_lower, input_upper : (len(input_joints),) float
                                      limits of the input joints (rad or m) as clamping
                                      applies them: +-inf for continuous joints, open
                                      limits and invalid ones (lower > upper, NaN)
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
        self.rest = np.array([spec.rest.get(n, 0.0) for n in self.input_joints], dtype=np.float64)
        by_name = {j.name: j for j in spec.joints}
        lo, hi = [], []
        for n in self.input_joints:
            j = by_name[n]
            a, b = float(j.lower), float(j.upper)
            if j.type == "continuous" or not a <= b:     # NaN compares False too
                a, b = -math.inf, math.inf
            lo.append(a)
            hi.append(b)
        self.input_lower = np.array(lo, dtype=np.float64)
        self.input_upper = np.array(hi, dtype=np.float64)
        # the input joints that move some kept bone
        self.root_index = index[root]
        for a in (self.joint_parent, self.joint_child, self.joint_kind, self.joint_axis,
                  self.joint_origin, self.lower, self.upper, self._src, self._mul, self._off,
                  self.rest, self.input_lower, self.input_upper):
            a.flags.writeable = False
        self.moving_inputs = sorted({self.input_joints[s] for s, k in zip(src, self.joint_kind)
                                     if k != _FIXED})

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)

    def joint_values(self, q_input: np.ndarray) -> np.ndarray:
        """Input joint vector (len(input_joints),) -> per-joint values (J,), mimics applied."""
        return kernels.joint_values(np.asarray(q_input, dtype=np.float64), self._src, self._mul,
                                    self._off, np.empty(len(self.joint_names)))

    def forward(self, q_input: np.ndarray) -> np.ndarray:
        """Bone transforms in the root frame.

        q_input : (len(input_joints),) float, rad or m.
        Returns (B, 4, 4) float; the root bone is the identity.
        """
        return kernels.forward_kinematics(self.joint_origin, self.joint_axis, self.joint_kind,
                                          self.joint_parent, self.joint_child,
                                          self.joint_values(q_input), self.root_index,
                                          np.empty((self.n_bones, 4, 4)))

    def apply_positions(self, q: np.ndarray, positions) -> tuple[np.ndarray, list, list]:
        """``{name: value}`` applied to the joint vector ``q`` (not modified).

        Returns (new vector, unknown names, names whose value was refused). Unknown
        names are ignored; values that are not finite real numbers (NaN, inf,
        strings, booleans, None) are refused and the joint keeps its value.
        """
        unknown, bad = [], []
        out = q.copy()
        index = self.input_index
        for name, value in positions.items():
            i = index.get(name)
            if i is None:
                unknown.append(name)
                continue
            if isinstance(value, (bool, np.bool_, str, bytes)):
                bad.append(name)
                continue
            try:
                v = float(value)
            except (TypeError, ValueError):
                bad.append(name)
                continue
            if not math.isfinite(v):
                bad.append(name)
                continue
            out[i] = v
        return out, unknown, bad

    def clamp_to_limits(self, q: np.ndarray) -> tuple[np.ndarray, list]:
        """The joint vector ``q`` clamped to the input joints' limits (``q`` is not
        modified; when nothing is out of range, ``q`` itself is returned).

        Returns (vector, names of the joints that were clamped), names in the order
        of :attr:`input_joints`. Continuous joints and open (+-inf) limits are never
        clamped; prismatic limits are in metres, revolute ones in radians.
        """
        out = np.minimum(np.maximum(q, self.input_lower), self.input_upper)
        if out.tobytes() == q.tobytes():             # the common case, in about a microsecond
            return q, []
        return out, [self.input_joints[i] for i in np.flatnonzero(out != q)]
