"""The numerical kernels of the core: each formula of the action line, once.

Energy, gradient and Hessian blocks of springs (tension-only hinge), dampers,
gravity, anchors, backward-Euler inertia and force fields; the block-tridiagonal
Cholesky (3x3 blocks) of the Newton system; the Newton loop with its line
search; forward kinematics, carried nodes and field poses; and
:func:`line_update`, which runs all of it for one posture of a whole scene in
one call. Mesh deformation and mesh volumes are here too.

Each is written once, as plain loops over flat arrays. With numba installed they
are compiled (``numba.njit``, cached on disk); without it -- or with the
environment variable ``MUSCLE_ROS_NO_NUMBA=1`` set before import -- the very
same functions run as ordinary Python: slower, identical arithmetic. There is
no second derivation to keep in step; the tests check these functions against
finite differences, LAPACK and hand-written kinematics instead.
"""
from __future__ import annotations

import math
import os

import numpy as np

_DISABLED = os.environ.get("MUSCLE_ROS_NO_NUMBA", "").strip() not in ("", "0")
try:
    if _DISABLED:
        raise ImportError("disabled by MUSCLE_ROS_NO_NUMBA")
    import numba
    njit = numba.njit(cache=True, fastmath=False, nogil=True)
    AVAILABLE = True
except ImportError:          # the same source runs as plain Python
    AVAILABLE = False

    def njit(f):
        return f

SEG_EPS = 1e-6              # m: regularises zero-length segments (coincident nodes)
CENTRE_EPS = 1e-9           # scaled radius below which a node is "at" a field's centre
ELLIPSOID, METABALL, CAPSULE = 0, 1, 2            # field shape codes
SIDE_STRIDE = 4             # a field's kernel code is shape + SIDE_STRIDE * side (0: all)
SIDE_ROUND = 0.1            # rounding of a one-sided field's edge, in scaled radius
REVOLUTE, PRISMATIC, FIXED = 0, 1, 2              # joint kind codes
MAX_COORDINATE = 1e6        # m: a posture that puts a node farther away is refused
ARMIJO = 1e-4               # sufficient-decrease constant of the line search
LINE_SEARCH_STEPS = 12      # halvings of the step before a Newton step is refused
REG_GROWTH, REG_MAX = 10.0, 1e12    # regularisation growth (refused or cut step) and its
                                    # cap: past it a refused step stops the muscle
SHIFTS = (0.0, 0.03, 0.1, 0.3, 1.0)  # fractions of the negative curvature tried as shifts
DAMP_BELOW = 0.125          # a step accepted at this fraction or less damps the next one


@njit
def _wall(repel, d, h):
    """Wall profile Phi(d), Phi'(d), Phi''(d) for d = distance outside (m), h = influence.

    repel: ``1/2 (h - d)^2`` on d < h, else 0 (a penalty wall with a margin, C1);
    attract: ``-h^2/6 (1 - d^2/h^2)^3`` on 0 < d < h, 0 beyond, ``-h^2/6`` inside."""
    if repel:
        if d < h:
            gap = h - d
            return 0.5 * gap * gap, -gap, 1.0
        return 0.0, 0.0, 0.0
    u = d / h
    if u < 0.0:
        u = 0.0
    if u > 1.0:
        u = 1.0
    one = 1.0 - u * u
    e = -h * h / 6.0 * one * one * one
    if d > 0.0:
        return e, d * one * one, one * one - 4.0 * u * u * one
    return e, 0.0, 0.0


@njit
def _hinge(s, delta):
    """Tension-only spring law, smoothed over +-delta: (energy / k, force / k,
    stiffness / k) for stretch ``s = L - l`` (m). Zero below -delta, ``s`` above
    +delta, a quadratic blend between: C1 force, convex energy."""
    if s >= delta:
        return 0.5 * s * s + delta * delta / 6.0, s, 1.0
    if s <= -delta:
        return 0.0, 0.0, 0.0
    w = s + delta
    d = max(delta, 1e-300)
    return w * w * w / (12.0 * d), w * w / (4.0 * d), w / (2.0 * d)


@njit
def _axis_closest(pa, pb, half):
    """Closest point parameter t on segment pa->pb to the axis segment z in [-half, half]."""
    d1x, d1y, d1z = pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]
    rx, ry, rz = pa[0], pa[1], pa[2] + half
    a = d1x * d1x + d1y * d1y + d1z * d1z
    ee = 4.0 * half * half
    f = rz * 2.0 * half
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1z * 2.0 * half
    denom = a * ee - b * b
    t = 0.0
    if denom > 1e-300:
        t = min(max((b * f - c * ee) / denom, 0.0), 1.0)
    s = (b * t + f) / max(ee, 1e-300)
    s_cl = min(max(s, 0.0), 1.0)
    if s_cl != s:
        t = min(max((b * s_cl - c) / max(a, 1e-300), 0.0), 1.0)
    z = pa[2] + t * d1z
    u = min(max(z, -half), half)
    return t, u


SCRATCH = 64               # floats of the small work vectors of one energy evaluation


@njit
def terms(x, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity,
          h, y, x_prev, u_prev,
          rot, centre, radii, shape, repel, strength, influence, scale, reach, minor,
          pair_field, pair_seg,
          grad, diag, off, ndiag, noff):
    """Energy of all lines at x; fills grad (N,3), diag (N,3,3), off (N-1,3,3) and the
    fields' negative curvature ndiag/noff. h > 0 adds backward-Euler inertia and
    dampers. Returns (energy, has_negative_curvature)."""
    n = x.shape[0]
    return _terms(x, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity, h, y,
                  x_prev, u_prev, rot, centre, radii, shape, repel, strength, influence,
                  scale, reach, minor, pair_field, pair_seg, grad, diag, off, ndiag, noff,
                  np.empty(SCRATCH), np.zeros(n, dtype=np.intp), np.ones(1, dtype=np.bool_),
                  np.zeros(1))


@njit
def _terms(x, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity,
          h, y, x_prev, u_prev,
          rot, centre, radii, shape, repel, strength, influence, scale, reach, minor,
          pair_field, pair_seg,
          grad, diag, off, ndiag, noff, scratch, node_muscle, active, e_muscle):
    """Energy of the ``active`` (M,) muscles' lines at x (``node_muscle`` (N,): each
    node's muscle); fills grad (N,3), diag (N,3,3), off (N-1,3,3) and the fields'
    negative curvature ndiag/noff (zero on inactive muscles' nodes) and each active
    muscle's energy ``e_muscle`` (M,). h > 0 adds backward-Euler inertia and
    dampers. Returns (energy of the active muscles, has_negative_curvature)."""
    n = x.shape[0]
    fields_on = pair_seg.shape[0] > 0
    for a in range(n):           # only the active muscles' rows: the others keep theirs
        if active[node_muscle[a]]:
            for i in range(3):
                grad[a, i] = 0.0
                for j in range(3):
                    diag[a, i, j] = 0.0
                    if fields_on:
                        ndiag[a, i, j] = 0.0
                    if a < n - 1:
                        off[a, i, j] = 0.0
                        if fields_on:
                            noff[a, i, j] = 0.0
    for mu in range(e_muscle.shape[0]):
        if active[mu]:
            e_muscle[mu] = 0.0
    hs = scratch[54:63].reshape((3, 3))
    for s in range(n - 1):
        k = seg_k[s]
        c = seg_c[s] if h > 0.0 else 0.0
        if k == 0.0 and c == 0.0:
            continue
        mu = node_muscle[s]
        if not active[mu]:
            continue
        energy = 0.0
        dx0 = x[s + 1, 0] - x[s, 0]
        dx1 = x[s + 1, 1] - x[s, 1]
        dx2 = x[s + 1, 2] - x[s, 2]
        L = math.sqrt(dx0 * dx0 + dx1 * dx1 + dx2 * dx2 + SEG_EPS * SEG_EPS)
        u0, u1, u2 = dx0 / L, dx1 / L, dx2 / L
        e_s, g_s, dg_s = _hinge(L - seg_ell[s], seg_delta[s])   # tension only
        f = k * g_s
        energy += k * e_s
        trans = f / L
        ka = k * dg_s
        u = (u0, u1, u2)
        for i in range(3):
            g = f * u[i]
            grad[s, i] -= g
            grad[s + 1, i] += g
            for j in range(3):
                hs[i, j] = (ka - trans) * u[i] * u[j] + (trans if i == j else 0.0)
        if c > 0.0:
            up0, up1, up2 = u_prev[s, 0], u_prev[s, 1], u_prev[s, 2]
            ddot = (up0 * ((x[s + 1, 0] - x_prev[s + 1, 0]) - (x[s, 0] - x_prev[s, 0]))
                    + up1 * ((x[s + 1, 1] - x_prev[s + 1, 1]) - (x[s, 1] - x_prev[s, 1]))
                    + up2 * ((x[s + 1, 2] - x_prev[s + 1, 2]) - (x[s, 2] - x_prev[s, 2])))
            rate = ddot * c / h
            energy += 0.5 * rate * ddot
            up = (up0, up1, up2)
            for i in range(3):
                grad[s, i] -= rate * up[i]
                grad[s + 1, i] += rate * up[i]
                for j in range(3):
                    hs[i, j] += c / h * up[i] * up[j]
        for i in range(3):
            for j in range(3):
                diag[s, i, j] += hs[i, j]
                diag[s + 1, i, j] += hs[i, j]
                off[s, i, j] -= hs[i, j]
        e_muscle[mu] += energy
    gravity_on = gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0
    for a in range(n):
        mu = node_muscle[a]
        if not active[mu]:
            continue
        energy = 0.0
        if gravity_on:
            m = mass[a]
            energy -= m * (x[a, 0] * gravity[0] + x[a, 1] * gravity[1] + x[a, 2] * gravity[2])
            for i in range(3):
                grad[a, i] -= m * gravity[i]
        ka = anchor[a]
        if ka > 0.0:
            for i in range(3):
                d = x[a, i] - pred[a, i]
                energy += 0.5 * ka * d * d
                grad[a, i] += ka * d
                diag[a, i, i] += ka
        if h > 0.0:
            w = mass[a] / (h * h)
            for i in range(3):
                d = x[a, i] - y[a, i]
                energy += 0.5 * w * d * d
                grad[a, i] += w * d
                diag[a, i, i] += w
        e_muscle[mu] += energy
    has_neg = False
    if fields_on:
        _fields(x, rot, centre, radii, shape, repel, strength, influence, scale,
                reach, minor, pair_field, pair_seg, grad, diag, off, ndiag, noff,
                scratch, node_muscle, active, e_muscle)
        for a in range(ndiag.shape[0]):
            if active[node_muscle[a]] and (ndiag[a, 0, 0] != 0.0 or ndiag[a, 1, 1] != 0.0
                                           or ndiag[a, 2, 2] != 0.0):
                has_neg = True
                break
    energy = 0.0
    for mu in range(e_muscle.shape[0]):
        if active[mu]:
            energy += e_muscle[mu]
    return energy, has_neg


@njit
def _centre_direction(minor, s0, s1, s2, inv, capsule, out):
    """Push direction (scaled local frame, unit) for a segment through a field's centre:
    perpendicular to the segment (s0, s1, s2) (and, for a capsule, to its axis z) --
    the field's shortest axis ``minor`` with the segment's component removed, or, if
    the segment runs along it, the next local axis. A pure function of the field and
    the segment direction, so the choice is the same every time. Writes ``out``."""
    d0, d1, d2 = s0 * inv[0], s1 * inv[1], s2 * inv[2]
    nd = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if nd > 0.0:
        d0, d1, d2 = d0 / nd, d1 / nd, d2 / nd
    for c in range(4):
        if c == 0:
            e0, e1, e2 = minor[0], minor[1], minor[2]
        else:
            e0, e1, e2 = (1.0 if c == 1 else 0.0), (1.0 if c == 2 else 0.0), \
                (1.0 if c == 3 else 0.0)
        dot = e0 * d0 + e1 * d1 + e2 * d2
        v0, v1, v2 = e0 - dot * d0, e1 - dot * d1, e2 - dot * d2
        if capsule:
            v2 = 0.0
            if abs(d2) < 1.0 - 1e-12:
                dot = v0 * d0 + v1 * d1 + v2 * d2
                v0, v1, v2 = v0 - dot * d0, v1 - dot * d1, v2 - dot * d2
        nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if nv > 1e-6:
            out[0], out[1], out[2] = v0 / nv, v1 / nv, v2 / nv
            return
    out[0], out[1], out[2] = minor[0], minor[1], minor[2]


