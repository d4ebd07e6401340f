"""Action lines: mass-spring-damper chains relaxed by implicit integration (paper section 3.1).

All muscles of a scene are one chain array: ``N`` nodes concatenated, muscle
``m`` owning nodes ``adr[m] : adr[m] + num[m]``; the ``N - 1`` "segments"
join consecutive nodes, and those that straddle two muscles have zero
stiffness, so the whole scene is one block-tridiagonal (3x3 blocks) SPD system
solved by one banded Cholesky call (LAPACK ``dpbsv``, half-bandwidth 5).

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
below the tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dpbsv

from . import fields as fieldmod
from . import kernels

KD = 5                      # half-bandwidth of 3x3 block-tridiagonal, interleaved xyz
SEG_EPS = 1e-6              # m: regularises zero-length segments (coincident nodes)
SLACK_WIDTH = 1e-5          # x L0: springs go slack smoothly over this stretch


@dataclass
class LineModel:
    """Compiled action lines of a scene (immutable after compilation).

    N nodes, M muscles, P (node, bone) behaviour pairs.

    muscle_names : (M,) list
    adr, num : (M,) int            first node and node count per muscle
    node_muscle : (N,) int
    dynamic0 : (N,) bool           the scene's dynamic flags (run-time copy lives in the state)
    mass : (N,) float              kg
    anchor : (N,) float            N/m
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
    band_d: np.ndarray = field(repr=False, default=None)   # flat ab indices, (N, 6)
    band_o: np.ndarray = field(repr=False, default=None)   # flat ab indices, (N-1, 9)

    @property
    def n_nodes(self) -> int:
        return len(self.mass)

    def segments_of(self, m: int) -> np.ndarray:
        """Global segment indices of muscle ``m``."""
        return np.arange(self.adr[m], self.adr[m] + self.num[m] - 1)


_DU = np.array([(r, c) for r in range(3) for c in range(r, 3)])   # upper entries of a 3x3


def _band_indices(n_nodes: int):
    """Flat indices into the (KD+1, 3N) upper band storage for the D and O blocks."""
    ncol = 3 * n_nodes
    a = np.arange(n_nodes)[:, None]
    i = 3 * a + _DU[None, :, 0]
    j = 3 * a + _DU[None, :, 1]
    band_d = (KD + i - j) * ncol + j
    rc = np.array([(r, c) for r in range(3) for c in range(3)])
    a = np.arange(max(n_nodes - 1, 0))[:, None]
    i = 3 * a + rc[None, :, 0]
    j = 3 * (a + 1) + rc[None, :, 1]
    band_o = (KD + i - j) * ncol + j
    return band_d, band_o


def compile_lines(muscles, bone_index, bone_rest, gravity, field_specs) -> LineModel:
    """Compile muscle specs into a :class:`LineModel`.

    bone_rest : (B, 4, 4) bone transforms at the rest posture (root frame).
    """
    from .transforms import apply, invert

    adr, num, node_muscle = [], [], []
    dyn, mass, anchor, pos = [], [], [], []
    pn, pb, pw = [], [], []
    k, c, rest, real, tendon = [], [], [], [], []
    tension = []
    start = 0
    for m, spec in enumerate(muscles):
        n = len(spec.nodes)
        adr.append(start)
        num.append(n)
        for i, node in enumerate(spec.nodes):
            node_muscle.append(m)
            dyn.append(node.dynamic)
            mass.append(spec.node_mass)
            anchor.append(node.anchor)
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
    band_d, band_o = _band_indices(len(mass))
    return LineModel(
        muscle_names=[m.name for m in muscles], adr=adr, num=num, node_muscle=node_muscle,
        dynamic0=np.array(dyn, dtype=bool), mass=np.array(mass), anchor=np.array(anchor),
        pair_node=pair_node, pair_bone=pair_bone, pair_weight=np.array(pw), pair_local=pair_local,
        seg_k=seg_k, seg_c=np.array(c), seg_rest=seg_rest, seg_ell=seg_ell,
        seg_delta=SLACK_WIDTH * seg_rest,
        seg_real=np.array(real, dtype=bool), seg_tendon=np.array(tendon, dtype=bool),
        tension=tension, node_scale=np.maximum(tension[node_muscle], 1e-12),
        gravity=np.zeros(3) if gravity is None else np.asarray(gravity, dtype=np.float64),
        fields=fset, band_d=band_d, band_o=band_o)


