"""Independent checks of the numerical kernels (:mod:`muscle_ros.model.kernels`).

Each formula of the action line exists once, in the kernels; these tests check
it against something that is *not* a second copy of it:

- the energy of every term (springs in each regime of the tension-only hinge,
  dampers, backward-Euler inertia, gravity, anchors, each field shape repelling
  and attracting, with the closest point inside a segment -- the sliding-contact
  term -- and at an end node): its gradient against central differences of the
  energy, its assembled block-tridiagonal Hessian against central differences of
  the gradient, and its value against the documented profile;
- the block-tridiagonal Cholesky against LAPACK's banded ``dpbsv``;
- forward kinematics against transforms written out by hand (Rodrigues, URDF rpy)
  and the mimic mapping of joint values;
- the Newton loop: it ends at a stationary point of the same energy;
- the fallback without numba: the very same source run as plain Python, end to
  end on a small scene with a mesh and a field, gives the compiled path's numbers.
"""
from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import lapack
from scipy.optimize import minimize_scalar

from muscle_ros.model import kernels

PROJECT_ROOT = Path(__file__).resolve().parents[1]
TEST_DIR = Path(__file__).resolve().parent

RTOL = 1e-5          # central differences with a step of 1e-7 of the length scale
ATOL_FRACTION = 1e-6  # absolute tolerance, as a fraction of the largest entry compared


# ----------------------------------------------------------------------------
# Hand-written geometry (nothing from muscle_ros)
# ----------------------------------------------------------------------------
def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def rodrigues(axis, angle):
    """Rotation by ``angle`` about ``axis``: I + sin K + (1 - cos) K^2."""
    a = unit(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def rpy(roll, pitch, yaw):
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]], dtype=float)
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]], dtype=float)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]], dtype=float)
    return rz @ ry @ rx


def transform(R=None, t=None):
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def align(u, v):
    """A rotation taking unit u to unit v (then a twist about v, for generality)."""
    u, v = unit(u), unit(v)
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(np.dot(u, v))
    R = np.eye(3) if s < 1e-12 else rodrigues(axis, math.atan2(s, c))
    return rodrigues(v, 0.4) @ R


# ----------------------------------------------------------------------------
# Calling kernels.terms on hand-built configurations
# ----------------------------------------------------------------------------
TERM_ARGS = ("pred", "seg_k", "seg_ell", "seg_delta", "seg_c", "mass", "anchor", "gravity",
             "h", "y", "x_prev", "u_prev", "rot", "centre", "radii", "shape", "repel",
             "strength", "influence", "scale", "reach", "minor", "pair_field", "pair_seg")


def no_fields():
    return dict(rot=np.zeros((0, 3, 3)), centre=np.zeros((0, 3)), radii=np.zeros((0, 3)),
                shape=np.zeros(0, np.intp), repel=np.zeros(0, bool), strength=np.zeros(0),
                influence=np.zeros(0), scale=np.zeros(0), reach=np.zeros(0),
                minor=np.zeros((0, 3)), pair_field=np.zeros(0, np.intp),
                pair_seg=np.zeros(0, np.intp))


