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

Hessians are the analytic ones, projected to positive semidefinite (the
negative curvature of a wall is dropped) so the banded system stays SPD:
in the local frame every field Hessian has the form
``alpha (I - n n^T) + gamma n n^T`` and projection clips ``alpha`` and ``gamma`` at 0.

A node exactly at a centre (``|q| < 1e-9``) is pushed along the field's
shortest axis: the direction is defined, not an accident of rounding.
A bounding-sphere test per (field, segment) pair skips pairs that cannot
touch, so a field that cannot reach a muscle costs one vectorised test.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ELLIPSOID, METABALL, CAPSULE = 0, 1, 2
SHAPE_CODE = {"ellipsoid": ELLIPSOID, "metaball": METABALL, "capsule": CAPSULE}
_CENTRE_EPS = 1e-9


@dataclass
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
    return FieldSet([s.name for s in specs], bone, local, radii, shape, repel, strength,
                    influence, scale, reach, minor, pair_field, pair_seg)


def pose_fields(fields: FieldSet, bone_T: np.ndarray):
    """Field frames in the root frame: rotation (F, 3, 3), centre (F, 3)."""
    world = bone_T[fields.bone] @ fields.local
    return world[:, :3, :3], world[:, :3, 3]


def _wall(repel: bool, d, h):
    """Energy profile Phi(d) with its first two derivatives for a wall; d = distance outside (m)."""
    if repel:                               # 1/2 (h - d)^2 on d < h
        live = d < h
        gap = np.where(live, h - d, 0.0)
        return 0.5 * gap * gap, -gap, live.astype(np.float64)
    # attract: -h^2/6 (1 - d^2/h^2)^3 on 0 < d < h, 0 beyond, -h^2/6 inside
    # (0 beyond the reach, so skipping a far pair changes nothing)
    u = np.clip(d / h, 0.0, 1.0)
    one = 1.0 - u * u
    return -h * h / 6.0 * one ** 3, d * one * one * (d > 0), (one * one - 4.0 * u * u * one) * (d > 0)


def field_terms(fields: FieldSet, rot, centre, x):
    """Energy, gradient and projected Hessian blocks of all fields on all segments.

    x : (N, 3) node positions (m). rot, centre : from :func:`pose_fields`.
    Returns (energy float, seg (K,) int, t (K,), grad (K, 3), hess (K, 3, 3),
    neg (K, 3, 3), slide) for the K active pairs; the point of the segment at
    parameter t gets ``grad`` and the PSD Hessian ``hess``; ``neg`` is the
    negative-semidefinite rest of the fixed-point Hessian; ``slide = (c (K,),
    wa (K, 3), wb (K, 3))`` the sliding term ``c w w^T`` on the node pair. ``seg`` is
    None when no pair is within reach.
    """
    if fields.pair_seg.size == 0:
        return 0.0, None, None, None, None, None, None
    fi, si = fields.pair_field, fields.pair_seg
    a, b = x[si], x[si + 1]
    # bounding-sphere test in the world frame (closest point of segment to centre)
    ca = a - centre[fi]
    ab = b - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    t0 = np.clip(-np.einsum("ij,ij->i", ca, ab) / np.maximum(ab2, 1e-300), 0.0, 1.0)
    close = ca + t0[:, None] * ab
    near = np.einsum("ij,ij->i", close, close) <= fields.reach[fi] ** 2
    if not near.any():
        return 0.0, None, None, None, None, None, None
    idx = np.flatnonzero(near)
    fi, si = fi[idx], si[idx]
    R = rot[fi]
    pa = np.einsum("kji,kj->ki", R, ca[idx])            # local frame, m
    pb = pa + np.einsum("kji,kj->ki", R, ab[idx])
    energy = 0.0
    out_t = np.empty(len(fi))
    out_g = np.empty((len(fi), 3))
    out_h = np.empty((len(fi), 3, 3))
    out_n = np.empty((len(fi), 3, 3))
    out_c = np.empty(len(fi))
    out_wa = np.empty((len(fi), 3))
    out_wb = np.empty((len(fi), 3))
    shape = fields.shape[fi]
    codes = np.unique(shape).tolist()
    for code in codes:
        sel = slice(None) if len(codes) == 1 else np.flatnonzero(shape == code)
        e, t, g, hh, hn, c, wa, wb = _shape_terms(fields, code, fi[sel], R[sel], pa[sel], pb[sel])
        energy += e
        out_t[sel], out_g[sel], out_h[sel], out_n[sel] = t, g, hh, hn
        out_c[sel], out_wa[sel], out_wb[sel] = c, wa, wb
    return energy, si, out_t, out_g, out_h, out_n, (out_c, out_wa, out_wb)