def hinge(s, delta):
    """Tension-only spring law, smoothed over +-delta: returns (energy / k, force / k,
    stiffness / k) for stretch ``s = L - l`` (m). Zero below -delta, ``s`` above
    +delta, a quadratic blend between: C1 force, convex energy."""
    lo = s <= -delta
    hi = s >= delta
    w = s + delta
    d = np.maximum(delta, 1e-300)
    e = np.where(hi, 0.5 * s * s + delta * delta / 6.0, np.where(lo, 0.0, w ** 3 / (12.0 * d)))
    g = np.where(hi, s, np.where(lo, 0.0, w * w / (4.0 * d)))
    dg = np.where(hi, 1.0, np.where(lo, 0.0, w / (2.0 * d)))
    return e, g, dg


def predicted_positions(model: LineModel, bone_T: np.ndarray) -> np.ndarray:
    """Predefined behaviour: each node the weighted blend of its rest position carried by
    its bones' current transforms. bone_T : (B, 4, 4). Returns (N, 3) m."""
    if kernels.AVAILABLE:
        return kernels.carry_nodes(bone_T, model.pair_node, model.pair_bone, model.pair_weight,
                                   model.pair_local, np.empty((model.n_nodes, 3)))
    T = bone_T[model.pair_bone]
    carried = np.einsum("pij,pj->pi", T[:, :3, :3], model.pair_local) + T[:, :3, 3]
    carried *= model.pair_weight[:, None]
    out = np.zeros((model.n_nodes, 3))
    np.add.at(out, model.pair_node, carried)
    return out


@dataclass
class Inertia:
    """Backward-Euler terms of one dynamic step of length h (s)."""

    h: float
    y: np.ndarray            # (N, 3) x_n + h v_n
    x_prev: np.ndarray       # (N, 3) x_n
    u_prev: np.ndarray       # (N-1, 3) segment directions at x_n (dampers act along them)


@dataclass
class Terms:
    """Energy, gradient (N, 3) and Hessian blocks: diagonal D (N, 3, 3), upper O (N-1, 3, 3)."""

    energy: float
    grad: np.ndarray
    diag: np.ndarray
    off: np.ndarray
    neg_diag: np.ndarray | None = None     # negative curvature of fields, kept apart
    neg_off: np.ndarray | None = None