def config(x, **over):
    """Every term switched off; ``over`` switches on what a case needs."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = len(x)
    cfg = dict(x=x, pred=x.copy(), seg_k=np.zeros(n - 1), seg_ell=np.zeros(n - 1),
               seg_delta=np.full(n - 1, 1e-6), seg_c=np.zeros(n - 1), mass=np.zeros(n),
               anchor=np.zeros(n), gravity=np.zeros(3), h=0.0, y=np.zeros((n, 3)),
               x_prev=np.zeros((n, 3)), u_prev=np.zeros((n - 1, 3)))
    cfg.update(no_fields())
    for k, v in over.items():
        cfg[k] = float(v) if k == "h" else (np.ascontiguousarray(v) if isinstance(v, np.ndarray)
                                            else v)
    return cfg


def evaluate(cfg, x=None):
    x = np.ascontiguousarray(cfg["x"] if x is None else x, dtype=np.float64)
    n = len(x)
    out = dict(grad=np.zeros((n, 3)), diag=np.zeros((n, 3, 3)), off=np.zeros((n - 1, 3, 3)),
               ndiag=np.zeros((n, 3, 3)), noff=np.zeros((n - 1, 3, 3)))
    e, neg = kernels.terms(x, *(cfg[k] for k in TERM_ARGS), out["grad"], out["diag"],
                           out["off"], out["ndiag"], out["noff"])
    out["energy"], out["neg"] = float(e), bool(neg)
    return out


def assemble(diag, off):
    """Dense symmetric matrix from diagonal blocks and upper blocks A[i, i+1]."""
    n = len(diag)
    H = np.zeros((3 * n, 3 * n))
    for i in range(n):
        H[3 * i:3 * i + 3, 3 * i:3 * i + 3] = diag[i]
    for i in range(n - 1):
        H[3 * i:3 * i + 3, 3 * i + 3:3 * i + 6] = off[i]
        H[3 * i + 3:3 * i + 6, 3 * i:3 * i + 3] = off[i].T
    return H


def exact_hessian(ev):
    return assemble(ev["diag"] + ev["ndiag"], ev["off"] + ev["noff"])


def length_scale(x):
    return float(np.max(np.linalg.norm(np.diff(x, axis=0), axis=1)))


def fd_gradient(cfg, eps):
    x = cfg["x"]
    g = np.zeros_like(x)
    for a in range(len(x)):
        for i in range(3):
            xp, xm = x.copy(), x.copy()
            xp[a, i] += eps
            xm[a, i] -= eps
            g[a, i] = (evaluate(cfg, xp)["energy"] - evaluate(cfg, xm)["energy"]) / (2 * eps)
    return g


def fd_hessian(cfg, eps):
    x = cfg["x"]
    n = len(x)
    H = np.zeros((3 * n, 3 * n))
    for a in range(n):
        for i in range(3):
            xp, xm = x.copy(), x.copy()
            xp[a, i] += eps
            xm[a, i] -= eps
            H[:, 3 * a + i] = (evaluate(cfg, xp)["grad"] - evaluate(cfg, xm)["grad"]).ravel() \
                / (2 * eps)
    return H


def assert_close(actual, expected, what):
    scale = max(float(np.max(np.abs(expected), initial=0.0)),
                float(np.max(np.abs(actual), initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=ATOL_FRACTION * scale,
                               err_msg=what)


def check_derivatives(cfg, exact_hessian_expected=True):
    """Gradient vs central differences of the energy; Hessian vs central differences
    of the gradient. Returns (evaluation, assembled Hessian, FD Hessian)."""
    ev = evaluate(cfg)
    eps = 1e-7 * length_scale(cfg["x"])
    assert np.isfinite(ev["energy"])
    assert_close(ev["grad"], fd_gradient(cfg, eps), "gradient vs central differences")
    H = exact_hessian(ev)
    H_fd = fd_hessian(cfg, eps)
    if exact_hessian_expected:
        assert_close(H, H_fd, "assembled Hessian vs central differences of the gradient")
    return ev, H, H_fd


# ----------------------------------------------------------------------------
# 1a. Springs, dampers, inertia, gravity, anchors
# ----------------------------------------------------------------------------
CHAIN = np.array([[0.00, 0.00, 0.00],
                  [0.08, 0.03, -0.02],
                  [0.15, -0.02, 0.04],
                  [0.21, 0.05, 0.09]])
DELTA = 1e-3     # m: smoothing half-width of the hinge in these cases


def segment_lengths(x):
    return np.linalg.norm(np.diff(x, axis=0), axis=1)


def spring_config(stretch):
    """CHAIN with springs whose stretch L - l is ``stretch`` (per segment)."""
    L = segment_lengths(CHAIN)
    k = np.array([120.0, 80.0, 200.0])
    return config(CHAIN, seg_k=k, seg_ell=L - np.asarray(stretch), seg_delta=np.full(3, DELTA))


SPRING_REGIMES = {
    "taut": [5 * DELTA, 3 * DELTA, 12 * DELTA],
    "slack": [-5 * DELTA, -2 * DELTA, -40 * DELTA],
    "band": [0.4 * DELTA, -0.5 * DELTA, 0.05 * DELTA],
    "mixed": [4 * DELTA, 0.3 * DELTA, -3 * DELTA],
}


@pytest.mark.parametrize("regime", sorted(SPRING_REGIMES))
def test_spring_derivatives_in_each_regime_of_the_hinge(regime):
    cfg = spring_config(SPRING_REGIMES[regime])
    s = segment_lengths(CHAIN) - cfg["seg_ell"]        # independent: the geometric stretch
    ev, H, _ = check_derivatives(cfg)
    k = cfg["seg_k"]
    u = np.diff(CHAIN, axis=0) / segment_lengths(CHAIN)[:, None]
    # the force on the first node of each segment alone (segment 0: node 0 has no other)
    force0 = -ev["grad"][0]
    if regime == "taut":
        assert np.all(s > DELTA)
        # Hooke's law above the band: tension k (L - l) along the segment
        # (rtol: the kernel's length carries SEG_EPS = 1e-6 m in quadrature)
        np.testing.assert_allclose(force0, k[0] * s[0] * u[0], rtol=1e-7)
        assert ev["energy"] > 0 and np.linalg.norm(H) > 0
    elif regime == "slack":
        assert np.all(s < -DELTA)
        # a slack spring does not push: no energy, force or stiffness at all
        assert ev["energy"] == 0.0
        assert not np.any(ev["grad"]) and not np.any(H)
    elif regime == "band":
        assert np.all(np.abs(s) < DELTA)
        # inside the band the tension is between 0 and k delta, pulling
        tension = force0 @ u[0]
        assert 0.0 < tension < k[0] * DELTA
        np.testing.assert_allclose(force0, tension * u[0], rtol=1e-7, atol=1e-15)
        assert ev["energy"] > 0 and np.linalg.norm(H) > 0
    else:
        assert s[0] > DELTA and abs(s[1]) < DELTA and s[2] < -DELTA
        # the slack segment couples nothing: the block between nodes 2 and 3 is zero
        assert not np.any(H[6:9, 9:12])
        assert np.any(H[0:3, 3:6]) and np.any(H[3:6, 6:9])


def test_hinge_is_c1_and_convex_across_the_band():
    """Tension and stiffness of one segment as its stretch sweeps through the band:
    tension continuous and non-decreasing, never negative (a spring never pushes)."""
    x = CHAIN[:2].copy()
    L = segment_lengths(x)[0]
    u = (x[1] - x[0]) / L
    tensions, energies = [], []
    stretches = np.linspace(-2 * DELTA, 2 * DELTA, 81)
    for s in stretches:
        cfg = config(x, seg_k=np.array([100.0]), seg_ell=np.array([L - s]),
                     seg_delta=np.array([DELTA]))
        ev = evaluate(cfg)
        tensions.append(ev["grad"][1] @ u)
        energies.append(ev["energy"])
    tensions, energies = np.array(tensions), np.array(energies)
    assert np.all(tensions >= 0.0)
    assert np.all(np.diff(tensions) >= -1e-12)
    # C1: the largest jump of the tension between neighbouring samples is small
    step = stretches[1] - stretches[0]
    assert np.max(np.abs(np.diff(tensions))) <= 100.0 * step * (1 + 1e-6)
    # the energy is convex along the sweep
    assert np.all(np.diff(energies, 2) >= -1e-15)
    assert tensions[0] == 0.0 and tensions[-1] > 0.0


def dynamic_config(which):
    rng = np.random.default_rng(3)
    n = len(CHAIN)
    h = 0.01
    mass = np.array([0.01, 0.02, 0.015, 0.03])
    y = CHAIN + rng.normal(scale=0.01, size=(n, 3))
    x_prev = CHAIN + rng.normal(scale=0.01, size=(n, 3))
    u_prev = np.array([unit(v) for v in np.diff(x_prev, axis=0)])
    over = dict(h=h, y=y, x_prev=x_prev, u_prev=u_prev)
    if which in ("inertia", "all"):
        over["mass"] = mass
    if which in ("damping", "all"):
        over["seg_c"] = np.array([2.0, 3.0, 1.5])
    if which == "all":
        L = segment_lengths(CHAIN)
        over.update(seg_k=np.array([120.0, 80.0, 200.0]), seg_ell=L - [5e-3, 0.3e-3, -4e-3],
                    seg_delta=np.full(3, DELTA), gravity=np.array([0.0, 0.0, -9.81]))
    return config(CHAIN, **over)


@pytest.mark.parametrize("which", ["inertia", "damping", "all"])
def test_inertia_and_damping_derivatives(which):
    cfg = dynamic_config(which)
    ev, H, _ = check_derivatives(cfg)
    assert ev["energy"] > 0 and np.linalg.norm(ev["grad"]) > 0 and np.linalg.norm(H) > 0
    if which == "inertia":
        # m/h^2 (x - y): the inertial force of one backward-Euler step
        w = cfg["mass"] / cfg["h"] ** 2
        np.testing.assert_allclose(ev["grad"], w[:, None] * (CHAIN - cfg["y"]), rtol=1e-12)
    if which == "damping":
        # quasi-static (h = 0): the dampers are off
        still = evaluate(dict(cfg, h=0.0))
        assert still["energy"] == 0.0 and not np.any(still["grad"])
        # the damper force is along the previous segment direction only
        g0 = ev["grad"][0]
        np.testing.assert_allclose(g0, (g0 @ cfg["u_prev"][0]) * cfg["u_prev"][0], rtol=1e-9)


def test_gravity_derivatives():
    mass = np.array([0.1, 0.2, 0.05, 0.3])
    g = np.array([0.3, -9.81, 0.5])
    cfg = config(CHAIN, mass=mass, gravity=g)
    ev, H, H_fd = check_derivatives(cfg)
    np.testing.assert_allclose(-ev["grad"], mass[:, None] * g[None, :], rtol=1e-12)
    np.testing.assert_allclose(ev["energy"], -np.sum(mass * (CHAIN @ g)), rtol=1e-12)
    assert not np.any(H) and not np.any(H_fd)


def test_anchor_derivatives():
    anchor = np.array([50.0, 0.0, 80.0, 10.0])
    pred = CHAIN + np.array([[0.01, -0.02, 0.005], [0.3, 0.3, 0.3],
                             [-0.01, 0.0, 0.02], [0.0, 0.004, -0.003]])
    cfg = config(CHAIN, anchor=anchor, pred=pred)
    ev, H, _ = check_derivatives(cfg)
    np.testing.assert_allclose(ev["grad"], anchor[:, None] * (CHAIN - pred), rtol=1e-12)
    assert ev["grad"][1].tolist() == [0.0, 0.0, 0.0]      # no anchor, no pull
    np.testing.assert_allclose(np.diag(H), np.repeat(anchor, 3), rtol=1e-12)


# ----------------------------------------------------------------------------
# 1b. Force fields
# ----------------------------------------------------------------------------
FIELD_ROT = rodrigues([1.0, -2.0, 0.5], 0.8)
FIELD_CENTRE = np.array([0.05, -0.02, 0.1])
ELLIPSOID_RADII = np.array([0.03, 0.02, 0.015])
CAPSULE_R, CAPSULE_HALF = 0.02, 0.05
STRENGTH, INFLUENCE = 2.0e4, 0.004
T_STAR = 0.35           # where the closest point is designed to be on an inner contact


def field_arrays(shape, repel, rot=FIELD_ROT, centre=FIELD_CENTRE):
    code = {"ellipsoid": kernels.ELLIPSOID, "metaball": kernels.METABALL,
            "capsule": kernels.CAPSULE}[shape]
    if shape == "capsule":
        radii = np.array([CAPSULE_R, CAPSULE_R, CAPSULE_HALF])
        scale, minor = CAPSULE_R, np.array([1.0, 0.0, 0.0])
    else:
        radii = ELLIPSOID_RADII.copy()
        scale = float(radii.min())
        minor = np.eye(3)[int(np.argmin(radii))]
    return dict(radii=radii, shape=code, repel=bool(repel), strength=STRENGTH,
                influence=INFLUENCE, scale=scale, reach=1.0, minor=minor,
                rot=np.asarray(rot, dtype=float), centre=np.asarray(centre, dtype=float))


def stack_fields(fields, pair_field, pair_seg):
    return dict(rot=np.array([f["rot"] for f in fields]),
                centre=np.array([f["centre"] for f in fields]),
                radii=np.array([f["radii"] for f in fields]),
                shape=np.array([f["shape"] for f in fields], dtype=np.intp),
                repel=np.array([f["repel"] for f in fields], dtype=bool),
                strength=np.array([f["strength"] for f in fields]),
                influence=np.array([f["influence"] for f in fields]),
                scale=np.array([f["scale"] for f in fields]),
                reach=np.array([f["reach"] for f in fields]),
                minor=np.array([f["minor"] for f in fields]),
                pair_field=np.array(pair_field, dtype=np.intp),
                pair_seg=np.array(pair_seg, dtype=np.intp))


def scaled_radius(field, point):
    """rho of a world point, from the field's definition (fields.py's docstring)."""
    p = field["rot"].T @ (point - field["centre"])
    if field["shape"] == kernels.CAPSULE:
        half = field["radii"][2]
        axis_point = np.array([0.0, 0.0, min(max(p[2], -half), half)])
        return float(np.linalg.norm(p - axis_point) / field["radii"][0])
    return float(np.linalg.norm(p / field["radii"]))


def closest_parameter(field, xa, xb):
    """t in [0, 1] of the segment's deepest point, by a bounded scalar search."""
    f = lambda t: scaled_radius(field, xa + t * (xb - xa))  # noqa: E731
    r = minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12})
    return min((float(r.fun), float(r.x)), (f(0.0), 0.0), (f(1.0), 1.0))[::-1]