@njit
def _smax(a, b):
    """Smooth maximum of a and b, rounded over |a - b| < SIDE_ROUND: (value, its
    derivative in a (that in b is 1 minus it), its second derivative in a - b). C1 and
    convex; exactly max(a, b) outside the rounding."""
    dd = a - b
    if dd >= SIDE_ROUND:
        return a, 1.0, 0.0
    if dd <= -SIDE_ROUND:
        return b, 0.0, 0.0
    return (0.5 * (a + b) + dd * dd / (4.0 * SIDE_ROUND) + 0.25 * SIDE_ROUND,
            0.5 + dd / (2.0 * SIDE_ROUND), 0.5 / SIDE_ROUND)


@njit
def _side_point(pa, pb, inv, half, capsule, ax, sgn, t, q, sl):
    """The scaled point q(t) (written to ``q``) of the local segment pa->pb and the
    scale ``sl`` of its world derivative (a capsule's axial component does not count
    along its straight part); returns (D, dD/dt, smax weight a, smax curvature) of the
    one-sided distance ``D = smax(rho - 1, -u)``, u = sgn q[ax]."""
    for i in range(3):
        q[i] = (pa[i] + t * (pb[i] - pa[i])) * inv[i]
        sl[i] = inv[i]
    if capsule:
        z = pa[2] + t * (pb[2] - pa[2])
        zc = min(max(z, -half), half)
        q[2] = (z - zc) * inv[2]
        if z == zc:
            sl[2] = 0.0
    rho = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    drho = 0.0
    if rho > 0.0:
        for i in range(3):
            drho += q[i] * (pb[i] - pa[i]) * sl[i]
        drho /= rho
    u = sgn * q[ax]
    du = sgn * (pb[ax] - pa[ax]) * inv[ax]
    dv, a, c2 = _smax(rho - 1.0, -u)
    return dv, a * drho - (1.0 - a) * du, a, c2


@njit
def _one_sided(x, s, f, side, code, pa, pb, inv, rot, radii, repel, strength, influence,
               scale, grad, diag, off, ndiag, noff, work, e_muscle, mu):
    """A one-sided field on segment s: the wall of the allowed half of the shape only --
    the shape cut by the plane through its centre across the side's axis, its edge
    rounded (:func:`_smax`): ``D = smax(rho - 1, -u)`` (scaled; u the signed coordinate
    on the side's axis), ``E = k Phi(s D)`` at the segment's point of least D. D is
    convex along the segment (a smooth max of convex functions), so that point is
    unique (found by bisection on dD/dt); E is the largest pointwise energy on the
    segment and its gradient at that fixed point is exact (envelope theorem). Hessian:
    ``k (Phi'' s^2 gD gD^T + Phi' s H_D)`` at the fixed point (the part of the sign of
    Phi' kept with the negative curvature)."""
    q, sl, gq, v = work[0:3], work[3:6], work[6:9], work[9:12]
    mm = work[12:21].reshape((3, 3))
    hq = work[21:30].reshape((3, 3))
    capsule = code == CAPSULE
    ax = (side - 1) // 2
    sgn = 1.0 if (side - 1) % 2 == 0 else -1.0
    half = radii[f, 2]
    for i in range(3):
        inv[i] = 1.0 / radii[f, 0] if capsule else 1.0 / radii[f, i]
    d0, g0, a, c2 = _side_point(pa, pb, inv, half, capsule, ax, sgn, 0.0, q, sl)
    d1, g1, a, c2 = _side_point(pa, pb, inv, half, capsule, ax, sgn, 1.0, q, sl)
    if g0 >= 0.0:
        t = 0.0
    elif g1 <= 0.0:
        t = 1.0
    else:                          # D is convex in t: its derivative changes sign once
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            dm, gm, a, c2 = _side_point(pa, pb, inv, half, capsule, ax, sgn, mid, q, sl)
            if gm > 0.0:
                hi = mid
            else:
                lo = mid
        t = 0.5 * (lo + hi)
    dist, _, a, c2 = _side_point(pa, pb, inv, half, capsule, ax, sgn, t, q, sl)
    sc = scale[f]
    pe, p1, p2 = _wall(repel[f], sc * dist, influence[f])
    if pe == 0.0 and p1 == 0.0 and p2 == 0.0:
        return
    k = strength[f]
    e_muscle[mu] += k * pe
    dedd = k * p1 * sc                 # dE/dD
    d2 = max(k * p2 * sc * sc, 0.0)    # d2E/dD2 (its negative part, attract's inner flank, clipped)
    rho = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    for i in range(3):
        n = q[i] / rho if rho > CENTRE_EPS else 0.0
        gq[i] = a * n
        v[i] = n
    gq[ax] -= (1.0 - a) * sgn
    v[ax] += sgn                       # grad(rho - 1) - grad(-u)
    # H_D = a (I - n n^T) / rho + c2 v v^T  (scaled local frame)
    for i in range(3):
        for j in range(3):
            acc = c2 * v[i] * v[j]
            if rho > CENTRE_EPS and a > 0.0:
                ni, nj = q[i] / rho, q[j] / rho
                acc += a * ((1.0 if i == j else 0.0) - ni * nj) / rho
            hq[i, j] = acc
    # world: M = R diag(sl); gradient M gq dE/dD; Hessian blocks M (.) M^T
    wa = 1.0 - t
    wb = t
    for i in range(3):
        gw = 0.0
        for j in range(3):
            gw += rot[f, i, j] * sl[j] * gq[j]
        gw *= dedd
        grad[s, i] += wa * gw
        grad[s + 1, i] += wb * gw
        v[i] = 0.0
    for i in range(3):                 # mm = M gq (the direction of the gradient)
        acc = 0.0
        for j in range(3):
            acc += rot[f, i, j] * sl[j] * gq[j]
        v[i] = acc
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for l in range(3):
                for m in range(3):
                    acc += rot[f, i, l] * sl[l] * hq[l, m] * sl[m] * rot[f, j, m]
            mm[i, j] = acc
    for i in range(3):
        for j in range(3):
            hp = d2 * v[i] * v[j]
            hd = dedd * mm[i, j]
            if dedd > 0.0:
                hp += hd
                hd = 0.0
            diag[s, i, j] += wa * wa * hp
            diag[s + 1, i, j] += wb * wb * hp
            off[s, i, j] += wa * wb * hp
            ndiag[s, i, j] += wa * wa * hd
            ndiag[s + 1, i, j] += wb * wb * hd
            noff[s, i, j] += wa * wb * hd
    # the point's sliding along the segment (E = max_t f adds the positive
    # -f_xt f_xt^T / f_tt) is left out: with it, Newton stalled on lines crossing the
    # rounded edge in dynamic mode (measured), without it it converges; the gradient
    # is exact either way


@njit
def _fields(x, rot, centre, radii, shape, repel, strength, influence, scale, reach, minor,
            pair_field, pair_seg, grad, diag, off, ndiag, noff, scratch, node_muscle, active,
            e_muscle):
    """The fields' energy, added to the active muscles' ``e_muscle``, and their
    gradient and Hessian blocks (see :func:`_terms`)."""
    # small work vectors as views of one scratch array: no allocation per call
    pa, pb, q, inv = scratch[0:3], scratch[3:6], scratch[6:9], scratch[9:12]
    mn, sl, dqs = scratch[12:15], scratch[15:18], scratch[18:21]
    wva, wvb = scratch[21:24], scratch[24:27]
    mm = scratch[27:36].reshape((3, 3))
    hp = scratch[36:45].reshape((3, 3))
    hn = scratch[45:54].reshape((3, 3))
    for p in range(pair_seg.shape[0]):
        f = pair_field[p]
        s = pair_seg[p]
        mu = node_muscle[s]
        if not active[mu]:
            continue
        # bounding-sphere test, world frame
        ab2 = 0.0
        cab = 0.0
        for i in range(3):
            abi = x[s + 1, i] - x[s, i]
            ab2 += abi * abi
            cab += (x[s, i] - centre[f, i]) * abi
        t0 = 0.0
        if ab2 > 1e-300:
            t0 = min(max(-cab / ab2, 0.0), 1.0)
        dist2 = 0.0
        for i in range(3):
            ci = x[s, i] - centre[f, i] + t0 * (x[s + 1, i] - x[s, i])
            dist2 += ci * ci
        if dist2 > reach[f] * reach[f]:
            continue
        # local frame: p = R^T (x - c)
        for i in range(3):
            va = 0.0
            vb = 0.0
            for j in range(3):
                va += rot[f, j, i] * (x[s, j] - centre[f, j])
                vb += rot[f, j, i] * (x[s + 1, j] - centre[f, j])
            pa[i] = va
            pb[i] = vb
        side = shape[f] // SIDE_STRIDE
        code = shape[f] - SIDE_STRIDE * side
        if side != 0:
            _one_sided(x, s, f, side, code, pa, pb, inv, rot, radii, repel, strength,
                       influence, scale, grad, diag, off, ndiag, noff, scratch[27:64],
                       e_muscle, mu)
            continue
        if code == CAPSULE:
            for i in range(3):
                inv[i] = 1.0 / radii[f, 0]
            t, axial = _axis_closest(pa, pb, radii[f, 2])
            for i in range(3):
                q[i] = (pa[i] + t * (pb[i] - pa[i])) * inv[i]
            q[2] -= axial * inv[0]
        else:
            for i in range(3):
                inv[i] = 1.0 / radii[f, i]
            dq2 = 0.0
            qd = 0.0
            for i in range(3):
                dqi = (pb[i] - pa[i]) * inv[i]
                dq2 += dqi * dqi
                qd += pa[i] * inv[i] * dqi
            t = 0.0
            if dq2 > 1e-300:
                t = min(max(-qd / dq2, 0.0), 1.0)
            for i in range(3):
                q[i] = (pa[i] + t * (pb[i] - pa[i])) * inv[i]
        rho = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
        if rho < CENTRE_EPS:
            _centre_direction(minor[f], pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2], inv,
                              code == CAPSULE, q)
            for i in range(3):
                q[i] *= CENTRE_EPS
            rho = CENTRE_EPS
        k = strength[f]
        hh = influence[f]
        sc = scale[f]
        if code == METABALL:
            rr = 1.0 + hh / sc
            one = max(1.0 - (rho / rr) ** 2, 0.0)
            sign = (0.5 if repel[f] else -0.5) * k * sc * sc
            e = sign * one * one * one
            alpha = sign * (-3.0 * one * one) * 2.0 / (rr * rr)
            gamma = alpha + sign * (6.0 * one) * 4.0 * rho * rho / rr ** 4
            dE = alpha * rho
        else:
            pe, p1, p2 = _wall(repel[f], sc * (rho - 1.0), hh)
            e = k * pe
            dE = k * p1 * sc
            gamma = k * p2 * sc * sc
            alpha = dE / rho
        if e == 0.0 and dE == 0.0 and gamma == 0.0 and alpha == 0.0:
            continue
        e_muscle[mu] += e
        gamma = max(gamma, 0.0)
        # m = R diag(inv); mn = m n; mm = m m^T
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += rot[f, i, j] * inv[j] * q[j] / rho
            mn[i] = acc
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for l in range(3):
                    acc += rot[f, i, l] * rot[f, j, l] * inv[l] * inv[l]
                mm[i, j] = acc
        if code == CAPSULE and abs(q[2]) < 1e-12:
            for i in range(3):
                for j in range(3):
                    mm[i, j] -= inv[0] * inv[0] * rot[f, i, 2] * rot[f, j, 2]
        ap = max(alpha, 0.0)
        an = min(alpha, 0.0)
        for i in range(3):
            for j in range(3):
                across = mm[i, j] - mn[i] * mn[j]
                hp[i, j] = gamma * mn[i] * mn[j] + ap * across
                hn[i, j] = an * across
        wa = 1.0 - t
        wb = t
        for i in range(3):
            g = mn[i] * dE
            grad[s, i] += wa * g
            grad[s + 1, i] += wb * g
            for j in range(3):
                diag[s, i, j] += wa * wa * hp[i, j]
                diag[s + 1, i, j] += wb * wb * hp[i, j]
                off[s, i, j] += wa * wb * hp[i, j]
                ndiag[s, i, j] += wa * wa * hn[i, j]
                ndiag[s + 1, i, j] += wb * wb * hn[i, j]
                noff[s, i, j] += wa * wb * hn[i, j]
        # the closest point slides along the segment as the nodes move: with
        # c = -alpha / |dq|^2 and W_a = S^T((1 - t) dq - q), W_b = S^T(t dq + q)
        # (S: world -> scaled; for a capsule's straight part the axial component does
        # not change the distance, on its round caps it does), the exact Hessian gains
        # c W W^T on the node pair
        for i in range(3):
            sl[i] = inv[i]
        if code == CAPSULE and abs(q[2]) < 1e-12:
            sl[2] = 0.0
        dq2 = 0.0
        for i in range(3):
            dqs[i] = (pb[i] - pa[i]) * sl[i]
            dq2 += dqs[i] * dqs[i]
        if t > 0.0 and t < 1.0 and dq2 > 1e-300:
            c = -alpha / dq2
            for i in range(3):
                acc_a = 0.0
                acc_b = 0.0
                for j in range(3):
                    acc_a += rot[f, i, j] * sl[j] * ((1.0 - t) * dqs[j] - q[j])
                    acc_b += rot[f, i, j] * sl[j] * (t * dqs[j] + q[j])
                wva[i] = acc_a
                wvb[i] = acc_b
            if c >= 0.0:
                for i in range(3):
                    for j in range(3):
                        diag[s, i, j] += c * wva[i] * wva[j]
                        diag[s + 1, i, j] += c * wvb[i] * wvb[j]
                        off[s, i, j] += c * wva[i] * wvb[j]
            else:
                for i in range(3):
                    for j in range(3):
                        ndiag[s, i, j] += c * wva[i] * wva[j]
                        ndiag[s + 1, i, j] += c * wvb[i] * wvb[j]
                        noff[s, i, j] += c * wva[i] * wvb[j]