def evaluate(model: LineModel, x, pred, field_pose, inertia: Inertia | None = None) -> Terms:
    """Total energy of all lines at positions ``x`` (N, 3) with its gradient and
    projected Hessian. ``pred`` (N, 3) predefined positions; ``field_pose`` from
    :func:`.fields.pose_fields`."""
    n = model.n_nodes
    d = x[1:] - x[:-1]
    L = np.sqrt(np.einsum("ij,ij->i", d, d) + SEG_EPS * SEG_EPS)
    u = d / L[:, None]
    e_s, g_s, dg_s = hinge(L - model.seg_ell, model.seg_delta)
    f = model.seg_k * g_s                          # tension (N), 0 across boundaries
    energy = float(np.dot(model.seg_k, e_s))
    fs = f[:, None] * u                            # force on node b pulling toward a
    grad = np.zeros((n, 3))
    grad[:-1] -= fs
    grad[1:] += fs
    trans = f / L                                  # transverse stiffness (tension / length)
    axial = model.seg_k * dg_s
    uu = u[:, :, None] * u[:, None, :]
    hs = (axial - trans)[:, None, None] * uu + trans[:, None, None] * np.eye(3)
    if inertia is not None and np.any(model.seg_c):
        # dampers along the start-of-step direction: c/(2h) (u.(dx_b - dx_a))^2
        dd = (x[1:] - inertia.x_prev[1:]) - (x[:-1] - inertia.x_prev[:-1])
        up = inertia.u_prev
        rate = np.einsum("ij,ij->i", up, dd) * model.seg_c / inertia.h
        energy += 0.5 * float(np.dot(rate, np.einsum("ij,ij->i", up, dd)))
        fd = rate[:, None] * up
        grad[:-1] -= fd
        grad[1:] += fd
        hs = hs + (model.seg_c / inertia.h)[:, None, None] * (up[:, :, None] * up[:, None, :])
    diag = np.zeros((n, 3, 3))
    diag[:-1] += hs
    diag[1:] += hs
    off = -hs
    # gravity and anchors
    if model.gravity.any():
        energy -= float(np.dot(model.mass, x @ model.gravity))
        grad -= model.mass[:, None] * model.gravity
    if model.anchor.any():
        da = x - pred
        energy += 0.5 * float(np.dot(model.anchor, np.einsum("ij,ij->i", da, da)))
        grad += model.anchor[:, None] * da
        diag += model.anchor[:, None, None] * np.eye(3)
    if inertia is not None:
        w = model.mass / (inertia.h * inertia.h)
        dy = x - inertia.y
        energy += 0.5 * float(np.dot(w, np.einsum("ij,ij->i", dy, dy)))
        grad += w[:, None] * dy
        diag += w[:, None, None] * np.eye(3)
    neg_diag = neg_off = None
    if model.fields.n:
        fe, si, t, fg, fh, fn, slide = fieldmod.field_terms(model.fields, field_pose[0],
                                                            field_pose[1], x)
        if si is not None:
            energy += fe
            wa, wb = 1.0 - t, t
            np.add.at(grad, si, wa[:, None] * fg)
            np.add.at(grad, si + 1, wb[:, None] * fg)
            np.add.at(diag, si, (wa * wa)[:, None, None] * fh)
            np.add.at(diag, si + 1, (wb * wb)[:, None, None] * fh)
            np.add.at(off, si, (wa * wb)[:, None, None] * fh)
            c, va, vb = slide
            cp, cn = np.maximum(c, 0.0), np.minimum(c, 0.0)
            aa = va[:, :, None] * va[:, None, :]
            bb = vb[:, :, None] * vb[:, None, :]
            ab = va[:, :, None] * vb[:, None, :]
            np.add.at(diag, si, cp[:, None, None] * aa)
            np.add.at(diag, si + 1, cp[:, None, None] * bb)
            np.add.at(off, si, cp[:, None, None] * ab)
            if fn.any() or cn.any():
                neg_diag, neg_off = np.zeros_like(diag), np.zeros_like(off)
                np.add.at(neg_diag, si, (wa * wa)[:, None, None] * fn + cn[:, None, None] * aa)
                np.add.at(neg_diag, si + 1, (wb * wb)[:, None, None] * fn + cn[:, None, None] * bb)
                np.add.at(neg_off, si, (wa * wb)[:, None, None] * fn + cn[:, None, None] * ab)
    return Terms(energy, grad, diag, off, neg_diag, neg_off)


def _solve(model: LineModel, terms: Terms, free: np.ndarray, reg: np.ndarray) -> np.ndarray:
    """Newton step: solve H dx = -g over the free nodes (fixed nodes get dx = 0).

    H is first the exact Hessian (with the fields' negative curvature); if that is
    not positive definite (a line bent over a wall at a single node is laterally
    unstable), the exact Hessian shifted by a fraction of its largest negative
    curvature; last, the projected one, which always is."""
    if terms.neg_diag is not None:
        nu = max(float(-np.diagonal(terms.neg_diag, axis1=1, axis2=2).min()), 0.0)
        for share in (0.0, 0.03, 0.1, 0.3, 1.0):
            dx = _solve_with(model, terms.grad, terms.diag + terms.neg_diag,
                             terms.off + terms.neg_off, free, reg + share * nu)
            if dx is not None:
                return dx
    dx = _solve_with(model, terms.grad, terms.diag, terms.off, free, reg)
    return np.zeros_like(terms.grad) if dx is None else dx