def profile_energy(field, rho):
    """Documented profile (fields.py): wall for ellipsoid and capsule, metaball density."""
    k, h, s = field["strength"], field["influence"], field["scale"]
    if field["shape"] == kernels.METABALL:
        rr = 1.0 + h / s
        w = max(1.0 - rho * rho / (rr * rr), 0.0) ** 3
        return (0.5 if field["repel"] else -0.5) * k * s * s * w
    d = s * (rho - 1.0)
    if field["repel"]:
        return 0.5 * k * (h - d) ** 2 if d < h else 0.0
    if d <= 0.0:
        return -k * h * h / 6.0
    return -k * h * h / 6.0 * (1.0 - d * d / (h * h)) ** 3 if d < h else 0.0


def target_rho(shape, repel, level):
    """Scaled radius of the contact: ``exact`` where the normal curvature is >= 0
    (gamma >= 0, the assembled Hessian is exact), ``clipped`` where it is < 0."""
    s = CAPSULE_R if shape == "capsule" else float(ELLIPSOID_RADII.min())
    h = INFLUENCE
    if shape == "metaball":
        rr = 1.0 + h / s
        # gamma >= 0 where rho^2 / rr^2 >= 1/5 (repel), <= 1/5 (attract)
        v = {("repel", "exact"): 0.5, ("repel", "clipped"): 0.1,
             ("attract", "exact"): 0.1, ("attract", "clipped"): 0.5}[
            ("repel" if repel else "attract", level)]
        return rr * math.sqrt(v)
    if repel:
        d = {"exact": 0.4 * h, "inside": -0.2 * s}[level]        # a repelling wall: gamma = k s^2
    else:
        # attract: gamma >= 0 for d / h <= 1/sqrt(5)
        d = {"exact": 0.3 * h, "clipped": 0.7 * h}[level]
    return 1.0 + d / s