@njit
def block_tridiagonal_solve(diag, off, rhs, free, reg, out):
    """Solve the SPD block-tridiagonal system for free nodes (fixed nodes: out = 0).

    diag (N,3,3), off (N-1,3,3) the upper blocks A[i, i+1], rhs (N,3). ``reg`` is
    added to the diagonal of free nodes. Returns False if not positive definite."""
    n = diag.shape[0]
    return _block_solve(diag, off, diag, off, np.zeros(1), rhs, free, np.full(1, reg),
                        np.zeros(n, dtype=np.intp), np.zeros(1), out, np.empty((n, 6)),
                        np.empty((n, 3, 3)), np.empty((n, 3))) < 0


@njit
def _block_solve(diag, off, ndiag, noff, wneg, rhs, free, reg, node_muscle, shift, out, Ld,
                 Lo, yv):
    """:func:`_factor` from the first row, then :func:`_substitute` (yv (N,3) its
    work array): -1, or the first row that failed."""
    row = _factor(diag, off, ndiag, noff, wneg, free, reg, node_muscle, shift, Ld, Lo, 0)
    if row >= 0:
        return row
    return _substitute(rhs, free, out, Ld, Lo, yv)


@njit
def _factor(diag, off, ndiag, noff, wneg, free, reg, node_muscle, shift, Ld, Lo, start):
    """The block Cholesky of ``(diag + w ndiag, off + w noff)`` (+ ``reg + shift`` on
    free nodes' diagonal), ``w``, ``reg`` and ``shift`` those of the node's muscle
    (``wneg``, ``reg``, ``shift`` (M,), ``node_muscle`` (N,)), into the work arrays
    Ld (N,6) (the lower triangles l00 l10 l11 l20 l21 l22) and Lo (N,3,3) (the
    sub-diagonal blocks L[i,i-1]); rows of fixed nodes are the identity. Factors
    rows ``start`` on: the rows before must be factored already and not coupled to
    row ``start`` (a muscle's first row). Returns -1, or the first row that is not
    positive definite, so that the caller knows whose system failed."""
    n = diag.shape[0]
    for i in range(start, n):
        if not free[i]:
            Ld[i, 0], Ld[i, 1], Ld[i, 2], Ld[i, 3], Ld[i, 4], Ld[i, 5] = \
                1.0, 0.0, 1.0, 0.0, 0.0, 1.0
            for r in range(3):
                Lo[i, r, 0], Lo[i, r, 1], Lo[i, r, 2] = 0.0, 0.0, 0.0
            continue
        mu = node_muscle[i]
        ri = reg[mu] + shift[mu]
        wn = wneg[mu]
        s00 = diag[i, 0, 0] + wn * ndiag[i, 0, 0] + ri
        s10 = diag[i, 1, 0] + wn * ndiag[i, 1, 0]
        s11 = diag[i, 1, 1] + wn * ndiag[i, 1, 1] + ri
        s20 = diag[i, 2, 0] + wn * ndiag[i, 2, 0]
        s21 = diag[i, 2, 1] + wn * ndiag[i, 2, 1]
        s22 = diag[i, 2, 2] + wn * ndiag[i, 2, 2] + ri
        if i > 0 and free[i - 1]:
            # L[i,i-1] = A[i,i-1] L[i-1,i-1]^-T, with A[i,i-1] = off[i-1]^T
            p00, p10, p11, p20, p21, p22 = Ld[i - 1, 0], Ld[i - 1, 1], Ld[i - 1, 2], \
                Ld[i - 1, 3], Ld[i - 1, 4], Ld[i - 1, 5]
            for r in range(3):
                b0 = off[i - 1, 0, r] + wn * noff[i - 1, 0, r]
                b1 = off[i - 1, 1, r] + wn * noff[i - 1, 1, r]
                b2 = off[i - 1, 2, r] + wn * noff[i - 1, 2, r]
                x0 = b0 / p00
                x1 = (b1 - x0 * p10) / p11
                x2 = (b2 - x0 * p20 - x1 * p21) / p22
                Lo[i, r, 0], Lo[i, r, 1], Lo[i, r, 2] = x0, x1, x2
            a0, a1, a2 = Lo[i, 0, 0], Lo[i, 0, 1], Lo[i, 0, 2]
            c0, c1, c2 = Lo[i, 1, 0], Lo[i, 1, 1], Lo[i, 1, 2]
            e0, e1, e2 = Lo[i, 2, 0], Lo[i, 2, 1], Lo[i, 2, 2]
            s00 -= a0 * a0 + a1 * a1 + a2 * a2
            s10 -= c0 * a0 + c1 * a1 + c2 * a2
            s11 -= c0 * c0 + c1 * c1 + c2 * c2
            s20 -= e0 * a0 + e1 * a1 + e2 * a2
            s21 -= e0 * c0 + e1 * c1 + e2 * c2
            s22 -= e0 * e0 + e1 * e1 + e2 * e2
        else:
            for r in range(3):
                Lo[i, r, 0], Lo[i, r, 1], Lo[i, r, 2] = 0.0, 0.0, 0.0
        # 3x3 Cholesky; not positive definite -> False (NaN fails the tests too)
        if not s00 > 0.0:
            return i
        l00 = math.sqrt(s00)
        l10 = s10 / l00
        l20 = s20 / l00
        d1 = s11 - l10 * l10
        if not d1 > 0.0:
            return i
        l11 = math.sqrt(d1)
        l21 = (s21 - l20 * l10) / l11
        d2 = s22 - l20 * l20 - l21 * l21
        if not d2 > 0.0:
            return i
        Ld[i, 0], Ld[i, 1], Ld[i, 2], Ld[i, 3], Ld[i, 4], Ld[i, 5] = \
            l00, l10, l11, l20, l21, math.sqrt(d2)
    return -1


@njit
def _substitute(rhs, free, out, Ld, Lo, yv):
    """Forward and back substitution with the factor of :func:`_factor`: ``out``
    (N,3) (0 on fixed rows). Returns -1, or the first row with a non-finite value."""
    n = rhs.shape[0]
    # forward: L y = b
    y0 = y1 = y2 = 0.0
    for i in range(n):
        if free[i]:
            b0, b1, b2 = rhs[i, 0], rhs[i, 1], rhs[i, 2]
            if i > 0:
                b0 -= Lo[i, 0, 0] * y0 + Lo[i, 0, 1] * y1 + Lo[i, 0, 2] * y2
                b1 -= Lo[i, 1, 0] * y0 + Lo[i, 1, 1] * y1 + Lo[i, 1, 2] * y2
                b2 -= Lo[i, 2, 0] * y0 + Lo[i, 2, 1] * y1 + Lo[i, 2, 2] * y2
            y0 = b0 / Ld[i, 0]
            y1 = (b1 - Ld[i, 1] * y0) / Ld[i, 2]
            y2 = (b2 - Ld[i, 3] * y0 - Ld[i, 4] * y1) / Ld[i, 5]
        else:
            y0 = y1 = y2 = 0.0
        yv[i, 0], yv[i, 1], yv[i, 2] = y0, y1, y2
    # backward: L^T x = y
    x0 = x1 = x2 = 0.0
    for i in range(n - 1, -1, -1):
        c0, c1, c2 = yv[i, 0], yv[i, 1], yv[i, 2]
        if i < n - 1:
            c0 -= Lo[i + 1, 0, 0] * x0 + Lo[i + 1, 1, 0] * x1 + Lo[i + 1, 2, 0] * x2
            c1 -= Lo[i + 1, 0, 1] * x0 + Lo[i + 1, 1, 1] * x1 + Lo[i + 1, 2, 1] * x2
            c2 -= Lo[i + 1, 0, 2] * x0 + Lo[i + 1, 1, 2] * x1 + Lo[i + 1, 2, 2] * x2
        x2 = c2 / Ld[i, 5]
        x1 = (c1 - Ld[i, 4] * x2) / Ld[i, 2]
        x0 = (c0 - Ld[i, 1] * x1 - Ld[i, 3] * x2) / Ld[i, 0]
        if not free[i]:
            x0 = x1 = x2 = 0.0
        if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2)):
            return i
        out[i, 0], out[i, 1], out[i, 2] = x0, x1, x2
    return -1


@njit
def _residual(grad, free, node_scale, adr, num, active, res):
    """res[m] (M,): the largest net force over pretension on a free node of each
    ``active`` muscle (the others keep theirs)."""
    for k in range(adr.shape[0]):
        if not active[k]:
            continue
        r = 0.0
        for a in range(adr[k], adr[k] + num[k]):
            if free[a]:
                g = math.sqrt(grad[a, 0] ** 2 + grad[a, 1] ** 2 + grad[a, 2] ** 2) / node_scale[a]
                if g > r:
                    r = g
        res[k] = r


@njit
def minimise(x0, free, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity,
             h, y, x_prev, u_prev,
             rot, centre, radii, shape, repel, strength, influence, scale, reach, minor,
             pair_field, pair_seg, node_scale, adr, tol, max_iter, reg0):
    """Newton minimisation of the line energy over the ``free`` nodes, muscle by
    muscle, with a backtracking (Armijo) line search on each muscle's energy.

    x0 (N,3) start, fixed nodes already in place; ``h > 0`` adds the backward-Euler
    inertia ``y = x_n + h v_n`` and the dampers along ``u_prev``. Each step solves
    the exact Hessian if it is positive definite, else the smallest shift of a few
    fractions of its largest negative curvature that makes it so, else the projected
    (PSD) Hessian; a refused step raises the muscle's regularisation (from ``reg0``)
    tenfold, and a muscle whose refused step takes it past REG_MAX stops. A step the
    line search accepts only at DAMP_BELOW of its length or less raises it tenfold
    too (held at REG_MAX: the muscle goes on), and a full step sets it back to
    ``reg0`` (a damping in the spirit of Levenberg-Marquardt's, which lowers its
    damping gradually where this resets it). Where the quadratic model overshoots a
    stiff wall the steps then shorten and turn toward the gradient instead of being
    cut to 1/128 every time (the imported arm26's TRIlong zigzagged like that for some
    580 iterations).
    A muscle stops when the largest net force on one of its free nodes over
    its pretension is at most ``tol``, or after ``max_iter`` steps.

    Returns (x (N,3), iterations (the most of a muscle), residual per muscle (M,));
    never non-finite x (a step that would give it is refused)."""
    n = x0.shape[0]
    m_count = adr.shape[0]
    num = np.empty(m_count, dtype=np.intp)
    node_muscle = np.empty(n, dtype=np.intp)
    for k in range(m_count):
        stop = adr[k + 1] if k + 1 < m_count else n
        num[k] = stop - adr[k]
        for a in range(adr[k], stop):
            node_muscle[a] = k
    x = x0.copy()
    res = np.zeros(m_count)
    it = _minimise(x, free, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity,
                   h, y, x_prev, u_prev, rot, centre, radii, shape, repel, strength, influence,
                   scale, reach, minor, pair_field, pair_seg, node_scale, adr, num, node_muscle,
                   tol, max_iter, reg0, res, *_workspace(n, m_count))
    return x, it, res