def _shape_terms(fields: FieldSet, code, fi, R, pa, pb):
    """Terms of the pairs of one shape: (energy, t, grad (K, 3), hess, neg (K, 3, 3))."""
    radii = fields.radii[fi]
    k, h, s, repel = fields.strength[fi], fields.influence[fi], fields.scale[fi], fields.repel[fi]
    if code == CAPSULE:
        inv = np.repeat(1.0 / radii[:, :1], 3, axis=1)
        t, axial = _segment_axis_closest(pa, pb, radii[:, 2])
        q = (pa + t[:, None] * (pb - pa)) * inv
        q[:, 2] -= axial * inv[:, 0]                    # from the closest axis point
    else:
        inv = 1.0 / radii
        qa, dq = pa * inv, (pb - pa) * inv
        dq2 = np.einsum("ij,ij->i", dq, dq)
        t = np.clip(-np.einsum("ij,ij->i", qa, dq) / np.maximum(dq2, 1e-300), 0.0, 1.0)
        q = qa + t[:, None] * dq
    rho = np.sqrt(np.einsum("ij,ij->i", q, q))
    at_centre = rho < _CENTRE_EPS
    if at_centre.any():                                 # a defined push, see centre_direction
        c = np.flatnonzero(at_centre)
        for i in c.tolist():
            q[i] = centre_direction(fields.minor[fi[i]], (pb[i] - pa[i]) * inv[i],
                                    code == CAPSULE) * _CENTRE_EPS
        rho[at_centre] = _CENTRE_EPS
    n = q / rho[:, None]                                # unit direction in scaled space
    if code == METABALL:
        rr = 1.0 + h / s
        one = np.maximum(1.0 - (rho / rr) ** 2, 0.0)
        sign = np.where(repel, 0.5, -0.5) * k * s * s
        e = sign * one ** 3
        alpha = sign * (-3.0 * one * one) * 2.0 / (rr * rr)     # dE/du * du/d(rho^2) * 2
        gamma = alpha + sign * (6.0 * one) * 4.0 * rho * rho / rr ** 4
        dE = alpha * rho
    else:
        e, dE, gamma = np.zeros(len(fi)), np.zeros(len(fi)), np.zeros(len(fi))
        d = s * (rho - 1.0)
        for flag in (True, False):
            m = repel == flag
            if m.any():
                pe, p1, p2 = _wall(flag, d[m], h[m])
                e[m], dE[m], gamma[m] = k[m] * pe, k[m] * p1 * s[m], k[m] * p2 * s[m] ** 2
        alpha = dE / rho
    m = R * inv[:, None, :]                             # R diag(inv): scaled -> world
    mn = np.einsum("kij,kj->ki", m, n)
    grad = mn * dE[:, None]
    gamma = np.maximum(gamma, 0.0)                      # PSD projection along n
    mm = np.einsum("kij,klj->kil", m, m)
    if code == CAPSULE:                                 # no curvature along the axis inside
        inner = (np.abs(q[:, 2]) < 1e-12) * inv[:, 0] ** 2
        z = R[:, :, 2]
        mm = mm - inner[:, None, None] * z[:, :, None] * z[:, None, :]
    across = mm - mn[:, :, None] * mn[:, None, :]       # the (I - n n^T) part, in x
    hess = gamma[:, None, None] * mn[:, :, None] * mn[:, None, :] \
        + np.maximum(alpha, 0.0)[:, None, None] * across
    # the negative curvature of a wall is kept apart: the solver adds it when the
    # whole system stays positive definite (fast convergence when wrapping) and
    # drops it otherwise
    neg = np.minimum(alpha, 0.0)[:, None, None] * across
    # the closest point slides along the segment as the nodes move: with
    # c = -alpha / |dq|^2 and W_a = S^T((1 - t) dq - q), W_b = S^T(t dq + q)
    # (S: world -> scaled), the exact Hessian gains c W W^T on the node pair
    sl = inv.copy()
    if code == CAPSULE:
        straight = np.abs(q[:, 2]) < 1e-12               # contact on the straight part
        sl[:, 2] = 0.0
    else:
        straight = np.ones(len(fi), dtype=bool)
    dqs = (pb - pa) * sl
    dq2 = np.einsum("ij,ij->i", dqs, dqs)
    live = straight & (t > 0.0) & (t < 1.0) & (dq2 > 1e-300)
    c = np.where(live, -alpha / np.maximum(dq2, 1e-300), 0.0)
    wa = np.einsum("kij,kj->ki", R, sl * ((1.0 - t)[:, None] * dqs - q))
    wb = np.einsum("kij,kj->ki", R, sl * (t[:, None] * dqs + q))
    return float(e.sum()), t, grad, hess, neg, c, wa, wb