def local_segment(shape, rho, where):
    """Segment end points in the field's local frame with the deepest point at scaled
    radius ``rho``, at t = T_STAR (``inner``, ``cap_inner``) or at node a / b."""
    if shape == "capsule":
        r, half = CAPSULE_R, CAPSULE_HALF
        L = 0.04
        if where.startswith("cap"):
            base = np.array([0.0, 0.0, half])
            m = unit([0.3, 0.2, 0.9])
        else:
            base = np.array([0.0, 0.0, 0.01])
            m = np.array([math.cos(0.6), math.sin(0.6), 0.0])
        w = unit(np.cross(m, [0.0, 1.0, 0.0])) if where.startswith("cap") \
            else unit([-m[1], m[0], 0.7])
        p0 = base + rho * r * m
        if where in ("inner", "cap_inner"):
            return p0 - T_STAR * L * w, p0 + (1 - T_STAR) * L * w
        away = L * (0.6 * m + 0.8 * w)
        return (p0, p0 + away) if where in ("end_a", "cap_end") else (p0 + away, p0)
    n = unit([0.3, -0.5, 0.8])
    d = unit(np.cross(n, [1.0, 0.0, 0.0]))
    Lq = 1.2
    q0 = rho * n
    if where == "inner":
        qa, qb = q0 - T_STAR * Lq * d, q0 + (1 - T_STAR) * Lq * d
    else:
        away = Lq * (0.6 * n + 0.8 * d)
        qa, qb = (q0, q0 + away) if where == "end_a" else (q0 + away, q0)
    return ELLIPSOID_RADII * qa, ELLIPSOID_RADII * qb


FIELD_CASES = [
    # shape, repel, level, where
    ("ellipsoid", True, "exact", "inner"),
    ("ellipsoid", True, "exact", "end_a"),
    ("ellipsoid", True, "exact", "end_b"),
    ("ellipsoid", True, "inside", "inner"),
    ("ellipsoid", False, "exact", "inner"),
    ("ellipsoid", False, "exact", "end_a"),
    ("ellipsoid", False, "clipped", "inner"),
    ("metaball", True, "exact", "inner"),
    ("metaball", True, "exact", "end_b"),
    ("metaball", True, "clipped", "inner"),
    ("metaball", False, "exact", "inner"),
    ("metaball", False, "exact", "end_a"),
    ("metaball", False, "clipped", "end_a"),
    ("capsule", True, "exact", "inner"),
    ("capsule", True, "exact", "end_a"),
    ("capsule", True, "exact", "end_b"),
    ("capsule", True, "inside", "inner"),
    ("capsule", False, "exact", "inner"),
    ("capsule", False, "exact", "end_b"),
    ("capsule", False, "clipped", "inner"),
    ("capsule", True, "exact", "cap_end"),
    ("capsule", False, "exact", "cap_end"),
]

# The contact on a capsule's round cap with the closest point strictly inside the
# segment: the sliding-contact term there has all three components (on the straight
# part the axial one drops out).
FIELD_CASES += [
    ("capsule", True, "exact", "cap_inner"),
    ("capsule", False, "exact", "cap_inner"),
]


def field_config(shape, repel, level, where):
    field = field_arrays(shape, repel)
    rho = target_rho(shape, repel, level)
    pa, pb = local_segment(shape, rho, where)
    x = np.array([FIELD_CENTRE + FIELD_ROT @ pa, FIELD_CENTRE + FIELD_ROT @ pb])
    cfg = config(x, **stack_fields([field], [0], [0]))
    return cfg, field, rho