@njit
def _workspace(n, m_count):
    """The work arrays of :func:`_minimise` for n nodes and m_count muscles, in its
    argument order: per muscle active, searching (bool), e1, e2, slope, alpha, reg,
    nu (largest negative curvature), wneg, shift, stage (int: the shift tried); per
    node free_eff; trial (N,3); g1 (N,3), d1 (N,3,3), o1 (N-1,3,3), nd1, no1 and
    the same for the line search's trial (2); dx, rhs (N,3); the Cholesky's wl
    (N,6), wo (N,3,3), wy (N,3); scratch (SCRATCH,)."""
    k = max(n - 1, 0)
    return (np.zeros(m_count, dtype=np.bool_), np.zeros(m_count, dtype=np.bool_),
            np.zeros(m_count), np.zeros(m_count), np.zeros(m_count), np.zeros(m_count),
            np.zeros(m_count), np.zeros(m_count), np.zeros(m_count), np.zeros(m_count),
            np.zeros(m_count, dtype=np.intp), np.zeros(n, dtype=np.bool_), np.zeros((n, 3)),
            np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((k, 3, 3)), np.zeros((n, 3, 3)),
            np.zeros((k, 3, 3)),
            np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((k, 3, 3)), np.zeros((n, 3, 3)),
            np.zeros((k, 3, 3)),
            np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 3, 3)),
            np.zeros((n, 3)), np.zeros(SCRATCH))


@njit
def _minimise(x, free, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity,
              h, y, x_prev, u_prev,
              rot, centre, radii, shape, repel, strength, influence, scale, reach, minor,
              pair_field, pair_seg, node_scale, adr, num, node_muscle, tol, max_iter, reg0,
              res, active, searching, e1, e2, slope, alpha, reg, nu, wneg, shift, stage,
              free_eff, trial,
              g1, d1, o1, nd1, no1, g2, d2, o2, nd2, no2, dx, rhs, wl, wo, wy, scratch):
    """:func:`minimise` in place: ``x`` (N,3) is the start and receives the result,
    ``res`` (M,) the residuals; the work arrays after it as :func:`_workspace`
    gives them (nothing is allocated here).

    The muscles share nothing, so each is a minimisation of its own, but all are
    stepped together: one energy evaluation and one block solve per Newton step for
    the whole scene, over the muscles still above the tolerance (``active``); a
    muscle that has converged is held fixed and costs nothing more. Each muscle has
    its own line search (its own step fraction) and regularisation, so its path is
    that of a solve of that muscle alone. Returns the iterations of the muscle that
    needed the most."""
    n = x.shape[0]
    m_count = adr.shape[0]
    for k in range(m_count):
        active[k] = True
        reg[k] = reg0
    _terms(x, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity, h, y, x_prev,
           u_prev, rot, centre, radii, shape, repel, strength, influence, scale, reach, minor,
           pair_field, pair_seg, g1, d1, o1, nd1, no1, scratch, node_muscle, active, e1)
    _residual(g1, free, node_scale, adr, num, active, res)
    n_active = 0
    for k in range(m_count):
        active[k] = res[k] > tol
        n_active += active[k]
    n_shifts = len(SHIFTS)
    it = 0
    while it < max_iter and n_active > 0:
        it += 1
        for k in range(m_count):
            nu[k] = 0.0
        for a in range(n):
            free_eff[a] = free[a] and active[node_muscle[a]]
            if free_eff[a]:
                for i in range(3):
                    rhs[a, i] = -g1[a, i]
                    if nd1[a, i, i] < 0.0:
                        nu[node_muscle[a]] = max(nu[node_muscle[a]], -nd1[a, i, i])
            else:
                for i in range(3):
                    rhs[a, i] = 0.0
        # each muscle: the exact Hessian if it is definite; else the smallest of a few
        # shifts (fractions of its largest negative curvature) that makes it so --
        # keeps most of the curvature where a single node's lateral instability would
        # otherwise throw all of it away; else the projected (PSD) Hessian; else more
        # regularisation. The solve says which muscle failed; only that one moves on.
        for k in range(m_count):
            stage[k] = 0 if nu[k] > 0.0 else n_shifts
        for k in range(m_count):
            wneg[k] = 1.0 if stage[k] < n_shifts else 0.0
            shift[k] = SHIFTS[stage[k]] * nu[k] if stage[k] < n_shifts else 0.0
        start = 0
        tries = 0
        while True:
            tries += 1
            # the muscles are not coupled: after a failure, refactor from the first
            # row of the muscle that failed, keeping the rows before it
            row = _factor(d1, o1, nd1, no1, wneg, free_eff, reg, node_muscle, shift, wl, wo,
                          start)
            if row < 0:
                row = _substitute(rhs, free_eff, dx, wl, wo, wy)
                if row < 0:
                    break
            k = node_muscle[row]
            start = adr[k]
            if stage[k] < n_shifts:
                stage[k] += 1
                wneg[k] = 1.0 if stage[k] < n_shifts else 0.0
                shift[k] = SHIFTS[stage[k]] * nu[k] if stage[k] < n_shifts else 0.0
                continue
            reg[k] = max(reg[k], 1e-12) * REG_GROWTH
            # gives up (held where it is, residual kept) past REG_MAX, or on a system so
            # broken that even that is not reached (NaN): a bounded number of tries
            if not reg[k] <= REG_MAX or tries > 100 * m_count:
                active[k] = False
                for a in range(adr[k], adr[k] + num[k]):
                    free_eff[a] = False
                    for i in range(3):
                        rhs[a, i] = 0.0
        n_active = 0
        for k in range(m_count):
            n_active += active[k]
        if n_active == 0:
            break
        for k in range(m_count):
            slope[k] = 0.0
            alpha[k] = 1.0
            searching[k] = active[k]
        for a in range(n):
            k = node_muscle[a]
            if active[k]:
                slope[k] += g1[a, 0] * dx[a, 0] + g1[a, 1] * dx[a, 1] + g1[a, 2] * dx[a, 2]
        for _ in range(LINE_SEARCH_STEPS):
            for a in range(n):
                if searching[node_muscle[a]]:
                    al = alpha[node_muscle[a]]
                    for i in range(3):
                        trial[a, i] = x[a, i] + al * dx[a, i]
            _terms(trial, pred, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity, h, y,
                   x_prev, u_prev, rot, centre, radii, shape, repel, strength, influence,
                   scale, reach, minor, pair_field, pair_seg, g2, d2, o2, nd2, no2, scratch,
                   node_muscle, searching, e2)
            left = 0
            for k in range(m_count):
                if not searching[k]:
                    continue
                if math.isfinite(e2[k]) and e2[k] <= e1[k] + ARMIJO * alpha[k] * slope[k] \
                        + 1e-12 * abs(e1[k]):
                    searching[k] = False          # accepted: take the trial
                    _accept(k, adr, num, x, trial, g1, g2, d1, d2, o1, o2, nd1, nd2, no1, no2)
                    e1[k] = e2[k]
                else:
                    alpha[k] *= 0.5
                    left += 1
            if left == 0:
                break
        _residual(g1, free, node_scale, adr, num, active, res)
        _damp_after_search(active, searching, alpha, reg, reg0, m_count)
        for k in range(m_count):
            if active[k] and res[k] <= tol:
                active[k] = False
        # a muscle whose step was refused regularises more and tries again
        n_active = _regularise_more(active, searching, reg, m_count)
    return it


@njit
def _damp_after_search(active, searching, alpha, reg, reg0, m_count):
    """After the line search, per active muscle whose step was accepted: a step cut to
    DAMP_BELOW of its length or less raises the regularisation tenfold (from at least
    1e-12, so that it acts with ``reg0 = 0`` too), held at REG_MAX -- the muscle goes on
    (only a refused step past REG_MAX stops it, :func:`_regularise_more`); a full
    step sets it back to ``reg0``. Other fractions leave it."""
    for k in range(m_count):
        if active[k] and not searching[k]:
            if alpha[k] <= DAMP_BELOW:
                reg[k] = min(max(reg[k], 1e-12) * REG_GROWTH, REG_MAX)
            elif alpha[k] == 1.0:
                reg[k] = reg0


@njit
def _regularise_more(active, refused, reg, m_count):
    """Raise the regularisation of the active muscles whose step was ``refused``
    tenfold; a muscle past REG_MAX stops (its residual says how far it got).
    Returns the number of muscles still active."""
    n_active = 0
    for k in range(m_count):
        if active[k] and refused[k]:
            reg[k] = max(reg[k], 1e-12) * REG_GROWTH
            if not reg[k] <= REG_MAX:
                active[k] = False
        n_active += active[k]
    return n_active


@njit
def _accept(k, adr, num, x, trial, g1, g2, d1, d2, o1, o2, nd1, nd2, no1, no2):
    """Muscle k takes its trial: positions, gradient and Hessian blocks (2 -> 1)."""
    a0, a1 = adr[k], adr[k] + num[k]
    for a in range(a0, a1):
        for i in range(3):
            x[a, i] = trial[a, i]
            g1[a, i] = g2[a, i]
            for j in range(3):
                d1[a, i, j] = d2[a, i, j]
                nd1[a, i, j] = nd2[a, i, j]
                if a < a1 - 1:
                    o1[a, i, j] = o2[a, i, j]
                    no1[a, i, j] = no2[a, i, j]


@njit
def forward_kinematics(origin, axis, kind, parent, child, q, root, out):
    """Bone transforms (B,4,4) from joint origins (J,4,4), unit axes (J,3), kinds
    (REVOLUTE, PRISMATIC, FIXED), parent/child bone indices in topological order
    and per-joint values q (J,) (rad or m). The root bone is the identity."""
    out[root, :, :] = 0.0
    for i in range(4):
        out[root, i, i] = 1.0
    m = np.empty((4, 4))
    loc = np.empty((4, 4))
    for j in range(q.shape[0]):
        m[:, :] = 0.0
        for i in range(4):
            m[i, i] = 1.0
        if kind[j] == 0:
            x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
            c, s = math.cos(q[j]), math.sin(q[j])
            t = 1.0 - c
            m[0, 0], m[0, 1], m[0, 2] = c + t * x * x, t * x * y - s * z, t * x * z + s * y
            m[1, 0], m[1, 1], m[1, 2] = t * x * y + s * z, c + t * y * y, t * y * z - s * x
            m[2, 0], m[2, 1], m[2, 2] = t * x * z - s * y, t * y * z + s * x, c + t * z * z
        elif kind[j] == 1:
            for i in range(3):
                m[i, 3] = axis[j, i] * q[j]
        for r in range(4):
            for c2 in range(4):
                acc = 0.0
                for k in range(4):
                    acc += origin[j, r, k] * m[k, c2]
                loc[r, c2] = acc
        p, ch = parent[j], child[j]
        for r in range(4):
            for c2 in range(4):
                acc = 0.0
                for k in range(4):
                    acc += out[p, r, k] * loc[k, c2]
                out[ch, r, c2] = acc
    return out


@njit
def carry_nodes(bone_T, pair_node, pair_bone, pair_weight, pair_local, out):
    """Predefined node positions (N,3): weighted blend of rest positions carried by bones."""
    out[:, :] = 0.0
    for p in range(pair_node.shape[0]):
        b = pair_bone[p]
        w = pair_weight[p]
        a = pair_node[p]
        for i in range(3):
            acc = bone_T[b, i, 3]
            for k in range(3):
                acc += bone_T[b, i, k] * pair_local[p, k]
            out[a, i] += w * acc
    return out


@njit
def mesh_volumes(vertices, triangles, tri_muscle, origin, out):
    """Signed volume (M,) m^3 of each muscle's closed mesh: the sum of the tetrahedra
    (origin, a, b, c) / 6 over its triangles, relative to one point per muscle
    (``origin`` (M,3)) for round-off."""
    out[:] = 0.0
    for k in range(triangles.shape[0]):
        m = tri_muscle[k]
        a, b, c = triangles[k, 0], triangles[k, 1], triangles[k, 2]
        ax, ay, az = vertices[a, 0] - origin[m, 0], vertices[a, 1] - origin[m, 1], \
            vertices[a, 2] - origin[m, 2]
        bx, by, bz = vertices[b, 0] - origin[m, 0], vertices[b, 1] - origin[m, 1], \
            vertices[b, 2] - origin[m, 2]
        cx, cy, cz = vertices[c, 0] - origin[m, 0], vertices[c, 1] - origin[m, 1], \
            vertices[c, 2] - origin[m, 2]
        out[m] += ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    for m in range(out.shape[0]):
        out[m] /= 6.0
    return out


