"""Implicit force fields acting on action-line segments (paper section 3.1).

Each field is an energy of a *segment*, evaluated at the segment's point of
deepest reach into the field (the closest point in the field's scaled space),
so a chord between two outside nodes cannot cut through an obstacle. By the
envelope theorem the gradient of that energy with respect to the two end nodes
is exact: ``(1 - t) g`` and ``t g`` for the closest-point parameter ``t``.

Shapes (all bound to a bone, posed with it):

- ``ellipsoid``: scaled radius ``rho = |D^-1 R^T (x - c)|`` (1 on the surface),
  distance ``d = s (rho - 1)`` with ``s`` the smallest radius (exact for a sphere).
  ``repel``: ``E = k/2 (h - d)^2`` for ``d < h`` (h = influence), else 0 -- a
  penalty wall with a margin, C1. ``attract``: ``E = -k h^2/6 (1 - d^2/h^2)^3``
  for ``0 < d < h``, 0 beyond, ``-k h^2/6`` inside -- pulls a passing line into the
  ellipsoid, C1, and a line already inside feels nothing.
- ``metaball``: the soft-object density ``w = (1 - rho^2/rho_R^2)^3`` with
  support ``rho_R = 1 + h/s``; ``E = +-k s^2 w / 2`` (repel / attract). C2 everywhere.
- ``capsule`` (cylinder with round caps; a long one stands in for a cylinder):
  ``d = |p - axis point| - r``; same repel/attract profiles as the ellipsoid.

Hessians are the analytic ones. In the local frame every field Hessian has the
form ``alpha (I - n n^T) + gamma n n^T``, plus a term for the contact point
sliding along the segment. The positive part goes into the Newton system; the
negative curvature (``alpha < 0``, and the sliding term where it is negative) is
kept apart, and the solver adds it whenever the whole system stays positive
definite -- fast convergence when wrapping -- and otherwise a fraction of it, or
none (:func:`.kernels.minimise`). ``gamma < 0`` (the inner flank of an attractive
field) is clipped at 0.

A node exactly at a centre (``|q| < 1e-9``) is pushed along the field's
shortest axis, perpendicular to its segment: the direction is defined, not an
accident of rounding.

The formulas are in :mod:`.kernels` (``_fields``, ``_wall``,
``_centre_direction``, ``_axis_closest``); this module compiles the field specs.
A bounding-sphere test per (field, segment) pair skips pairs that cannot
touch, so a field that cannot reach a muscle costs one vectorised test.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .kernels import CAPSULE, ELLIPSOID, METABALL

SHAPE_CODE = {"ellipsoid": ELLIPSOID, "metaball": METABALL, "capsule": CAPSULE}


@dataclass(frozen=True)
class FieldSet:
    """Compiled fields (F fields) and their candidate (field, segment) pairs (P pairs).

    bone : (F,) int          bone index the field moves with
    local : (F, 4, 4) float  field frame in the bone frame (m)
    radii : (F, 3) float     ellipsoid/metaball radii; capsule (r, r, half_length) (m)
    shape : (F,) int         ELLIPSOID, METABALL, CAPSULE
    repel : (F,) bool        True repel, False attract
    strength : (F,) float    k (N/m)
    influence : (F,) float   h (m)
    scale : (F,) float       s: distance per unit of scaled radius (m)
    reach : (F,) float       bounding-sphere radius (m)
    minor : (F, 3) float     push direction (local frame) for a node at the centre
    pair_field, pair_seg : (P,) int   candidate pairs; segment s joins nodes s and s+1
    pair_num : (M,) int      candidate pairs per muscle (0: no field acts on it)
    """

    names: list
    bone: np.ndarray
    local: np.ndarray
    radii: np.ndarray
    shape: np.ndarray
    repel: np.ndarray
    strength: np.ndarray
    influence: np.ndarray
    scale: np.ndarray
    reach: np.ndarray
    minor: np.ndarray
    pair_field: np.ndarray
    pair_seg: np.ndarray
    pair_num: np.ndarray

    @property
    def n(self) -> int:
        return len(self.names)


def compile_fields(specs, bone_index, bone_rest, muscle_segments) -> FieldSet:
    """Compile field specs.

    bone_rest : (B, 4, 4) bone transforms at the rest posture.
    muscle_segments : dict muscle name -> array of global segment indices.
    """
    from .transforms import homogeneous, invert, rpy_matrix

    f = len(specs)
    bone = np.array([bone_index[s.bone] for s in specs], dtype=np.intp)
    world = homogeneous(rpy_matrix(np.array([s.rpy for s in specs]).reshape(-1, 3)),
                        np.array([s.centre for s in specs]).reshape(-1, 3))
    local = invert(bone_rest[bone]) @ world if f else np.zeros((0, 4, 4))
    radii = np.array([s.radii for s in specs], dtype=np.float64).reshape(-1, 3)
    shape = np.array([SHAPE_CODE[s.shape] for s in specs], dtype=np.intp)
    repel = np.array([s.effect == "repel" for s in specs], dtype=bool)
    strength = np.array([s.strength for s in specs], dtype=np.float64)
    influence = np.array([s.influence for s in specs], dtype=np.float64)
    scale = np.where(shape == CAPSULE, radii[:, 0], radii.min(axis=1)) if f else np.zeros(0)
    reach = np.where(shape == CAPSULE, radii[:, 0] + radii[:, 2],
                     radii.max(axis=1) * (1 + influence / np.maximum(scale, 1e-12))) + influence \
        if f else np.zeros(0)
    minor = np.zeros((f, 3))
    minor[np.arange(f), np.where(shape == CAPSULE, 0, radii.argmin(axis=1) if f else 0)] = 1.0
    pf, ps = [], []
    all_segs = np.concatenate(list(muscle_segments.values())) if muscle_segments else np.zeros(0, int)
    for i, s in enumerate(specs):
        segs = all_segs if s.muscles is None else np.concatenate(
            [muscle_segments[m] for m in s.muscles if m in muscle_segments] or [np.zeros(0, int)])
        pf.append(np.full(len(segs), i, dtype=np.intp))
        ps.append(np.asarray(segs, dtype=np.intp))
    pair_field = np.concatenate(pf) if pf else np.zeros(0, np.intp)
    pair_seg = np.concatenate(ps) if ps else np.zeros(0, np.intp)
    # how many pairs each muscle has: a muscle with none has a convex energy
    seg_muscle = np.full(int(all_segs.max(initial=-1)) + 1, -1, dtype=np.intp)
    for m, segs in enumerate(muscle_segments.values()):
        seg_muscle[np.asarray(segs, dtype=np.intp)] = m
    pair_num = np.bincount(seg_muscle[pair_seg], minlength=len(muscle_segments)).astype(np.intp)
    return FieldSet([s.name for s in specs], bone, local, radii, shape, repel, strength,
                    influence, scale, reach, minor, pair_field, pair_seg, pair_num)


def pose_fields(fields: FieldSet, bone_T: np.ndarray):
    """Field frames in the root frame: rotation (F, 3, 3), centre (F, 3)."""
    rot, centre = np.empty((fields.n, 3, 3)), np.empty((fields.n, 3))
    kernels.pose_fields(bone_T, fields.bone, fields.local, rot, centre)
    return rot, centre