def _solve_with(model, grad, diag, off, free, reg):
    n = model.n_nodes
    diag = diag + reg[:, None, None] * np.eye(3)
    fixed = ~free
    if fixed.any():
        diag[fixed] = np.eye(3)
        cut = fixed[:-1] | fixed[1:]
        off = off.copy()
        off[cut] = 0.0
    ab = np.zeros((KD + 1, 3 * n))
    flat = ab.reshape(-1)
    flat[model.band_d] = diag[:, _DU[:, 0], _DU[:, 1]]
    flat[model.band_o] = off.reshape(-1, 9)
    rhs = -np.where(free[:, None], grad, 0.0).reshape(-1, 1)
    _, dx, info = dpbsv(ab, rhs, lower=0, overwrite_ab=1, overwrite_b=1)
    if info != 0 or not np.isfinite(dx).all():
        return None
    return dx.reshape(n, 3)


def residual_per_muscle(model: LineModel, grad, free) -> np.ndarray:
    """Largest net force on a free node of each muscle over its pretension, (M,)."""
    r = np.where(free, np.sqrt(np.einsum("ij,ij->i", grad, grad)) / model.node_scale, 0.0)
    return np.maximum.reduceat(r, model.adr)


_NO_INERTIA = None


def minimise(model: LineModel, x0, free, pred, field_pose, tol, max_iter,
             inertia: Inertia | None = None, reference: bool = False):
    """Newton minimisation of the line energy over the free nodes.

    x0 : (N, 3) start (fixed nodes already at their positions). Returns
    (x (N, 3), iterations, residual per muscle (M,)). Never returns non-finite
    positions: a step that would produce them is refused.

    Runs the compiled kernel (:mod:`.kernels`) when numba is there, else (or with
    ``reference=True``) the numpy reference below; both do the same arithmetic.
    """
    if kernels.AVAILABLE and not reference:
        return _minimise_kernel(model, x0, free, pred, field_pose, tol, max_iter, inertia)
    return minimise_reference(model, x0, free, pred, field_pose, tol, max_iter, inertia)


def _minimise_kernel(model, x0, free, pred, field_pose, tol, max_iter, inertia):
    global _NO_INERTIA
    fs = model.fields
    n = model.n_nodes
    if inertia is None:
        if _NO_INERTIA is None or _NO_INERTIA[1].shape[0] != n:
            _NO_INERTIA = (0.0, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((max(n - 1, 0), 3)))
        h, y, xp, up = _NO_INERTIA
    else:
        h, y, xp, up = inertia.h, inertia.y, inertia.x_prev, inertia.u_prev
    rot, centre = field_pose
    reg = 1e-9 * (model.seg_k.max(initial=1.0) + model.mass.max(initial=0.0))
    return kernels.minimise(
        np.ascontiguousarray(x0, dtype=np.float64), np.ascontiguousarray(free), pred,
        model.seg_k, model.seg_ell, model.seg_delta, model.seg_c, model.mass, model.anchor, model.gravity,
        float(h), y, xp, up,
        np.ascontiguousarray(rot), np.ascontiguousarray(centre), fs.radii, fs.shape, fs.repel,
        fs.strength, fs.influence, fs.scale, fs.reach, fs.minor, fs.pair_field, fs.pair_seg,
        model.node_scale, model.adr, float(tol), int(max_iter), float(reg))


def minimise_reference(model: LineModel, x0, free, pred, field_pose, tol, max_iter,
                       inertia: Inertia | None = None):
    """The numpy reference of :func:`minimise` (same arguments and results)."""
    x = x0
    terms = evaluate(model, x, pred, field_pose, inertia)
    reg = 1e-9 * (model.seg_k.max(initial=1.0) + model.mass.max(initial=0.0))
    reg = np.full(model.n_nodes, reg)
    it = 0
    res = residual_per_muscle(model, terms.grad, free)
    while it < max_iter and res.max(initial=0.0) > tol:
        it += 1
        dx = _solve(model, terms, free, reg)
        slope = float(np.einsum("ij,ij->", terms.grad, dx))
        alpha, accepted = 1.0, False
        for _ in range(12):
            trial = x + alpha * dx
            new = evaluate(model, trial, pred, field_pose, inertia)
            if np.isfinite(new.energy) and new.energy <= terms.energy + 1e-4 * alpha * slope \
                    + 1e-12 * abs(terms.energy):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            reg *= 10.0                     # behave more like gradient descent next time
            if reg[0] > 1e12:
                break
            continue
        x, terms = trial, new
        res = residual_per_muscle(model, terms.grad, free)
    return x, it, res