@njit
def joint_values(q_input, src, mul, off, out):
    """Per-joint values (J,) from the input joint vector: ``mul * q_input[src] + off``
    (mimic joints follow their source; ``src == len(q_input)`` is the constant 0 of a
    fixed joint)."""
    n_in = q_input.shape[0]
    for j in range(src.shape[0]):
        v = q_input[src[j]] if src[j] < n_in else 0.0
        out[j] = mul[j] * v + off[j]
    return out


@njit
def pose_fields(bone_T, field_bone, field_local, rot, centre):
    """Field frames in the root frame: ``bone_T[bone] @ local`` -> rot (F,3,3), centre (F,3)."""
    for f in range(field_bone.shape[0]):
        b = field_bone[f]
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    acc += bone_T[b, i, k] * field_local[f, k, j]
                rot[f, i, j] = acc
            acc = bone_T[b, i, 3]
            for k in range(3):
                acc += bone_T[b, i, k] * field_local[f, k, 3]
            centre[f, i] = acc


@njit
def all_finite_within(a, bound):
    """True if every entry of ``a`` is finite and below ``bound`` in magnitude."""
    flat = a.ravel()
    bad = 0
    for i in range(flat.shape[0]):        # no early exit: the loop vectorises (4x faster
        bad += not (abs(flat[i]) < bound)  # on a mesh's vertices); False for NaN too
    return bad == 0


POSTURE_START, FROM_LAST, DYNAMIC_STEPS, WARM_START = 0, 1, 2, 3   # line_update start codes


@njit
def line_update(
        # skeleton (J joints in topological order, B bones)
        j_origin, j_axis, j_kind, j_parent, j_child, j_src, j_mul, j_off, root,
        # predefined behaviours (P node-bone pairs)
        pair_node, pair_bone, pair_weight, pair_local, rest_local,
        # chain (N nodes, N-1 segments, M muscles)
        seg_k, seg_ell, seg_delta, seg_c, seg_real, rest_seg, mass, anchor, drag, gravity,
        node_scale, adr, num, node_muscle, wraps,
        # fields (F fields, Q candidate field-segment pairs)
        f_bone, f_local, radii, shape, repel, strength, influence, scale, reach, minor,
        pair_field, pair_seg,
        # the posture and the state it starts from
        q_input, x_prev, v_prev, pred_prev, dynamic,
        start, n_steps, h, tol, max_iter, reg0,
        # outputs
        bones, x_out, v_out, pred_out, seg_len, elong, lengths, res):
    """One posture of a whole scene: forward kinematics, carried nodes, field poses,
    the relaxation and the per-segment and per-muscle figures, in one call.

    start (quasi-static, velocities out zero):
      POSTURE_START (0): a start that depends on the posture only -- for a muscle a
        field acts on (``wraps``), the relaxed rest line carried by the bones
        (``rest_local`` (P,3): each pair's node of the relaxed rest line in the
        pair's bone frame, blended like the predefined positions); for any other
        muscle, whose energy is convex and so has one minimum whatever the start,
        the last equilibrium moved by its predefined positions (fewer iterations,
        same result);
      FROM_LAST (1): from ``x_prev`` as it is (the rest relaxation at compile time);
      WARM_START (3): every muscle from the last equilibrium moved by the motion of
        the predefined positions since ``pred_prev`` (history dependent where a
        muscle has several equilibria);
    DYNAMIC_STEPS (2): ``n_steps`` backward-Euler steps of ``h`` s with the predefined
      positions interpolated linearly from ``pred_prev`` (0 steps: dynamic nodes stay
      put). ``drag`` (N,) N s/m resists each node's velocity relative to its predefined
      (bone-carried) motion, ``-drag (v - v_pred)``, as tissue moving with the bones
      would: in a step it adds ``drag / (2 h) |x - x_prev - dp|^2`` (dp the step's
      predefined displacement) to the inertia ``m / (2 h^2) |x - y|^2``, and with gravity
      ``-m g . x`` that is one quadratic of mass ``m' = m + h drag`` about
      ``c = (m y + h drag (x_prev + dp) + h^2 m g) / m'``. A node with drag is solved with mass
      ``m'`` and ``y' = c - h^2 g`` (gravity then acting on ``m'``: the gradient
      ``m' / h^2 (x - y') - m' g = m' / h^2 (x - c)`` and the Hessian exact, the energy
      off by a constant of the step); a node without keeps its own arithmetic, bit for
      bit, whatever the other nodes' drag.
    Every solve is per muscle (:func:`_minimise`).
    Outputs (written): bones (B,4,4); x_out, v_out, pred_out (N,3); seg_len,
    elong (N-1,) (length over relaxed rest length); lengths (M,); res (M,) the
    residual per muscle (dynamic mode: the worst over the internal steps, so an
    unconverged step is never hidden by a converged last one).
    Returns (iterations, ok): iterations the largest of a muscle (summed over
    internal steps); ok is False -- and the outputs meaningless -- when the
    posture puts a predefined node beyond MAX_COORDINATE or gives a non-finite
    number anywhere.
    """
    n = x_prev.shape[0]
    qj = np.empty(j_src.shape[0])
    joint_values(q_input, j_src, j_mul, j_off, qj)
    if not all_finite_within(qj, 1e300):       # e.g. a mimic multiplier overflowing
        return 0, False
    forward_kinematics(j_origin, j_axis, j_kind, j_parent, j_child, qj, root, bones)
    if not all_finite_within(bones, 1e300):
        return 0, False
    carry_nodes(bones, pair_node, pair_bone, pair_weight, pair_local, pred_out)
    if not all_finite_within(pred_out, MAX_COORDINATE):
        return 0, False
    nf = f_bone.shape[0]
    rot = np.empty((nf, 3, 3))
    centre = np.empty((nf, 3))
    pose_fields(bones, f_bone, f_local, rot, centre)
    if not (all_finite_within(rot, 1e300) and all_finite_within(centre, 1e300)):
        return 0, False
    iterations = 0
    for k in range(res.shape[0]):
        res[k] = 0.0
    r = np.zeros(res.shape[0])
    work = _workspace(n, adr.shape[0])
    if start == DYNAMIC_STEPS:
        # dynamic: fixed internal steps; non-dynamic nodes follow their behaviour and
        # keep its velocity, so a node switched to dynamic carries on smoothly
        xp = x_prev.copy()
        vp = v_prev.copy()
        p_before = pred_prev.copy()
        p = np.empty((n, 3))
        y = np.empty((n, 3))
        u_prev = np.empty((max(n - 1, 0), 3))
        x0 = np.empty((n, 3))
        xs = np.empty((n, 3))
        dragged = False
        for i in range(n):
            if drag[i] > 0.0:
                dragged = True
        m_step = mass
        if dragged:                 # a dragged node: inertia, drag and gravity as one quadratic
            m_step = mass.copy()
            for i in range(n):
                if drag[i] > 0.0:
                    m_step[i] = mass[i] + h * drag[i]
        for step in range(1, n_steps + 1):
            a = step / n_steps
            for i in range(n):
                for c in range(3):
                    p[i, c] = pred_prev[i, c] + (pred_out[i, c] - pred_prev[i, c]) * a
                    y[i, c] = xp[i, c] + h * vp[i, c]
                    if dragged and drag[i] > 0.0:
                        y[i, c] = (mass[i] * y[i, c]
                                   + h * drag[i] * (xp[i, c] + p[i, c] - p_before[i, c])
                                   + h * h * mass[i] * gravity[c]) / m_step[i] \
                            - h * h * gravity[c]
            for sgm in range(n - 1):
                d0 = xp[sgm + 1, 0] - xp[sgm, 0]
                d1 = xp[sgm + 1, 1] - xp[sgm, 1]
                d2 = xp[sgm + 1, 2] - xp[sgm, 2]
                ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2 + SEG_EPS * SEG_EPS)
                u_prev[sgm, 0], u_prev[sgm, 1], u_prev[sgm, 2] = d0 / ln, d1 / ln, d2 / ln
            for i in range(n):
                for c in range(3):
                    x0[i, c] = y[i, c] if dynamic[i] else p[i, c]
            for i in range(n):
                for c in range(3):
                    xs[i, c] = x0[i, c]
            iterations += _minimise(
                xs, dynamic, p, seg_k, seg_ell, seg_delta, seg_c, m_step, anchor, gravity, h, y,
                xp, u_prev, rot, centre, radii, shape, repel, strength, influence, scale,
                reach, minor, pair_field, pair_seg, node_scale, adr, num, node_muscle, tol,
                max_iter, reg0, r, *work)
            for i in range(n):
                for c in range(3):
                    vp[i, c] = (xs[i, c] - xp[i, c]) / h if dynamic[i] \
                        else (p[i, c] - p_before[i, c]) / h
                    p_before[i, c] = p[i, c]
            xp, xs = xs, xp
            for k in range(res.shape[0]):       # the worst over the internal steps
                res[k] = max(res[k], r[k])
        for i in range(n):
            for c in range(3):
                x_out[i, c] = xp[i, c] if (dynamic[i] or n_steps > 0) else pred_out[i, c]
                v_out[i, c] = vp[i, c]
    else:
        x0 = np.empty((n, 3))
        if start == POSTURE_START:
            carry_nodes(bones, pair_node, pair_bone, pair_weight, rest_local, x0)
        for m in range(adr.shape[0]):
            canonical = start == POSTURE_START and wraps[m]
            for i in range(adr[m], adr[m] + num[m]):
                for c in range(3):
                    if not dynamic[i]:
                        x0[i, c] = pred_out[i, c]
                    elif canonical:
                        pass                    # the carried rest line, written above
                    elif start == FROM_LAST:
                        x0[i, c] = x_prev[i, c]
                    else:
                        x0[i, c] = x_prev[i, c] + (pred_out[i, c] - pred_prev[i, c])
        empty = np.zeros((n, 3))
        empty_u = np.zeros((max(n - 1, 0), 3))
        for i in range(n):
            for c in range(3):
                x_out[i, c] = x0[i, c]
        iterations = _minimise(
            x_out, dynamic, pred_out, seg_k, seg_ell, seg_delta, seg_c, mass, anchor, gravity,
            0.0, empty, empty, empty_u, rot, centre, radii, shape, repel, strength, influence,
            scale, reach, minor, pair_field, pair_seg, node_scale, adr, num, node_muscle, tol,
            max_iter, reg0, res, *work)
        for i in range(n):
            for c in range(3):
                v_out[i, c] = 0.0
    # per-segment length and elongation, per-muscle length
    for sgm in range(n - 1):
        d0 = x_out[sgm + 1, 0] - x_out[sgm, 0]
        d1 = x_out[sgm + 1, 1] - x_out[sgm, 1]
        d2 = x_out[sgm + 1, 2] - x_out[sgm, 2]
        seg_len[sgm] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        elong[sgm] = seg_len[sgm] / rest_seg[sgm]
    for m in range(adr.shape[0]):
        acc = 0.0
        for sgm in range(adr[m], adr[m] + num[m] - 1):
            acc += seg_len[sgm]
        lengths[m] = acc
    ok = all_finite_within(x_out, MAX_COORDINATE) and all_finite_within(v_out, 1e300) \
        and all_finite_within(elong, 1e300) and all_finite_within(res, 1e300)
    return iterations, ok