@pytest.mark.parametrize("shape,repel,level,where", FIELD_CASES)
def test_field_derivatives(shape, repel, level, where):
    cfg, field, rho = field_config(shape, repel, level, where)
    xa, xb = cfg["x"]
    # the configuration is what it claims to be (independent closest point search)
    t, rho_found = closest_parameter(field, xa, xb)
    np.testing.assert_allclose(rho_found, rho, rtol=1e-8)
    if where.endswith("inner"):
        assert abs(t - T_STAR) < 1e-5
    elif where in ("end_a", "cap_end"):
        assert t < 1e-6
    else:
        assert t > 1 - 1e-6
    # the pair is active: energy as documented, a force, and it is the field's alone
    ev, H, H_fd = check_derivatives(cfg, exact_hessian_expected=(level != "clipped"))
    assert ev["energy"] != 0.0 and np.linalg.norm(ev["grad"]) > 0
    np.testing.assert_allclose(ev["energy"], profile_energy(field, rho), rtol=1e-9)
    off = evaluate(dict(cfg, **no_fields()))
    assert off["energy"] == 0.0 and not np.any(off["grad"])
    # the envelope theorem: the force is shared (1 - t) : t between the end nodes
    ga, gb = np.linalg.norm(ev["grad"], axis=1)
    np.testing.assert_allclose([ga, gb], np.array([1 - t, t]) * (ga + gb), rtol=1e-6,
                               atol=1e-9 * (ga + gb))
    # the end of a contact at a node couples nothing to the other node
    if not where.endswith("inner"):
        assert np.max(np.abs(H_fd[0:3, 3:6])) <= 1e-6 * np.max(np.abs(H_fd))
    # negative curvature exists across the normal of a repelling field (the energy
    # falls off sideways) and along the segment of a sliding contact
    assert ev["neg"] == (repel or where.endswith("inner"))
    if level == "clipped":
        # gamma < 0 clipped at 0: the assembled Hessian exceeds the exact one by a
        # positive semidefinite, non-zero matrix (rank one along the normal)
        diff = H - H_fd
        eig = np.linalg.eigvalsh(0.5 * (diff + diff.T))
        big = np.max(np.abs(H_fd))
        assert eig[0] >= -ATOL_FRACTION * big
        assert eig[-1] > 1e-3 * big
        assert eig[-2] <= 1e-5 * big


def test_all_terms_together_on_one_chain():
    """Springs in three regimes, dampers, inertia, gravity, anchors, a repelling
    ellipsoid on segment 1 and an attracting capsule on segment 2 (both contacts
    inside their segments), all at once: derivatives, and energy = sum of the parts."""
    ell = field_arrays("ellipsoid", True)
    cap = field_arrays("capsule", False)
    pa, pb = local_segment("ellipsoid", target_rho("ellipsoid", True, "exact"), "inner")
    ca, cb = local_segment("capsule", target_rho("capsule", False, "exact"), "inner")
    x0 = np.array([0.0, 0.0, 0.0])
    x1 = np.array([0.07, 0.02, -0.01])
    x2 = x1 + np.linalg.norm(pb - pa) * unit([0.2, 1.0, 0.3])
    x3 = x2 + np.linalg.norm(cb - ca) * unit([1.0, 0.1, -0.4])
    x4 = x3 + np.array([0.05, -0.03, 0.02])
    x = np.array([x0, x1, x2, x3, x4])
    for f, (la, lb), (wa, wb) in ((ell, (pa, pb), (x1, x2)), (cap, (ca, cb), (x2, x3))):
        R = align(lb - la, wb - wa)
        f["rot"], f["centre"] = R, wa - R @ la
        np.testing.assert_allclose(f["centre"] + R @ lb, wb, atol=1e-15)
    L = segment_lengths(x)
    rng = np.random.default_rng(7)
    parts = dict(
        springs=dict(seg_k=np.array([100.0, 150.0, 90.0, 60.0]),
                     seg_ell=L - [4e-3, 0.2e-3, -0.3e-3, -5e-3], seg_delta=np.full(4, DELTA)),
        dampers=dict(seg_c=np.array([1.0, 2.0, 0.5, 3.0])),
        inertia=dict(mass=np.array([0.01, 0.02, 0.02, 0.01, 0.03])),
        anchors=dict(anchor=np.array([40.0, 0.0, 0.0, 25.0, 60.0]),
                     pred=x + rng.normal(scale=0.005, size=x.shape)),
        fields=stack_fields([ell, cap], [0, 1], [1, 2]),
    )
    dyn = dict(h=0.005, y=x + rng.normal(scale=0.004, size=x.shape),
               x_prev=x + rng.normal(scale=0.004, size=x.shape))
    dyn["u_prev"] = np.array([unit(v) for v in np.diff(dyn["x_prev"], axis=0)])
    gravity = dict(gravity=np.array([0.0, -9.81, 0.0]), mass=parts["inertia"]["mass"])
    everything = {}
    for p in parts.values():
        everything.update(p)
    everything.update(dyn)
    everything.update(gravity)
    cfg = config(x, **everything)
    ev, H, H_fd = check_derivatives(cfg)
    # additivity: each part on its own (inertia without gravity, gravity separately)
    total = 0.0
    for name, p in parts.items():
        extra = dyn if name in ("dampers", "inertia") else {}
        part = evaluate(config(x, **p, **extra))["energy"]
        assert part != 0.0, name
        total += part
    total += evaluate(config(x, **gravity))["energy"]
    np.testing.assert_allclose(ev["energy"], total, rtol=1e-12)
    # both field pairs are active (each moves the energy)
    for keep, seg in ((0, 1), (1, 2)):
        only_one = stack_fields([ell, cap], [keep], [seg])
        assert evaluate(dict(cfg, **only_one))["energy"] != ev["energy"]


# ----------------------------------------------------------------------------
# 2. The block-tridiagonal solve against LAPACK dpbsv
# ----------------------------------------------------------------------------
def random_spd_blocks(n, rng):
    """A = L L^T with L lower block-bidiagonal: SPD and block-tridiagonal."""
    Ld = np.array([np.tril(rng.normal(size=(3, 3))) + 2.0 * np.eye(3) for _ in range(n)])
    for b in Ld:
        np.fill_diagonal(b, np.abs(np.diag(b)) + 0.5)
    Lo = rng.normal(size=(n - 1, 3, 3))
    diag = np.empty((n, 3, 3))
    off = np.empty((n - 1, 3, 3))
    for i in range(n):
        diag[i] = Ld[i] @ Ld[i].T + (Lo[i - 1] @ Lo[i - 1].T if i > 0 else 0.0)
    for i in range(n - 1):
        off[i] = Ld[i] @ Lo[i].T            # A[i, i+1] = L[i,i] L[i+1,i]^T
    return diag, off


