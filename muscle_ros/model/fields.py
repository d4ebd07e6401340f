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

Two options per field (``FieldSpec.wrap``, ``FieldSpec.side``; doc/scene_format.md):

- ``wrap: surface`` -- the given geometry is the surface the line lies on. The
  compiler shrinks it by the band (:func:`surface_band_radii`), so the wall's zero is
  on the given surface and a line under tension rests ``F/k`` inside it (F the force
  of one contact, about tension x turn per segment) whatever the influence;
  ``wrap: band`` (the default) keeps the geometry as the field surface.
- ``side: +x`` ... -- the field is the allowed half of its shape (cut by the plane
  through its centre across that local axis, the edge rounded):
  ``D = smax(rho - 1, -u)``, ``u`` the contact point's signed scaled coordinate on
  the axis, ``E = k Phi(s D)`` at the segment's point of least D
  (:func:`.kernels._one_sided`). The kernels read the side packed into the shape code
  (:attr:`FieldSet.kernel_shape`), so a field acting on every side runs the very same
  arithmetic as before the option existed.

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
from .errors import Problem, SceneError
from .spec import field_option_problems
from .kernels import CAPSULE, ELLIPSOID, METABALL, SIDE_STRIDE

SHAPE_CODE = {"ellipsoid": ELLIPSOID, "metaball": METABALL, "capsule": CAPSULE}
#: side name -> side code of the kernels (0: every side; 1 + 2 axis + (0 for +, 1 for -))
SIDE_CODE = {"all": 0, "+x": 1, "-x": 2, "+y": 3, "-y": 4, "+z": 5, "-z": 6}


@dataclass(frozen=True)
class FieldSet:
    """Compiled fields (F fields) and their candidate (field, segment) pairs (P pairs).

    bone : (F,) int          bone index the field moves with
    local : (F, 4, 4) float  field frame in the bone frame (m)
    radii : (F, 3) float     ellipsoid/metaball radii; capsule (r, r, half_length) (m):
                             the field surface the distance is measured from (for a
                             ``wrap: surface`` field, the given geometry shrunk by the band)
    surface : (F, 3) float   the geometry as given (the anatomical surface for
                             ``wrap: surface``; equal to ``radii`` for ``band``) (m)
    shape : (F,) int         ELLIPSOID, METABALL, CAPSULE
    side : (F,) int          0 acts on every side, else 1 + 2 axis + (0: +, 1: -)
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
    surface: np.ndarray
    shape: np.ndarray
    side: np.ndarray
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

    @property
    def kernel_shape(self) -> np.ndarray:
        """(F,) int: the shape code and the side packed as the kernels read them,
        ``shape + SIDE_STRIDE * side`` (equal to ``shape`` where every field acts on
        every side)."""
        return self.shape + SIDE_STRIDE * self.side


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
    surface = np.array([s.radii for s in specs], dtype=np.float64).reshape(-1, 3)
    shape = np.array([SHAPE_CODE[s.shape] for s in specs], dtype=np.intp)
    side = np.array([SIDE_CODE[getattr(s, "side", "all")] for s in specs], dtype=np.intp)
    # the index is the spec's list (a scene compiled with some muscles only may have
    # dropped fields), so the message names the field too
    bad = [Problem(f"fields[{i}].{key}", f"field '{s.name}': {msg}", "value")
           for i, s in enumerate(specs)
           for key, msg in field_option_problems(s.shape, s.effect, getattr(s, "wrap", "band"),
                                           getattr(s, "side", "all"), surface[i],
                                           float(s.influence))]
    if bad:
        raise SceneError(bad)
    repel = np.array([s.effect == "repel" for s in specs], dtype=bool)
    strength = np.array([s.strength for s in specs], dtype=np.float64)
    influence = np.array([s.influence for s in specs], dtype=np.float64)
    radii = surface_band_radii(specs, surface, shape, influence)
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
    return FieldSet([s.name for s in specs], bone, local, radii, surface, shape, side, repel,
                    strength, influence, scale, reach, minor, pair_field, pair_seg, pair_num)


def surface_band_radii(specs, surface, shape, influence) -> np.ndarray:
    """The field surfaces (F, 3) m the kernels measure from: the given geometry for a
    ``wrap: band`` field; for ``wrap: surface``, shrunk so that the band's outer edge
    (where the wall's force is zero) is the given surface -- a capsule's radius
    ``r - h``; an ellipsoid's radii scaled by ``c = 1 - h/s`` (s the smallest radius):
    the distance is ``s_f (rho_f - 1)`` with ``s_f = c s`` and ``rho_f = rho / c``, so
    ``d = h`` exactly where ``rho = 1``, along every direction.

    The specs are checked first (:func:`.spec.field_option_problems`): a surface wrap here is a
    repelling ellipsoid or capsule whose band fits inside it."""
    radii = surface.copy()
    for i, s in enumerate(specs):
        if getattr(s, "wrap", "band") != "surface":
            continue
        h = influence[i]
        smallest = surface[i, 0] if shape[i] == CAPSULE else surface[i].min()
        if shape[i] == CAPSULE:
            radii[i, :2] = smallest - h            # the half-length of the axis stays
        else:
            radii[i] = surface[i] * (1.0 - h / smallest)
    return radii


def pose_fields(fields: FieldSet, bone_T: np.ndarray):
    """Field frames in the root frame: rotation (F, 3, 3), centre (F, 3)."""
    rot, centre = np.empty((fields.n, 3, 3)), np.empty((fields.n, 3))
    kernels.pose_fields(bone_T, fields.bone, fields.local, rot, centre)
    return rot, centre