@njit
def deform_vertices(x, frames, bind_node, bind_weight, bind_local, rest_radial, k, vert_param,
                    vert_ring, ring_centre, ring_axes_, axial, radial, out, parts):
    """Mesh vertices (V,3) from node positions x (N,3) and frames (N,3,3) (columns X, Y,
    Z): ``v = A + k R`` with the axial part ``A = (1 - w)(x_a + Z_a pz_a) + w (x_b + Z_b pz_b)``
    and the radial part ``R`` the blend ``(1 - w) F_a pxy_a + w F_b pxy_b`` scaled back to
    its rest length ``rest_radial`` (V,) m.

    The blend of two vectors turned relative to each other by an angle phi is shorter
    than either (by cos(phi / 2) half-way): linear blending of frames that twist or
    bend collapses the cross-section (the "candy wrapper"; a segment twisted by 77
    degrees loses a quarter of its volume). Keeping the blend's direction and the rest
    length makes it a normalised interpolation of the rotation instead; at rest the
    factor is exactly 1. Blends shorter than 1e-9 of their rest length (the two
    vectors opposite, a half-turn between adjacent frames) are left as they are.

    bind_node (V,2), bind_weight (V,), bind_local (V,2,3) from the binding; k (U,) the
    radial factor of each vertex parameter, vert_param (V,) the vertex's parameter.
    With ``parts`` also writes the axial part (k = 0) and the radial part (the
    coefficient of k) to ``axial``/``radial`` (V,3), which the exact-volume rule
    needs. The caller checks the result for non-finite values (one pass over ``out``,
    :func:`all_finite_within`), which this loop leaves out to stay lean.

    A ring-bound vertex (``vert_ring`` (V,) >= 0; an empty array: none) is its ring's
    centre plus k times its ring coordinates ``bind_local[v, 0, :2]`` (m) on the ring's
    axes: ``v = C_r + k (X_r lx + Y_r ly)`` (:func:`ring_axes` gives C (R,3) and the
    axes (R,3,2))."""
    has_rings = vert_ring.shape[0] > 0
    for v in range(bind_node.shape[0]):
        if has_rings and vert_ring[v] >= 0:
            r = vert_ring[v]
            lx, ly = bind_local[v, 0, 0], bind_local[v, 0, 1]
            kv = k[vert_param[v]]
            r0 = ring_axes_[r, 0, 0] * lx + ring_axes_[r, 0, 1] * ly
            r1 = ring_axes_[r, 1, 0] * lx + ring_axes_[r, 1, 1] * ly
            r2 = ring_axes_[r, 2, 0] * lx + ring_axes_[r, 2, 1] * ly
            out[v, 0] = ring_centre[r, 0] + kv * r0
            out[v, 1] = ring_centre[r, 1] + kv * r1
            out[v, 2] = ring_centre[r, 2] + kv * r2
            if parts:
                axial[v, 0], axial[v, 1], axial[v, 2] = \
                    ring_centre[r, 0], ring_centre[r, 1], ring_centre[r, 2]
                radial[v, 0], radial[v, 1], radial[v, 2] = r0, r1, r2
            continue
        a = bind_node[v, 0]
        b = bind_node[v, 1]
        wb = bind_weight[v]
        wa = 1.0 - wb
        ax_, ay_, az_ = bind_local[v, 0, 0], bind_local[v, 0, 1], bind_local[v, 0, 2]
        bx_, by_, bz_ = bind_local[v, 1, 0], bind_local[v, 1, 1], bind_local[v, 1, 2]
        kv = k[vert_param[v]]
        r0 = wa * (frames[a, 0, 0] * ax_ + frames[a, 0, 1] * ay_) \
            + wb * (frames[b, 0, 0] * bx_ + frames[b, 0, 1] * by_)
        r1 = wa * (frames[a, 1, 0] * ax_ + frames[a, 1, 1] * ay_) \
            + wb * (frames[b, 1, 0] * bx_ + frames[b, 1, 1] * by_)
        r2 = wa * (frames[a, 2, 0] * ax_ + frames[a, 2, 1] * ay_) \
            + wb * (frames[b, 2, 0] * bx_ + frames[b, 2, 1] * by_)
        rn = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        L0 = rest_radial[v]
        if rn > 1e-9 * L0:
            g = L0 / rn
            r0, r1, r2 = r0 * g, r1 * g, r2 * g
        a0 = wa * (x[a, 0] + frames[a, 0, 2] * az_) + wb * (x[b, 0] + frames[b, 0, 2] * bz_)
        a1 = wa * (x[a, 1] + frames[a, 1, 2] * az_) + wb * (x[b, 1] + frames[b, 1, 2] * bz_)
        a2 = wa * (x[a, 2] + frames[a, 2, 2] * az_) + wb * (x[b, 2] + frames[b, 2, 2] * bz_)
        out[v, 0] = a0 + kv * r0
        out[v, 1] = a1 + kv * r1
        out[v, 2] = a2 + kv * r2
        if parts:
            axial[v, 0], axial[v, 1], axial[v, 2] = a0, a1, a2
            radial[v, 0], radial[v, 1], radial[v, 2] = r0, r1, r2


# ----------------------------------------------------------------------------
# Ring-bound meshes (mesh.py, ``binding: rings``)
# ----------------------------------------------------------------------------
SEGMENT_RING, NODE_RING, SHARP_RING = 1, 2, 3     # ring kinds
RING_PINCH = 0.25           # a sharp node's ring reaches at most this share (times
                            # cos(theta / 2)) of the gap to its neighbour rings (without the
                            # cosine: 0.3 gave no inverted triangle on 2,000 random postures
                            # of the bundled biceps_long, 0.35 235 of them)


@njit
def _unit3(a0, a1, a2):
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if n > 1e-300:
        return a0 / n, a1 / n, a2 / n
    return a0, a1, a2


@njit
def ring_axes(x, frames, m_adr, m_num, r_adr, ring_node, ring_t, ring_kind, ring_radius,
              ring_param, node_sharp, k, pinch, centre, axes):
    """Centres (R,3) and in-plane axes (R,3,2) (m; the columns X and Y, scaled) of the
    rings of the ring-bound muscles, from node positions x (N,3) and frames (N,3,3)
    (only each muscle's end frames are used).

    Muscle j has nodes ``m_adr[j] : + m_num[j]`` and rings ``r_adr[j] : r_adr[j + 1]``,
    in order along the line. Each segment gets a frame with Z along it, its X carried
    from the first end frame from segment to segment (parallel transport along the
    polyline, each step the two minimal rotations through the node's Z, at most 90
    degrees each) and turned about the segment by the twist in proportion to arc
    length: the angle from that transport to the node frames' X, followed node by node
    from the first end (where it is 0) to the last, so that it is unwrapped as the node
    frames' twist is. Each inner node gets the frame of its bisecting plane (Z the node
    frame's, X the two adjacent segment frames' turned onto it and averaged); the end
    nodes take their segment's frame.

    A ring of kind SEGMENT_RING lies on the segment from ``ring_node`` at fraction
    ``ring_t``: its centre on the chord, its axes the normalised blend of the frames
    at the segment's ends -- the node's frame, or the segment's own at a sharp node
    (then the rings next to it stay perpendicular to their segment). A NODE_RING is
    at its node, in the node's frame. A SHARP_RING (at a node between two tendon
    segments, ``node_sharp`` (N,)) is the mitre ellipse that joins the two segments'
    perpendicular rings (its bend-plane axis stretched by 1 / cos(theta / 2) for a turn
    theta), scaled down as a whole where it would reach along a segment
    (``rho tan(theta / 2)``, ``rho = ring_radius k[ring_param]``) farther than
    ``pinch cos(theta / 2)`` times the distance to the nearer neighbour ring: through a
    fold the tube pinches to the node (to a point at 180 degrees), which is what keeps
    it from turning inside out (a tube of radius rho cannot turn by theta at a point,
    nor within rho tan(theta / 2) of it, without folding over itself)."""
    for m in range(m_adr.shape[0]):
        a0, n = m_adr[m], m_num[m]
        ns = n - 1
        u = np.empty((ns, 3))
        X = np.empty((ns, 3))
        L = np.empty(ns)
        total = 0.0
        for q in range(ns):
            d0, d1, d2 = x[a0 + q + 1, 0] - x[a0 + q, 0], x[a0 + q + 1, 1] - x[a0 + q, 1], \
                x[a0 + q + 1, 2] - x[a0 + q, 2]
            ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            L[q] = ln
            total += ln
            if ln > FRAME_SEG_EPS:
                u[q, 0], u[q, 1], u[q, 2] = d0 / ln, d1 / ln, d2 / ln
            elif q > 0:
                u[q, 0], u[q, 1], u[q, 2] = u[q - 1, 0], u[q - 1, 1], u[q - 1, 2]
            else:
                u[q, 0], u[q, 1], u[q, 2] = frames[a0, 0, 2], frames[a0, 1, 2], frames[a0, 2, 2]
        # parallel transport of the first end's X, segment to segment
        X[0, 0], X[0, 1], X[0, 2] = _unit3(*rotate_min_vec(
            frames[a0, 0, 0], frames[a0, 1, 0], frames[a0, 2, 0],
            frames[a0, 0, 2], frames[a0, 1, 2], frames[a0, 2, 2], u[0, 0], u[0, 1], u[0, 2]))
        for q in range(1, ns):
            # in two half-turns through the node's Z (its bisecting plane's normal): each is
            # at most 90 degrees, so a fold near 180 degrees never meets the antiparallel
            # branch of the minimal rotation, which would flip X
            z0, z1, z2 = frames[a0 + q, 0, 2], frames[a0 + q, 1, 2], frames[a0 + q, 2, 2]
            h0, h1, h2 = rotate_min_vec(X[q - 1, 0], X[q - 1, 1], X[q - 1, 2],
                                        u[q - 1, 0], u[q - 1, 1], u[q - 1, 2], z0, z1, z2)
            X[q, 0], X[q, 1], X[q, 2] = _unit3(*rotate_min_vec(
                h0, h1, h2, z0, z1, z2, u[q, 0], u[q, 1], u[q, 2]))
        # the twist: the angle from the transported X to the node frames' X, followed node
        # by node from the first (0 there) to the last end -- each step is small, so the
        # angle is unwrapped as the node frames' own twist is (a function of the posture,
        # continuous through half a turn, frames.py) -- then spread by arc length
        twist = 0.0
        for i in range(1, n):
            q = i - 1
            if i < n - 1:
                z0, z1, z2 = frames[a0 + i, 0, 2], frames[a0 + i, 1, 2], frames[a0 + i, 2, 2]
            else:
                z0, z1, z2 = u[q, 0], u[q, 1], u[q, 2]
            m0, m1, m2 = _unit3(*rotate_min_vec(X[q, 0], X[q, 1], X[q, 2],
                                                u[q, 0], u[q, 1], u[q, 2], z0, z1, z2))
            e0, e1, e2 = _unit3(*rotate_min_vec(
                frames[a0 + i, 0, 0], frames[a0 + i, 1, 0], frames[a0 + i, 2, 0],
                frames[a0 + i, 0, 2], frames[a0 + i, 1, 2], frames[a0 + i, 2, 2], z0, z1, z2))
            y0, y1, y2 = z1 * m2 - z2 * m1, z2 * m0 - z0 * m2, z0 * m1 - z1 * m0
            step = math.atan2(e0 * y0 + e1 * y1 + e2 * y2, e0 * m0 + e1 * m1 + e2 * m2) - twist
            twist += step - 2.0 * math.pi * math.floor(step / (2.0 * math.pi) + 0.5)
        s_acc = 0.0
        for q in range(ns):
            ang = twist * (s_acc + 0.5 * L[q]) / max(total, 1e-300)
            s_acc += L[q]
            c, sn = math.cos(ang), math.sin(ang)
            y0 = u[q, 1] * X[q, 2] - u[q, 2] * X[q, 1]
            y1 = u[q, 2] * X[q, 0] - u[q, 0] * X[q, 2]
            y2 = u[q, 0] * X[q, 1] - u[q, 1] * X[q, 0]
            X[q, 0], X[q, 1], X[q, 2] = c * X[q, 0] + sn * y0, c * X[q, 1] + sn * y1, \
                c * X[q, 2] + sn * y2
        # node frames (X and Z): the bisecting plane's at inner nodes, the segment's at ends
        EX = np.empty((n, 3))
        EZ = np.empty((n, 3))
        for i in range(n):
            if i == 0 or i == n - 1:
                q = 0 if i == 0 else ns - 1
                for c_ in range(3):
                    EX[i, c_], EZ[i, c_] = X[q, c_], u[q, c_]
                continue
            z0, z1, z2 = _unit3(frames[a0 + i, 0, 2], frames[a0 + i, 1, 2], frames[a0 + i, 2, 2])
            p0, p1, p2 = _unit3(*rotate_min_vec(X[i - 1, 0], X[i - 1, 1], X[i - 1, 2],
                                                u[i - 1, 0], u[i - 1, 1], u[i - 1, 2],
                                                z0, z1, z2))
            r0, r1, r2 = _unit3(*rotate_min_vec(X[i, 0], X[i, 1], X[i, 2],
                                                u[i, 0], u[i, 1], u[i, 2], z0, z1, z2))
            s0, s1, s2 = p0 + r0, p1 + r1, p2 + r2
            if math.sqrt(s0 * s0 + s1 * s1 + s2 * s2) < 1e-6:
                s0, s1, s2 = p0, p1, p2
            s0, s1, s2 = _unit3(s0, s1, s2)
            EX[i, 0], EX[i, 1], EX[i, 2] = s0, s1, s2
            EZ[i, 0], EZ[i, 1], EZ[i, 2] = z0, z1, z2
        # ring centres first: a sharp ring's pinch needs its neighbours'
        for r in range(r_adr[m], r_adr[m + 1]):
            i = ring_node[r]
            if ring_kind[r] == SEGMENT_RING:
                t = ring_t[r]
                for c_ in range(3):
                    centre[r, c_] = x[i, c_] + t * (x[i + 1, c_] - x[i, c_])
            else:
                for c_ in range(3):
                    centre[r, c_] = x[i, c_]
        for r in range(r_adr[m], r_adr[m + 1]):
            i = ring_node[r] - a0
            kind = ring_kind[r]
            if kind == SEGMENT_RING:
                t = ring_t[r]
                # the frames at the segment's two ends
                ia, ib = i, i + 1
                ax0, ax1, ax2 = EX[ia, 0], EX[ia, 1], EX[ia, 2]
                az0, az1, az2 = EZ[ia, 0], EZ[ia, 1], EZ[ia, 2]
                bx0, bx1, bx2 = EX[ib, 0], EX[ib, 1], EX[ib, 2]
                bz0, bz1, bz2 = EZ[ib, 0], EZ[ib, 1], EZ[ib, 2]
                if node_sharp[a0 + ia]:
                    ax0, ax1, ax2 = X[i, 0], X[i, 1], X[i, 2]
                    az0, az1, az2 = u[i, 0], u[i, 1], u[i, 2]
                if node_sharp[a0 + ib]:
                    bx0, bx1, bx2 = X[i, 0], X[i, 1], X[i, 2]
                    bz0, bz1, bz2 = u[i, 0], u[i, 1], u[i, 2]
                z0, z1, z2 = _unit3((1 - t) * az0 + t * bz0, (1 - t) * az1 + t * bz1,
                                    (1 - t) * az2 + t * bz2)
                w0 = (1 - t) * ax0 + t * bx0
                w1 = (1 - t) * ax1 + t * bx1
                w2 = (1 - t) * ax2 + t * bx2
                wz = w0 * z0 + w1 * z1 + w2 * z2
                w0, w1, w2 = _unit3(w0 - wz * z0, w1 - wz * z1, w2 - wz * z2)
                p = along = 1.0
                nb0 = nb1 = nb2 = 0.0
            else:
                z0, z1, z2 = EZ[i, 0], EZ[i, 1], EZ[i, 2]
                w0, w1, w2 = EX[i, 0], EX[i, 1], EX[i, 2]
                p = along = 1.0
                nb0 = nb1 = nb2 = 0.0
                if kind == SHARP_RING:
                    cos_t = u[i - 1, 0] * u[i, 0] + u[i - 1, 1] * u[i, 1] + u[i - 1, 2] * u[i, 2]
                    sin_h = math.sqrt(max(0.5 * (1.0 - cos_t), 0.0))
                    cos_h = math.sqrt(max(0.5 * (1.0 + cos_t), 0.0))
                    gap = math.inf
                    for rr in (r - 1, r + 1):
                        if r_adr[m] <= rr < r_adr[m + 1]:
                            g0 = centre[rr, 0] - centre[r, 0]
                            g1 = centre[rr, 1] - centre[r, 1]
                            g2 = centre[rr, 2] - centre[r, 2]
                            gap = min(gap, math.sqrt(g0 * g0 + g1 * g1 + g2 * g2))
                    rho = ring_radius[r] * k[ring_param[r]]
                    # the mitre's reach along a segment is rho tan(theta / 2): the whole ring
                    # is scaled by p = min(1, lim / reach), its bend-plane axis by
                    # p / cos(theta / 2), lim = pinch gap cos(theta / 2): the pinch tightens
                    # toward a 180-degree fold, where the ring shrinks continuously to a
                    # point (not to a flat segment along the line)
                    lim = pinch * gap * cos_h
                    if rho * sin_h > lim * cos_h:
                        p = lim * cos_h / (rho * sin_h)
                        along = lim / (rho * sin_h)
                    else:
                        p = 1.0
                        along = 1.0 / max(cos_h, 1e-300)
                    nb0, nb1, nb2 = _unit3(u[i, 0] - u[i - 1, 0], u[i, 1] - u[i - 1, 1],
                                           u[i, 2] - u[i - 1, 2])
            y0, y1, y2 = z1 * w2 - z2 * w1, z2 * w0 - z0 * w2, z0 * w1 - z1 * w0
            # scaled by p, the bend-plane component by ``along`` (1 and 1 but at sharp rings)
            dx = (along - p) * (nb0 * w0 + nb1 * w1 + nb2 * w2)
            dy = (along - p) * (nb0 * y0 + nb1 * y1 + nb2 * y2)
            axes[r, 0, 0] = p * w0 + dx * nb0
            axes[r, 1, 0] = p * w1 + dx * nb1
            axes[r, 2, 0] = p * w2 + dx * nb2
            axes[r, 0, 1] = p * y0 + dy * nb0
            axes[r, 1, 1] = p * y1 + dy * nb1
            axes[r, 2, 1] = p * y2 + dy * nb2
    return centre, axes