def lapack_reference(diag, off, rhs, free, reg):
    n = len(diag)
    A = assemble(diag, off)
    for i in range(n):
        if free[i]:
            A[3 * i:3 * i + 3, 3 * i:3 * i + 3] += reg * np.eye(3)
    b = rhs.ravel().copy()
    for i in range(n):
        if not free[i]:
            A[3 * i:3 * i + 3, :] = 0.0
            A[:, 3 * i:3 * i + 3] = 0.0
            A[3 * i:3 * i + 3, 3 * i:3 * i + 3] = np.eye(3)
            b[3 * i:3 * i + 3] = 0.0
    kd = 5
    m = 3 * n
    ab = np.zeros((kd + 1, m))
    for j in range(m):
        for i in range(max(0, j - kd), j + 1):
            ab[kd + i - j, j] = A[i, j]
    assert np.all(A[np.abs(np.subtract.outer(np.arange(m), np.arange(m))) > kd] == 0.0)
    _, xs, info = lapack.dpbsv(ab, b[:, None], lower=0)
    return A, b, xs[:, 0], info


def solve(diag, off, rhs, free, reg):
    out = np.full(rhs.shape, np.nan)
    ok = kernels.block_tridiagonal_solve(np.ascontiguousarray(diag), np.ascontiguousarray(off),
                                         np.ascontiguousarray(rhs), np.asarray(free, dtype=bool),
                                         float(reg), out)
    return bool(ok), out


@pytest.mark.parametrize("seed,n,fixed,reg", [
    (0, 6, [], 0.0),
    (1, 8, [0, 7], 0.0),
    (2, 7, [2, 3, 6], 0.3),
    (3, 9, [4], 1e-6),
    (4, 2, [], 0.0),
    (5, 5, [1, 3], 0.0),
])
def test_block_tridiagonal_solve_matches_lapack_dpbsv(seed, n, fixed, reg):
    rng = np.random.default_rng(seed)
    diag, off = random_spd_blocks(n, rng)
    free = np.ones(n, dtype=bool)
    free[fixed] = False
    rhs = rng.normal(size=(n, 3))            # non-zero on fixed nodes too: ignored there
    A, b, ref, info = lapack_reference(diag, off, rhs, free, reg)
    assert info == 0
    ok, out = solve(diag, off, rhs, free, reg)
    assert ok
    np.testing.assert_allclose(out.ravel(), ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(ref)))
    np.testing.assert_allclose(A @ out.ravel(), b, rtol=1e-9, atol=1e-10 * np.max(np.abs(b)))
    assert np.all(out[~free] == 0.0)
    assert np.all(out[free] != 0.0)


def test_block_tridiagonal_solve_refuses_an_indefinite_system():
    rng = np.random.default_rng(11)
    n = 5
    rhs = rng.normal(size=(n, 3))
    free = np.ones(n, dtype=bool)
    # (a) one diagonal block with a negative eigenvalue
    diag, off = random_spd_blocks(n, rng)
    diag[2] -= 1.5 * np.max(np.linalg.eigvalsh(diag[2])) * np.eye(3)
    assert lapack_reference(diag, off, rhs, free, 0.0)[3] > 0
    assert solve(diag, off, rhs, free, 0.0)[0] is False
    # (b) every diagonal block definite, the coupling too strong: [[I, 2I], [2I, I]]
    diag = np.array([np.eye(3)] * n)
    off = np.zeros((n - 1, 3, 3))
    off[1] = 2.0 * np.eye(3)
    assert np.min(np.linalg.eigvalsh(assemble(diag, off))) < 0
    assert lapack_reference(diag, off, rhs, free, 0.0)[3] > 0
    assert solve(diag, off, rhs, free, 0.0)[0] is False
    # ... definite once the regularisation shifts it (eigenvalues 1 - 2 + reg > 0) ...
    ok, out = solve(diag, off, rhs, free, 1.5)
    _, _, ref, info = lapack_reference(diag, off, rhs, free, 1.5)
    assert ok and info == 0
    np.testing.assert_allclose(out.ravel(), ref, rtol=1e-10)
    # ... or once one of the two coupled nodes is fixed
    free[2] = False
    ok, out = solve(diag, off, rhs, free, 0.0)
    _, _, ref, info = lapack_reference(diag, off, rhs, free, 0.0)
    assert ok and info == 0
    np.testing.assert_allclose(out.ravel(), ref, rtol=1e-10)