def centre_direction(minor, seg, capsule):
    """Push direction (scaled local frame, unit) for a segment through a field's centre.

    Perpendicular to the segment ``seg`` (and, for a capsule, to its axis z): the
    field's shortest axis ``minor`` with the segment's component removed, or, if the
    segment runs along that axis, the next local axis. A pure function of the
    field and the segment direction, so the choice is the same every time.
    """
    d = np.asarray(seg, dtype=np.float64)
    nd = np.linalg.norm(d)
    d = d / nd if nd > 0 else d
    candidates = [np.asarray(minor, dtype=np.float64)] + [np.eye(3)[k] for k in range(3)]
    for e in candidates:
        v = e - np.dot(e, d) * d
        if capsule:
            v = v.copy()
            v[2] = 0.0
            v = v - np.dot(v, d) * d if abs(d[2]) < 1.0 - 1e-12 else v
        nv = np.linalg.norm(v)
        if nv > 1e-6:
            return v / nv
    return np.asarray(minor, dtype=np.float64)


def _segment_axis_closest(pa, pb, half):
    """Closest points between node segments pa->pb and the axis segment z in [-half, half].

    pa, pb : (K, 3) local coordinates. Returns (t on the node segment, u = axial coordinate).
    Standard clamped two-segment solution (Ericson, Real-Time Collision Detection 5.1.9).
    """
    d1 = pb - pa
    r = pa.copy()
    r[:, 2] += half                                      # axis segment starts at -half
    a = np.einsum("ij,ij->i", d1, d1)
    ee = 4.0 * half * half                               # d2 . d2 with d2 = (0, 0, 2 half)
    f = r[:, 2] * 2.0 * half                             # d2 . r
    c = np.einsum("ij,ij->i", d1, r)
    b = d1[:, 2] * 2.0 * half                            # d1 . d2
    denom = a * ee - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(denom > 1e-300, np.clip((b * f - c * ee) / denom, 0.0, 1.0), 0.0)
        s = (b * t + f) / np.maximum(ee, 1e-300)
        s_cl = np.clip(s, 0.0, 1.0)
        t = np.where(s_cl != s, np.clip((b * s_cl - c) / np.maximum(a, 1e-300), 0.0, 1.0), t)
    # axial coordinate of the closest axis point for the final t
    z = pa[:, 2] + t * d1[:, 2]
    u = np.clip(z, -half, half)
    return t, u