# ----------------------------------------------------------------------------
# Local frames along the action lines (paper section 3.2; see frames.py)
# ----------------------------------------------------------------------------
FRAME_SEG_EPS = 1e-9        # m: shorter segments are zero-length, their direction is reused
FOLD_EPS = 1e-8             # |u_in + u_out| below this: a 180-degree fold
ANTI_EPS = 1e-12            # (1 + cos) below this: antiparallel unit vectors
END_FREE = 100.0            # deg: end Z within this of its bone-carried rest Z: the paper's end X
END_TRACK = 140.0           # deg: beyond this, the end X is tracked from the last posture
REFLECTION, ROTATION = 0, 1  # transport methods


@njit
def _any_perpendicular(a0, a1, a2):
    """A unit vector perpendicular to unit a, deterministic: a x e_k, k the axis of
    the smallest |a_k| (the first on ties)."""
    b0, b1, b2 = abs(a0), abs(a1), abs(a2)
    if b0 <= b1 and b0 <= b2:
        c0, c1, c2 = 0.0, a2, -a1          # a x e0
    elif b1 <= b2:
        c0, c1, c2 = -a2, 0.0, a0          # a x e1
    else:
        c0, c1, c2 = a1, -a0, 0.0          # a x e2
    n = max(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), 1e-300)
    return c0 / n, c1 / n, c2 / n


@njit
def rotate_min_vec(v0, v1, v2, a0, a1, a2, b0, b1, b2):
    """The minimal rotation taking unit a to unit b, applied to v (Rodrigues,
    ``c v + w x v + w (w.v) / (1 + c)`` with w = a x b, 1 + c = |a + b|^2 / 2).
    Antiparallel (1 + c < ANTI_EPS): the rotation by pi about the axis perpendicular
    to a closest to v, which leaves a v perpendicular to a unchanged."""
    s0, s1, s2 = a0 + b0, a1 + b1, a2 + b2
    h = 0.5 * (s0 * s0 + s1 * s1 + s2 * s2)
    if h >= ANTI_EPS:
        w0, w1, w2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        wv = (w0 * v0 + w1 * v1 + w2 * v2) / h
        return ((h - 1.0) * v0 + (w1 * v2 - w2 * v1) + wv * w0,
                (h - 1.0) * v1 + (w2 * v0 - w0 * v2) + wv * w1,
                (h - 1.0) * v2 + (w0 * v1 - w1 * v0) + wv * w2)
    va = v0 * a0 + v1 * a1 + v2 * a2
    k0, k1, k2 = v0 - va * a0, v1 - va * a1, v2 - va * a2
    kn = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    if kn > 1e-12:
        k0, k1, k2 = k0 / kn, k1 / kn, k2 / kn
    else:
        k0, k1, k2 = _any_perpendicular(a0, a1, a2)
    kv = 2.0 * (k0 * v0 + k1 * v1 + k2 * v2)
    return kv * k0 - v0, kv * k1 - v1, kv * k2 - v2


@njit
def min_rotate_vec(v0, v1, v2, a0, a1, a2, b0, b1, b2):
    """``min_rotation(a, b) @ v``: the minimal rotation taking unit a to unit b, as a
    matrix ``I + K + K^2 / (1 + c)`` (K the cross-product matrix of w = a x b);
    antiparallel: the rotation by pi about the deterministic perpendicular of a."""
    s0, s1, s2 = a0 + b0, a1 + b1, a2 + b2
    h = 0.5 * (s0 * s0 + s1 * s1 + s2 * s2)
    if h >= ANTI_EPS:
        w0, w1, w2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        c0, c1, c2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0      # w x v
        d0, d1, d2 = w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0      # w x (w x v)
        return v0 + c0 + d0 / h, v1 + c1 + d1 / h, v2 + c2 + d2 / h
    p0, p1, p2 = _any_perpendicular(a0, a1, a2)
    pv = 2.0 * (p0 * v0 + p1 * v1 + p2 * v2)
    return pv * p0 - v0, pv * p1 - v1, pv * p2 - v2


@njit
def frame_axes(x, R, seg_real, seg_first, seg_last, node_bone, seg_ref_local, in_seg, out_seg,
               node_ref_local, u, seg_len, z):
    """Segment directions u (N,3) (row N-1 zero: "no segment"), real segment lengths
    seg_len (N-1,) (0 across muscle boundaries) and node Z axes z (N,3).

    A zero-length segment takes the direction of the previous segment of its muscle,
    else of the next one, else its rest direction carried by its first node's
    dominant bone. Z: the bisecting-plane normal ``unit(u_in + u_out)`` (the tangent
    at an end); at a 180-degree fold, the unit vector perpendicular to the incoming
    segment closest to the node's rest X carried by its bone (its rest Y if that X
    is within 1e-3 of the segment). R (B,3,3) bone rotations."""
    n = x.shape[0]
    valid = np.empty(max(n - 1, 0), dtype=np.bool_)
    for s in range(n - 1):
        d0, d1, d2 = x[s + 1, 0] - x[s, 0], x[s + 1, 1] - x[s, 1], x[s + 1, 2] - x[s, 2]
        L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        ok = L > FRAME_SEG_EPS
        valid[s] = ok and seg_real[s]
        if ok:
            u[s, 0], u[s, 1], u[s, 2] = d0 / L, d1 / L, d2 / L
        else:
            u[s, 0], u[s, 1], u[s, 2] = 0.0, 0.0, 0.0
        seg_len[s] = L if seg_real[s] else 0.0
    u[n - 1, 0], u[n - 1, 1], u[n - 1, 2] = 0.0, 0.0, 0.0
    for s in range(n - 1):
        if not seg_real[s] or valid[s]:
            continue
        src = -1
        for p in range(s - 1, seg_first[s] - 1, -1):
            if valid[p]:
                src = p
                break
        if src < 0:
            for p in range(s + 1, seg_last[s] + 1):
                if valid[p]:
                    src = p
                    break
        if src >= 0:
            u[s, 0], u[s, 1], u[s, 2] = u[src, 0], u[src, 1], u[src, 2]
        else:
            b = node_bone[s]
            for i in range(3):
                u[s, i] = R[b, i, 0] * seg_ref_local[s, 0] + R[b, i, 1] * seg_ref_local[s, 1] \
                    + R[b, i, 2] * seg_ref_local[s, 2]
    for a in range(n):
        i0, i1 = in_seg[a], out_seg[a]
        v0, v1, v2 = u[i0, 0] + u[i1, 0], u[i0, 1] + u[i1, 1], u[i0, 2] + u[i1, 2]
        nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if nv > FOLD_EPS:
            z[a, 0], z[a, 1], z[a, 2] = v0 / nv, v1 / nv, v2 / nv
            continue
        # a fold is an inner node: it has an incoming segment
        w0, w1, w2 = u[a - 1, 0], u[a - 1, 1], u[a - 1, 2]
        b = node_bone[a]
        best0 = best1 = best2 = 0.0
        for col in range(2):
            r0 = R[b, 0, 0] * node_ref_local[a, 0, col] + R[b, 0, 1] * node_ref_local[a, 1, col] \
                + R[b, 0, 2] * node_ref_local[a, 2, col]
            r1 = R[b, 1, 0] * node_ref_local[a, 0, col] + R[b, 1, 1] * node_ref_local[a, 1, col] \
                + R[b, 1, 2] * node_ref_local[a, 2, col]
            r2 = R[b, 2, 0] * node_ref_local[a, 0, col] + R[b, 2, 1] * node_ref_local[a, 1, col] \
                + R[b, 2, 2] * node_ref_local[a, 2, col]
            rw = r0 * w0 + r1 * w1 + r2 * w2
            r0, r1, r2 = r0 - rw * w0, r1 - rw * w1, r2 - rw * w2
            nr = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            best0, best1, best2 = r0 / max(nr, 1e-300), r1 / max(nr, 1e-300), \
                r2 / max(nr, 1e-300)
            if col == 0 and nr > 1e-3:
                break
        z[a, 0], z[a, 1], z[a, 2] = best0, best1, best2


