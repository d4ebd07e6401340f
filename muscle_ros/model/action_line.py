"""Action lines: mass-spring-damper chains relaxed by implicit integration (paper section 3.1).

All muscles of a scene are one chain array: ``N`` nodes concatenated, muscle
``m`` owning nodes ``adr[m] : adr[m] + num[m]``; the ``N - 1`` "segments"
join consecutive nodes, and those that straddle two muscles have zero
stiffness, so the whole scene is one block-tridiagonal (3x3 blocks) SPD system
(banded, half-bandwidth 5 when interleaved) solved by one block Cholesky per
Newton step (:func:`.kernels.block_tridiagonal_solve`, checked against LAPACK's
banded ``dpbsv`` in the tests).

Energy of a line (m: node mass, g: gravity, k/c: segment stiffness/damping):

- springs ``k/2 (L - l)^2``. The scene gives each segment a *material*
  stiffness ``EA`` (N, force per unit strain) and damping (N s), so that the
  muscle's behaviour does not depend on how many nodes it has; the spring
  constant is ``k = EA / L0`` with ``L0`` the authored rest length. The
  zero-force length is ``l = L0 - T0/k`` with ``T0`` the muscle's *pretension*,
  ``pretension * max(EA)`` over its belly segments (default pretension 1: the
  belly springs have zero rest length, tension proportional to length). So every
  belly segment has ``l <= 0`` and pulls at any length: the line is in tension
  however far the muscle shortens, and a chain in tension is laterally stable --
  it stays taut, it cannot zigzag. A uniform belly then shortens uniformly. At the authored rest line all segments carry
  the same tension ``T0``, so a straight authored line is its own equilibrium;
  shortening is then taken up by the compliant belly while the stiff tendons
  keep their length, which is what makes per-segment elongation meaningful.
  Springs pull and never push (force ``k max(L - l, 0)``, the kink smoothed over
  ``1e-5 L0`` so Newton does not chatter across it: a slack tendon goes limp, as a
  real one does): the energy of every spring is then convex, so the Hessian is
  positive semidefinite without dropping terms, a compressed tendon cannot hold
  the line at a saddle, and a backward-Euler step cannot gain energy.
- gravity ``-m g.x``; anchor springs ``k_a/2 |x - p|^2`` to the predefined position p;
- force fields (:mod:`.fields`);
- dynamic mode adds the backward-Euler inertia ``m/(2 h^2) |x - x_n - h v_n|^2`` and
  segment dampers ``c/(2h) (u.(dx_b - dx_a))^2`` -- one implicit step is then the
  minimum of this *incremental potential*, so quasi-static relaxation and a
  dynamic step are the same Newton solve with different terms.

Newton with a backtracking line search on the total energy; convergence when the
largest net force on a dynamic node, relative to its muscle's pretension, is
below the tolerance. The arithmetic of all of it is in :mod:`.kernels`, once;
this module compiles the scene's muscles into the flat arrays it works on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import fields as fieldmod
from . import kernels
from .kernels import SEG_EPS  # noqa: F401  (re-exported: one definition, in the kernels)

SLACK_WIDTH = 1e-5          # x L0: springs go slack smoothly over this stretch


@dataclass(frozen=True)
class LineModel:
    """Compiled action lines of a scene (immutable after compilation).

    N nodes, M muscles, P (node, bone) behaviour pairs.

    muscle_names : (M,) list
    adr, num : (M,) int            first node and node count per muscle
    node_muscle : (N,) int
    dynamic0 : (N,) bool           the scene's dynamic flags (run-time copy lives in the state)
    mass : (N,) float              kg
    anchor : (N,) float            N/m
    drag : (N,) float              N s/m, viscous drag on each node's velocity relative to its
                                   predefined motion (dynamic mode)
    pair_node, pair_bone : (P,) int; pair_weight : (P,) float; pair_local : (P, 3) float (m,
                                   rest position in the bone's frame)
    seg_k, seg_c : (N-1,) float    N/m, N s/m (0 across muscle boundaries)
    seg_rest : (N-1,) float        L0, authored rest length (m; 1 across boundaries)
    seg_ell : (N-1,) float         zero-force length l (m)
    seg_delta : (N-1,) float       m, width over which a spring goes slack (1e-5 L0)
    seg_real : (N-1,) bool         False across muscle boundaries
    seg_tendon : (N-1,) bool
    tension : (M,) float           pretension T0 (N)
    node_scale : (N,) float        force scale for the residual (N)
    gravity : (3,) float           m/s^2 (zeros: none)
    fields : FieldSet
    """

    muscle_names: list
    adr: np.ndarray
    num: np.ndarray
    node_muscle: np.ndarray
    dynamic0: np.ndarray
    mass: np.ndarray
    anchor: np.ndarray
    pair_node: np.ndarray
    pair_bone: np.ndarray
    pair_weight: np.ndarray
    pair_local: np.ndarray
    seg_k: np.ndarray
    seg_c: np.ndarray
    seg_rest: np.ndarray
    seg_ell: np.ndarray
    seg_delta: np.ndarray
    seg_real: np.ndarray
    seg_tendon: np.ndarray
    tension: np.ndarray
    node_scale: np.ndarray
    gravity: np.ndarray
    fields: fieldmod.FieldSet
    drag: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.mass)

    def segments_of(self, m: int) -> np.ndarray:
        """Global segment indices of muscle ``m``."""
        return np.arange(self.adr[m], self.adr[m] + self.num[m] - 1)


def compile_lines(muscles, bone_index, bone_rest, gravity, field_specs) -> LineModel:
    """Compile muscle specs into a :class:`LineModel`.

    bone_rest : (B, 4, 4) bone transforms at the rest posture (root frame).
    """
    from .transforms import apply, invert

    adr, num, node_muscle = [], [], []
    dyn, mass, anchor, drag, pos = [], [], [], [], []
    pn, pb, pw = [], [], []
    k, c, rest, real, tendon = [], [], [], [], []
    tension = []
    start = 0
    for m, spec in enumerate(muscles):
        n = len(spec.nodes)
        adr.append(start)
        num.append(n)
        d = float(spec.drag)
        if not (math.isfinite(d) and d >= 0.0):     # a spec built in a program
            raise ValueError(f"muscle '{spec.name}': drag must be a finite number >= 0 "
                             f"(N s/m), found {d!r}")
        for i, node in enumerate(spec.nodes):
            node_muscle.append(m)
            dyn.append(node.dynamic)
            mass.append(spec.node_mass)
            anchor.append(node.anchor)
            drag.append(d)
            pos.append(node.position)
            for bone, w in node.bones.items():
                pn.append(start + i)
                pb.append(bone_index[bone])
                pw.append(w)
        p = np.array([nd.position for nd in spec.nodes])
        L0 = np.linalg.norm(np.diff(p, axis=0), axis=1)
        ea = np.array([s.stiffness for s in spec.segments])
        belly = np.array([not s.tendon for s in spec.segments])
        pool = belly if belly.any() else np.ones_like(belly)
        tension.append(spec.pretension * float(np.max(ea[pool])))
        for s, length in zip(spec.segments, L0):
            k.append(s.stiffness / length)          # material stiffness (N) -> spring (N/m)
            c.append(s.damping / length)
            rest.append(length)
            real.append(True)
            tendon.append(s.tendon)
        if m < len(muscles) - 1:            # the boundary pseudo-segment to the next muscle
            k.append(0.0)
            c.append(0.0)
            rest.append(1.0)
            real.append(False)
            tendon.append(False)
        start += n
    node_muscle = np.array(node_muscle, dtype=np.intp)
    tension = np.array(tension, dtype=np.float64)
    seg_k = np.array(k, dtype=np.float64)
    seg_rest = np.array(rest, dtype=np.float64)
    seg_muscle = node_muscle[:-1]
    seg_t0 = tension[seg_muscle]
    seg_ell = np.where(np.array(real), seg_rest - seg_t0 / np.maximum(seg_k, 1e-300), 0.0)
    pair_node = np.array(pn, dtype=np.intp)
    pair_bone = np.array(pb, dtype=np.intp)
    pos = np.array(pos, dtype=np.float64)
    inv = invert(bone_rest)
    pair_local = apply(inv[pair_bone], pos[pair_node])
    adr = np.array(adr, dtype=np.intp)
    num = np.array(num, dtype=np.intp)
    muscle_segments = {spec.name: np.arange(adr[m], adr[m] + num[m] - 1)
                       for m, spec in enumerate(muscles)}
    fset = fieldmod.compile_fields(field_specs, bone_index, bone_rest, muscle_segments)
    return LineModel(
        muscle_names=[m.name for m in muscles], adr=adr, num=num, node_muscle=node_muscle,
        dynamic0=np.array(dyn, dtype=bool), mass=np.array(mass), anchor=np.array(anchor),
        pair_node=pair_node, pair_bone=pair_bone, pair_weight=np.array(pw), pair_local=pair_local,
        seg_k=seg_k, seg_c=np.array(c), seg_rest=seg_rest, seg_ell=seg_ell,
        seg_delta=SLACK_WIDTH * seg_rest,
        seg_real=np.array(real, dtype=bool), seg_tendon=np.array(tendon, dtype=bool),
        tension=tension, node_scale=np.maximum(tension[node_muscle], 1e-12),
        gravity=np.zeros(3) if gravity is None else np.asarray(gravity, dtype=np.float64),
        fields=fset, drag=np.array(drag, dtype=np.float64))


def predicted_positions(model: LineModel, bone_T: np.ndarray) -> np.ndarray:
    """Predefined behaviour: each node the weighted blend of its rest position carried by
    its bones' current transforms. bone_T : (B, 4, 4). Returns (N, 3) m."""
    return kernels.carry_nodes(bone_T, model.pair_node, model.pair_bone, model.pair_weight,
                               model.pair_local, np.empty((model.n_nodes, 3)))


def regularisation(model: LineModel) -> float:
    """The Newton system's initial diagonal regularisation (N/m): tiny against the
    stiffest spring or heaviest node, so it only matters for singular systems."""
    return 1e-9 * (float(model.seg_k.max(initial=1.0)) + float(model.mass.max(initial=0.0)))


def minimise(model: LineModel, x0, free, pred, field_pose, tol, max_iter, inertia=None):
    """Newton minimisation of the line energy over the ``free`` nodes
    (:func:`.kernels.minimise`).

    x0 : (N, 3) start (fixed nodes already at their positions); pred : (N, 3)
    predefined positions (anchors); field_pose : (rot (F, 3, 3), centre (F, 3));
    inertia : optional (h, y, x_prev, u_prev) of one backward-Euler step.
    Returns (x (N, 3), iterations, residual per muscle (M,)).
    """
    fs = model.fields
    n = model.n_nodes
    if inertia is None:
        h, y, xp, up = 0.0, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((max(n - 1, 0), 3))
    else:
        h, y, xp, up = inertia
    rot, centre = field_pose
    return kernels.minimise(
        np.ascontiguousarray(x0, dtype=np.float64), np.ascontiguousarray(free), pred,
        model.seg_k, model.seg_ell, model.seg_delta, model.seg_c, model.mass, model.anchor,
        model.gravity, float(h), y, xp, up,
        np.ascontiguousarray(rot), np.ascontiguousarray(centre), fs.radii, fs.kernel_shape, fs.repel,
        fs.strength, fs.influence, fs.scale, fs.reach, fs.minor, fs.pair_field, fs.pair_seg,
        model.node_scale, model.adr, float(tol), int(max_iter), regularisation(model))