# ----------------------------------------------------------------------------
# 3. Forward kinematics against hand-written transforms
# ----------------------------------------------------------------------------
def test_forward_kinematics_against_hand_written_transforms():
    # bones: 0 root, 1 upper, 2 slider, 3 tool (fixed to 2), 4 branch (on 1)
    axis_r = unit([1.0, 2.0, -2.0])
    axis_p = unit([0.0, 0.6, 0.8])
    axis_b = unit([-0.3, 0.1, 1.0])
    o0 = transform(rpy(0.1, 0.0, -0.2), [0.1, 0.2, 0.3])
    o1 = transform(None, [0.0, 0.0, -0.25])
    o2 = transform(rpy(0.3, -0.2, 0.5), [0.02, -0.01, 0.05])
    o3 = transform(rpy(-0.4, 0.7, 0.1), [0.0, 0.05, 0.0])
    origin = np.array([o0, o1, o2, o3])
    axis = np.array([axis_r, axis_p, [0.0, 0.0, 1.0], axis_b])
    kind = np.array([kernels.REVOLUTE, kernels.PRISMATIC, kernels.FIXED, kernels.REVOLUTE],
                    dtype=np.intp)
    parent = np.array([0, 1, 2, 1], dtype=np.intp)
    child = np.array([1, 2, 3, 4], dtype=np.intp)
    for q in ([0.7, 0.12, 5.0, -1.1], [-2.5, -0.03, 0.0, 0.4], [0.0, 0.0, 0.0, 0.0]):
        q = np.array(q, dtype=np.float64)
        out = np.full((5, 4, 4), np.nan)
        kernels.forward_kinematics(origin, axis, kind, parent, child, q, 0, out)
        T1 = o0 @ transform(rodrigues(axis_r, q[0]))
        T2 = T1 @ o1 @ transform(None, axis_p * q[1])
        T3 = T2 @ o2                                # a fixed joint ignores its value
        T4 = T1 @ o3 @ transform(rodrigues(axis_b, q[3]))
        np.testing.assert_allclose(out[0], np.eye(4), atol=0)
        for b, T in ((1, T1), (2, T2), (3, T3), (4, T4)):
            np.testing.assert_allclose(out[b], T, rtol=0, atol=1e-14, err_msg=f"bone {b}")
    # the rotation sense: +90 deg about z takes x to y
    out = np.empty((2, 4, 4))
    kernels.forward_kinematics(np.eye(4)[None].copy(), np.array([[0.0, 0.0, 1.0]]),
                               np.array([kernels.REVOLUTE], dtype=np.intp),
                               np.array([0], dtype=np.intp), np.array([1], dtype=np.intp),
                               np.array([math.pi / 2]), 0, out)
    np.testing.assert_allclose(out[1, :3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_joint_values_mimic_mapping():
    # input joints: a, b. Joints: a, b, c mimics a (-0.5 a + 0.1), d fixed, e mimics b (2 b)
    q_input = np.array([0.8, -0.3])
    src = np.array([0, 1, 0, 2, 1], dtype=np.intp)        # 2 == len(q_input): the constant 0
    mul = np.array([1.0, 1.0, -0.5, 1.0, 2.0])
    off = np.array([0.0, 0.0, 0.1, 0.0, 0.0])
    out = np.full(5, np.nan)
    kernels.joint_values(q_input, src, mul, off, out)
    np.testing.assert_allclose(out, [0.8, -0.3, -0.5 * 0.8 + 0.1, 0.0, -0.6], rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------
# 4. Newton ends at a stationary point of the energy
# ----------------------------------------------------------------------------
def newton_case(which):
    n = 9
    s = np.linspace(0.0, 1.0, n)
    x0 = np.stack([-0.1 + 0.2 * s, 0.045 * np.sin(math.pi * s), 0.003 * s], axis=1)
    L0 = segment_lengths(x0)
    seg_k = np.full(n - 1, 200.0)
    over = dict(seg_k=seg_k, seg_ell=np.zeros(n - 1), seg_delta=1e-5 * L0,
                mass=np.full(n, 0.01), gravity=np.array([0.0, 0.0, -9.81]))
    if which == "wrap":
        # a repelling ellipsoid under the line: it must wrap round it
        f = field_arrays("ellipsoid", True, rot=rodrigues([0.2, 0.1, 1.0], 0.5),
                         centre=np.array([0.0, -0.01, 0.0]))
        f["strength"], f["influence"] = 1e5, 0.002
        over.update(stack_fields([f], [0] * (n - 1), range(n - 1)))
    else:
        # one backward-Euler step with dampers, anchors and an attracting capsule
        # (axis along z, across the line's plane; the middle node h/2 outside it)
        f = field_arrays("capsule", False, rot=rodrigues([0.0, 0.0, 1.0], 0.3),
                         centre=np.array([0.0, 0.045 + CAPSULE_R + 0.5 * INFLUENCE, 0.0]))
        over.update(stack_fields([f], [0] * (n - 1), range(n - 1)))
        rng = np.random.default_rng(5)
        x_prev = x0 + rng.normal(scale=0.002, size=x0.shape)
        over.update(h=0.002, y=x0 + rng.normal(scale=0.003, size=x0.shape), x_prev=x_prev,
                    u_prev=np.array([unit(v) for v in np.diff(x_prev, axis=0)]),
                    seg_c=np.full(n - 1, 0.5), anchor=np.full(n, 5.0),
                    pred=x0 + rng.normal(scale=0.003, size=x0.shape))
    cfg = config(x0, **over)
    free = np.ones(n, dtype=bool)
    free[[0, n - 1]] = False
    tension = float(seg_k[0] * L0.mean())
    return cfg, free, np.full(n, tension)


@pytest.mark.parametrize("which", ["wrap", "dynamic_step"])
def test_minimise_ends_at_a_stationary_point(which):
    cfg, free, node_scale = newton_case(which)
    tol = 1e-9
    x0 = cfg["x"].copy()
    reg0 = 1e-9 * float(cfg["seg_k"].max())
    x, it, res = kernels.minimise(x0.copy(), free, *(cfg[k] for k in TERM_ARGS), node_scale,
                                  np.array([0], dtype=np.intp), tol, 200, reg0)
    assert 0 < it < 200
    assert res.shape == (1,) and res[0] <= tol
    ev = evaluate(cfg, x)
    g = np.linalg.norm(ev["grad"], axis=1)
    assert np.all(g[free] <= tol * node_scale[free])
    np.testing.assert_array_equal(x[~free], x0[~free])
    assert np.max(np.linalg.norm(x - x0, axis=1)) > 1e-3           # it did move
    assert ev["energy"] < evaluate(cfg, x0)["energy"]
    # the field shapes the answer: without it the same nodes are not stationary
    bare = evaluate(dict(cfg, x=x, **no_fields()))
    assert np.max(np.linalg.norm(bare["grad"], axis=1)[free] / node_scale[free]) > 1e3 * tol
    if which == "wrap":
        f = dict(rot=cfg["rot"][0], centre=cfg["centre"][0], radii=cfg["radii"][0],
                 shape=int(cfg["shape"][0]))
        rho = [closest_parameter(f, x[i], x[i + 1])[1] for i in range(len(x) - 1)]
        assert min(rho) > 0.99                     # round the obstacle, not through it


def test_a_cut_step_damps_the_next_one_and_a_full_step_undamps_it():
    """The regularisation rule after the line search, muscle by muscle: a step cut to
    DAMP_BELOW or less multiplies it by REG_GROWTH -- from 1e-12 when it is 0, held at
    REG_MAX without stopping the muscle; a full step returns it to reg0; a step between
    the two, an inactive muscle and a refused (still searching) one leave it."""
    m = 6
    reg0 = 0.0
    active = np.array([True, True, True, False, True, True])
    searching = np.array([False, False, False, False, True, False])
    alpha = np.array([kernels.DAMP_BELOW, 1.0, 0.5, kernels.DAMP_BELOW, kernels.DAMP_BELOW,
                      kernels.DAMP_BELOW / 8])
    reg = np.array([0.0, 5.0, 5.0, 5.0, 5.0, kernels.REG_MAX / 2])
    kernels._damp_after_search(active, searching, alpha, reg, reg0, m)
    np.testing.assert_array_equal(
        reg, [1e-12 * kernels.REG_GROWTH, reg0, 5.0, 5.0, 5.0, kernels.REG_MAX])
    assert active.tolist() == [True, True, True, False, True, True]
    for _ in range(40):                    # cut after cut: capped, never inf
        kernels._damp_after_search(active, searching, alpha, reg, reg0, m)
    assert reg[0] == kernels.REG_MAX and reg[5] == kernels.REG_MAX
    assert np.all(np.isfinite(reg))


# ----------------------------------------------------------------------------
# 5. The fallback runs the same source, end to end
# ----------------------------------------------------------------------------
FALLBACK_FIELD = """fields:
  - {name: elbow_pad, shape: capsule, effect: repel, bone: humerus,
     centre: [0.0, 0.0, -0.3], rpy: [1.5707963, 0, 0], radius: 0.03,
     half_length: 0.1, strength: 1.0e+5, influence: 0.004}
solver: {tolerance: 1.0e-10, max_iterations: 100}
"""


def run_small_scene():
    """Two 8-node muscles with small meshes and one capsule round the elbow: five
    quasi-static postures, then five dynamic ones. Returns JSON-ready lists."""
    from muscle_ros import Scene, synthetic

    text = synthetic.mesh_scene_yaml(n_muscles=2, rings=6, sides=5) + FALLBACK_FIELD
    scene = Scene.from_yaml(text)
    out = []
    for q in np.linspace(0.3, 1.8, 5):
        r = scene.update({"elbow": float(q)})
        out.append(dict(mode="quasi_static", nodes=r.arrays.nodes.tolist(),
                        vertices=r.arrays.vertices.tolist(), converged=bool(r.converged)))
    scene.set_options(mode="dynamic")
    for i, q in enumerate(np.linspace(1.8, 1.0, 5)):
        r = scene.update({"elbow": float(q)}, t=0.01 * i)
        out.append(dict(mode="dynamic", nodes=r.arrays.nodes.tolist(),
                        vertices=r.arrays.vertices.tolist(), converged=bool(r.converged)))
    return out


FALLBACK_SCRIPT = """
import json, sys
sys.path.insert(0, {test_dir!r})
from muscle_ros.model import kernels
assert kernels.AVAILABLE is False, "the fallback is not active"
import test_kernels
print(json.dumps(dict(available=kernels.AVAILABLE, run=test_kernels.run_small_scene())))
"""


def run_in_subprocess(disable_numba: bool):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(PROJECT_ROOT)] + (
        [env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["MUSCLE_ROS_NO_NUMBA"] = "1" if disable_numba else "0"
    script = FALLBACK_SCRIPT.format(test_dir=str(TEST_DIR))
    if not disable_numba:
        script = script.replace("assert kernels.AVAILABLE is False", "assert kernels.AVAILABLE")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", script], env=env, cwd=str(PROJECT_ROOT),
                          capture_output=True, text=True, timeout=600)
    elapsed = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), elapsed


def test_fallback_without_numba_gives_the_compiled_numbers():
    fallback, elapsed = run_in_subprocess(disable_numba=True)
    print(f"pure-Python fallback subprocess: {elapsed:.1f} s")
    assert fallback["available"] is False
    run = fallback["run"]
    assert [r["mode"] for r in run] == ["quasi_static"] * 5 + ["dynamic"] * 5
    assert all(r["converged"] for r in run[:5])
    if importlib.util.find_spec("numba") is None:
        pytest.skip("numba is not installed: no compiled path to compare the fallback with")
    if kernels.AVAILABLE:
        compiled = run_small_scene()
    else:       # this process runs the fallback itself (MUSCLE_ROS_NO_NUMBA set)
        compiled = run_in_subprocess(disable_numba=False)[0]["run"]
    assert len(compiled) == len(run)
    for i, (a, b) in enumerate(zip(run, compiled)):
        na, nb = np.array(a["nodes"]), np.array(b["nodes"])
        va, vb = np.array(a["vertices"]), np.array(b["vertices"])
        assert na.shape == nb.shape and va.shape == vb.shape and len(va) > 0
        np.testing.assert_allclose(na, nb, rtol=0, atol=1e-9, err_msg=f"nodes, posture {i}")
        np.testing.assert_allclose(va, vb, rtol=0, atol=1e-9, err_msg=f"vertices, posture {i}")
    # the postures differ from each other, and the capsule is in contact
    assert np.max(np.abs(np.array(run[0]["nodes"]) - np.array(run[4]["nodes"]))) > 1e-3
    assert np.max(np.abs(np.array(run[5]["nodes"]) - np.array(run[9]["nodes"]))) > 1e-4


def test_the_fallback_scene_touches_its_field():
    """The scene of the fallback test is not trivially field-free: at the flexed
    postures the capsule moves the line (against the same scene without it)."""
    from muscle_ros import Scene, synthetic

    with_field = Scene.from_yaml(synthetic.mesh_scene_yaml(n_muscles=2, rings=6, sides=5)
                                 + FALLBACK_FIELD)
    without = Scene.from_yaml(synthetic.mesh_scene_yaml(n_muscles=2, rings=6, sides=5)
                              + "solver: {tolerance: 1.0e-10, max_iterations: 100}\n")
    a = with_field.update({"elbow": 0.675}, meshes=False).arrays.nodes
    b = without.update({"elbow": 0.675}, meshes=False).arrays.nodes
    assert np.max(np.linalg.norm(a - b, axis=1)) > 1e-3