@njit
def _carry_column(R, b, local, e, col):
    """Column ``col`` of ``local[e]`` (bone coordinates) carried by bone rotation R[b]."""
    return (R[b, 0, 0] * local[e, 0, col] + R[b, 0, 1] * local[e, 1, col]
            + R[b, 0, 2] * local[e, 2, col],
            R[b, 1, 0] * local[e, 0, col] + R[b, 1, 1] * local[e, 1, col]
            + R[b, 1, 2] * local[e, 2, col],
            R[b, 2, 0] * local[e, 0, col] + R[b, 2, 1] * local[e, 1, col]
            + R[b, 2, 2] * local[e, 2, col])


@njit
def frames_from_axes(R, u, seg_len, z, adr, num, end_node, end_bone, end_local, method,
                     twist_ref, use_state, state_end_local, xe, frames, twist):
    """Frames (N,3,3) (columns X, Y, Z) from the axes of :func:`frame_axes`, and the
    twist (M,) of each muscle.

    End X (xe (2M,3), written): the stored end frame carried by its bone and rotated
    minimally onto the node's Z; with ``use_state``, an end whose Z has turned more
    than END_FREE from its carried rest Z is blended (smoothstep in cos, fully at
    END_TRACK) toward the last posture's X (``state_end_local`` (2M,3,2): X and Z in
    bone coordinates) turned onto Z. In-between X: the first end's X transported
    node by node (double reflection, or minimal rotation with ``method`` ROTATION),
    then turned about Z by ``twist * s / L`` -- the twist, the angle from the
    transported X to the last end's X at the last node, taken within pi of
    ``twist_ref``."""
    m_count = adr.shape[0]
    lo = math.cos(math.radians(END_TRACK))
    hi = math.cos(math.radians(END_FREE))
    for e in range(2 * m_count):
        b, a = end_bone[e], end_node[e]
        fx0, fx1, fx2 = _carry_column(R, b, end_local, e, 0)
        fz0, fz1, fz2 = _carry_column(R, b, end_local, e, 2)
        ze0, ze1, ze2 = z[a, 0], z[a, 1], z[a, 2]
        xs0, xs1, xs2 = rotate_min_vec(fx0, fx1, fx2, fz0, fz1, fz2, ze0, ze1, ze2)
        beta = 1.0
        if use_state:
            t = (fz0 * ze0 + fz1 * ze1 + fz2 * ze2 - lo) / (hi - lo)
            t = min(max(t, 0.0), 1.0)
            beta = t * t * (3.0 - 2.0 * t)            # 1: stateless, 0: tracked
        if beta == 1.0:
            xe[e, 0], xe[e, 1], xe[e, 2] = xs0, xs1, xs2
            continue
        px0, px1, px2 = _carry_column(R, b, state_end_local, e, 0)
        pz0, pz1, pz2 = _carry_column(R, b, state_end_local, e, 1)
        xi0, xi1, xi2 = rotate_min_vec(px0, px1, px2, pz0, pz1, pz2, ze0, ze1, ze2)
        c0, c1, c2 = xi1 * xs2 - xi2 * xs1, xi2 * xs0 - xi0 * xs2, xi0 * xs1 - xi1 * xs0
        delta = math.atan2(c0 * ze0 + c1 * ze1 + c2 * ze2, xi0 * xs0 + xi1 * xs1 + xi2 * xs2)
        ang = beta * delta
        ca, sa = math.cos(ang), math.sin(ang)
        q0, q1, q2 = ze1 * xi2 - ze2 * xi1, ze2 * xi0 - ze0 * xi2, ze0 * xi1 - ze1 * xi0
        xe[e, 0], xe[e, 1], xe[e, 2] = ca * xi0 + sa * q0, ca * xi1 + sa * q1, ca * xi2 + sa * q2
    for m in range(m_count):
        first = adr[m]
        last = adr[m] + num[m] - 1
        # transport the first end's X node by node (frames[:, :, 0] holds it for now)
        x0, x1, x2 = xe[m, 0], xe[m, 1], xe[m, 2]
        frames[first, 0, 0], frames[first, 1, 0], frames[first, 2, 0] = x0, x1, x2
        for j in range(first + 1, last + 1):
            if method == REFLECTION:
                n0, n1, n2 = u[j - 1, 0], u[j - 1, 1], u[j - 1, 2]
                nx = 2.0 * (n0 * x0 + n1 * x1 + n2 * x2)
                y0, y1, y2 = x0 - nx * n0, x1 - nx * n1, x2 - nx * n2
                nz = 2.0 * (n0 * z[j - 1, 0] + n1 * z[j - 1, 1] + n2 * z[j - 1, 2])
                v0 = z[j, 0] - (z[j - 1, 0] - nz * n0)
                v1 = z[j, 1] - (z[j - 1, 1] - nz * n1)
                v2 = z[j, 2] - (z[j - 1, 2] - nz * n2)
                c2 = v0 * v0 + v1 * v1 + v2 * v2
                g = 2.0 / c2 if c2 > 1e-30 else 0.0
                vy = g * (v0 * y0 + v1 * y1 + v2 * y2)
                x0, x1, x2 = y0 - vy * v0, y1 - vy * v1, y2 - vy * v2
            else:
                x0, x1, x2 = min_rotate_vec(x0, x1, x2, z[j - 1, 0], z[j - 1, 1], z[j - 1, 2],
                                            z[j, 0], z[j, 1], z[j, 2])
            frames[j, 0, 0], frames[j, 1, 0], frames[j, 2, 0] = x0, x1, x2
        # the twist: from the transported X to the last end's X, about the last Z
        t0, t1, t2 = xe[m_count + m, 0], xe[m_count + m, 1], xe[m_count + m, 2]
        zl0, zl1, zl2 = z[last, 0], z[last, 1], z[last, 2]
        c0, c1, c2 = x1 * t2 - x2 * t1, x2 * t0 - x0 * t2, x0 * t1 - x1 * t0
        tw = math.atan2(c0 * zl0 + c1 * zl1 + c2 * zl2, x0 * t0 + x1 * t1 + x2 * t2)
        ref = twist_ref[m]
        tw = ref + (math.pi - (math.pi - (tw - ref)) % (2.0 * math.pi))
        twist[m] = tw
        total = 0.0
        for s in range(first, last):
            total += seg_len[s]
        s_acc = 0.0
        for j in range(first, last + 1):
            if j > first:
                s_acc += seg_len[j - 1]
            if total > FRAME_SEG_EPS:
                ratio = s_acc / total
            else:
                ratio = (j - first) / max(num[m] - 1, 1)
            ang = ratio * tw
            ca, sa = math.cos(ang), math.sin(ang)
            xf0, xf1, xf2 = frames[j, 0, 0], frames[j, 1, 0], frames[j, 2, 0]
            zz0, zz1, zz2 = z[j, 0], z[j, 1], z[j, 2]
            q0, q1, q2 = zz1 * xf2 - zz2 * xf1, zz2 * xf0 - zz0 * xf2, zz0 * xf1 - zz1 * xf0
            o0, o1, o2 = ca * xf0 + sa * q0, ca * xf1 + sa * q1, ca * xf2 + sa * q2
            oz = o0 * zz0 + o1 * zz1 + o2 * zz2
            o0, o1, o2 = o0 - oz * zz0, o1 - oz * zz1, o2 - oz * zz2
            no = max(math.sqrt(o0 * o0 + o1 * o1 + o2 * o2), 1e-300)
            o0, o1, o2 = o0 / no, o1 / no, o2 / no
            frames[j, 0, 0], frames[j, 1, 0], frames[j, 2, 0] = o0, o1, o2
            frames[j, 0, 1] = zz1 * o2 - zz2 * o1
            frames[j, 1, 1] = zz2 * o0 - zz0 * o2
            frames[j, 2, 1] = zz0 * o1 - zz1 * o0
            frames[j, 0, 2], frames[j, 1, 2], frames[j, 2, 2] = zz0, zz1, zz2


@njit
def path_twist(j_origin, j_axis, j_kind, j_parent, j_child, j_src, j_mul, j_off, root,
               pair_node, pair_bone, pair_weight, pair_local,
               seg_real, seg_first, seg_last, node_bone, seg_ref_local, in_seg, out_seg,
               node_ref_local, adr, num, end_node, end_bone, end_local, method,
               n_bones, q0, q, samples, twist0, out, ends_out):
    """Follow each muscle's *chord* -- a two-node line, each end carried by its end
    bone -- along the straight joint-space path from ``q0`` to ``q`` in ``samples``
    equal steps, as an update with memory would follow a motion: each step's twist
    taken within pi of the last, from ``twist0`` (M,) at ``q0``, and each end frame
    tracked from the last step where its segment has turned far from its rest
    direction in its bone (``frames_from_axes`` with ``use_state``). The path is a
    function of ``q``, so the results are too: the twist (M,) rad at ``q`` (``out``)
    and the end frames' X and Z in their bones' coordinates (``ends_out`` (2M,3,2)),
    the references of the posture's frames (see frames.py)."""
    n = in_seg.shape[0]
    nb = n_bones
    qj = np.empty(j_src.shape[0])
    bones = np.empty((nb, 4, 4))
    R = np.empty((nb, 3, 3))
    x = np.empty((n, 3))
    u = np.empty((n, 3))
    seg_len = np.empty(max(n - 1, 0))
    z = np.empty((n, 3))
    m_count = adr.shape[0]
    xe = np.empty((2 * m_count, 3))
    frames = np.empty((n, 3, 3))
    tw = np.empty(m_count)
    ref = twist0.copy()
    for e in range(2 * m_count):          # at q0 the chord's end frames are the rest ones
        for i in range(3):
            ends_out[e, i, 0] = end_local[e, i, 0]
            ends_out[e, i, 1] = end_local[e, i, 2]
    qk = np.empty(q.shape[0])
    for k in range(1, samples + 1):
        f = k / samples
        for i in range(q.shape[0]):
            qk[i] = q0[i] + f * (q[i] - q0[i])
        joint_values(qk, j_src, j_mul, j_off, qj)
        forward_kinematics(j_origin, j_axis, j_kind, j_parent, j_child, qj, root, bones)
        for b in range(nb):
            for i in range(3):
                for c in range(3):
                    R[b, i, c] = bones[b, i, c]
        carry_nodes(bones, pair_node, pair_bone, pair_weight, pair_local, x)
        frame_axes(x, R, seg_real, seg_first, seg_last, node_bone, seg_ref_local, in_seg,
                   out_seg, node_ref_local, u, seg_len, z)
        frames_from_axes(R, u, seg_len, z, adr, num, end_node, end_bone, end_local, method,
                         ref, True, ends_out, xe, frames, tw)
        for m in range(m_count):
            ref[m] = tw[m]
        for e in range(2 * m_count):      # this step's end X and Z, in bone coordinates
            b, a = end_bone[e], end_node[e]
            for i in range(3):
                ends_out[e, i, 0] = R[b, 0, i] * frames[a, 0, 0] + R[b, 1, i] * frames[a, 1, 0] \
                    + R[b, 2, i] * frames[a, 2, 0]
                ends_out[e, i, 1] = R[b, 0, i] * frames[a, 0, 2] + R[b, 1, i] * frames[a, 1, 2] \
                    + R[b, 2, i] * frames[a, 2, 2]
    for m in range(m_count):
        out[m] = ref[m]
    return out
