"""One-sided fields (``side: +x`` ...), the counterpart of OpenSim's wrap ``quadrant``.

OpenSim's constrained wrap (WrapCylinder / WrapEllipsoid ``quadrant``) lets the path
touch the object only in the active half (the local coordinate of that sign): it routes
the path round that side, and a path whose tangent points would fall in the other half
does not wrap. The scene's field is the wall of the allowed half of the shape: the
shape cut by the plane through its centre across the side's axis, the edge rounded
(``D = smax(rho - 1, -u)``, u the contact point's scaled coordinate on the axis). A
line pressing on the allowed side is pushed out over it; a line in the other half is
free (held off the cut plane by the band). Checked: both, the gradient against finite
differences and the energy across the rounded edge (C1), the scene format, random
jumps.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from muscle_ros import Scene
from muscle_ros.model import kernels
from muscle_ros.model.errors import SceneError

R = 0.02


def scene_doc(side, shape="ellipsoid", y0=0.005, n=9, extra=None):
    """A straight line along x at height y0 through a field of radius R at the origin."""
    f = {"name": "f", "shape": shape, "effect": "repel", "bone": "base",
         "centre": [0.0, 0.0, 0.0], "side": side, "strength": 3e4, "influence": 0.002}
    if shape == "capsule":
        f.update(radius=R, half_length=0.05)
    else:
        f["radii"] = [R, R, R]
    f.update(extra or {})
    nodes = [{"position": [-0.1 + 0.2 * i / (n - 1), y0, 0.0],
              "bone": "end" if i == n - 1 else "base"} for i in range(n)]
    return {"skeleton": {"bones": ["base", "end"], "joints": [
        {"name": "j", "type": "revolute", "parent": "base", "child": "end",
         "axis": [0, 0, 1]}]}, "muscles": [{"name": "m", "nodes": nodes}], "fields": [f]}


def min_radius(x, capsule=False, samples=2001):
    t = np.linspace(0, 1, samples)[:, None]
    best = np.inf
    for a, b in zip(x[:-1], x[1:]):
        p = a + t * (b - a)
        if capsule:
            p = p[:, :2]
        best = min(best, np.linalg.norm(p, axis=1).min())
    return best


@pytest.mark.parametrize("shape", ["ellipsoid", "capsule"])
def test_a_line_pressing_on_the_allowed_side_is_pushed_out_on_that_side(shape):
    """The chord passes 12 mm above the centre of a 20 mm object (u = +0.6, nearer the
    curved allowed surface than the cut plane): ``side: +y`` lifts it out over the +y
    side onto the surface, as a field acting on every side does."""
    sc = Scene.from_yaml(yaml.safe_dump(scene_doc("+y", shape, y0=0.012)))
    x = sc.update({"j": 0.0})["m"].nodes
    every = Scene.from_yaml(yaml.safe_dump(scene_doc("all", shape, y0=0.012))).update(
        {"j": 0.0})["m"].nodes
    assert (x[1:-1, 1] > 0).all()
    assert min_radius(x, shape == "capsule") >= R * (1 - 1e-3)
    np.testing.assert_allclose(x, every, atol=1e-9)       # the cut plane is not reached


@pytest.mark.parametrize("shape", ["ellipsoid", "capsule"])
def test_a_line_in_the_forbidden_half_is_free(shape):
    """A chord 5 mm below the centre (u = -0.25 for ``side: +y``, beyond the 2 mm band of
    the cut plane): the field does nothing -- the line stays straight through the object,
    as OpenSim's path does where the quadrant forbids the wrap. A field on every side
    lifts the same line out."""
    sc = Scene.from_yaml(yaml.safe_dump(scene_doc("+y", shape, y0=-0.005)))
    r = sc.update({"j": 0.0})
    assert r.converged
    np.testing.assert_allclose(r["m"].nodes[:, 1], -0.005, atol=1e-12)
    every = Scene.from_yaml(yaml.safe_dump(scene_doc("all", shape, y0=-0.005))).update(
        {"j": 0.0})
    assert min_radius(every["m"].nodes, shape == "capsule") >= R * (1 - 1e-3)


@pytest.mark.parametrize("shape", ["ellipsoid", "capsule"])
def test_a_line_deep_behind_the_cut_plane_leaves_through_it(shape):
    """A chord 5 mm above the centre (u = +0.25) is nearer the cut plane than the curved
    surface: it leaves the allowed half through the plane (the nearest way out, with a
    bounded force) and rests beyond the plane's band on the free side."""
    sc = Scene.from_yaml(yaml.safe_dump(scene_doc("+y", shape, y0=0.005)))
    r = sc.update({"j": 0.0})
    x = r["m"].nodes
    assert r.converged and np.isfinite(x).all()
    assert (x[:, 1] <= 0.005).all() and x[1:-1, 1].min() < -0.0015


def test_the_side_follows_the_field_frame():
    """``rpy`` turns the field: +x of a field turned 90 deg about z is +y of the scene."""
    turned = scene_doc("+x", y0=0.012, extra={"rpy": [0.0, 0.0, math.pi / 2]})
    x = Scene.from_yaml(yaml.safe_dump(turned)).update({"j": 0.0})["m"].nodes
    assert (x[1:-1, 1] > 0).all() and min_radius(x) >= R * (1 - 1e-3)
    turned = scene_doc("+x", y0=-0.005, extra={"rpy": [0.0, 0.0, math.pi / 2]})
    x = Scene.from_yaml(yaml.safe_dump(turned)).update({"j": 0.0})["m"].nodes
    np.testing.assert_allclose(x[:, 1], -0.005, atol=1e-12)


# ---------------------------------------------------------------------------
# the energy across the blend, through kernels.terms
# ---------------------------------------------------------------------------
def field_terms(x, shape_code, side_code, radii, rot=None, influence=0.004, strength=1e3):
    """Energy and gradient (N, 3) of one field on the polyline x (no springs)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = len(x)
    rot = np.eye(3) if rot is None else rot
    scale = radii[0] if shape_code == kernels.CAPSULE else radii.min()
    minor = np.eye(3)[0 if shape_code == kernels.CAPSULE else int(np.argmin(radii))]
    z3, zs = np.zeros((n, 3)), np.zeros((n - 1, 3))
    grad, diag, off = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n - 1, 3, 3))
    ndiag, noff = np.zeros((n, 3, 3)), np.zeros((n - 1, 3, 3))
    e, _ = kernels.terms(
        x, x.copy(), np.zeros(n - 1), np.zeros(n - 1), np.full(n - 1, 1e-6), np.zeros(n - 1),
        np.zeros(n), np.zeros(n), np.zeros(3), 0.0, z3, z3, zs,
        rot[None].copy(), np.zeros((1, 3)), radii[None].astype(float),
        np.array([shape_code + kernels.SIDE_STRIDE * side_code], dtype=np.intp),
        np.array([True]), np.array([strength]), np.array([influence]), np.array([scale]),
        np.array([1.0]), minor[None].astype(float), np.zeros(n - 1, np.intp),
        np.arange(n - 1, dtype=np.intp), grad, diag, off, ndiag, noff)
    return e, grad


CASES = [("ellipsoid", kernels.ELLIPSOID, np.array([0.02, 0.025, 0.03])),
         ("capsule", kernels.CAPSULE, np.array([0.02, 0.02, 0.05]))]


@pytest.mark.parametrize("name,code,radii", CASES)
@pytest.mark.parametrize("side", [1, 2, 3, 4])
def test_gradient_is_exact_inside_and_around_the_blend(name, code, radii, side):
    """Central differences of the energy against the kernel's gradient, for segments
    whose contact point lies in the blend (|u| < 0.1), at its edges and beyond, tilted
    so the contact point slides along the side's axis as the nodes move."""
    rng = np.random.default_rng(side)
    rot = np.eye(3)
    axis = (side - 1) // 2
    sign = 1.0 if side % 2 == 1 else -1.0
    other = 1 - axis
    checked = 0
    for u in np.concatenate([np.linspace(-0.15, 0.15, 13), rng.uniform(-0.12, 0.12, 8)]):
        # a 3-node line crossing the field along the other axis, its closest point at
        # scaled coordinate about u on the side's axis (inside the object)
        mid = np.zeros(3)
        mid[axis] = sign * u * radii[axis]
        mid[other] = 0.0
        mid[2] = rng.uniform(-0.3, 0.3) * radii[2] * (0.3 if name == "capsule" else 1.0)
        d = np.zeros(3)
        d[other] = 1.0
        d[axis] = rng.uniform(-0.3, 0.3)
        x = np.array([mid - 0.06 * d, mid + rng.uniform(-1, 1, 3) * 0.002, mid + 0.05 * d])
        e, g = field_terms(x, code, side, radii, rot)
        num = np.zeros_like(g)
        step = 1e-7
        for a in range(3):
            for i in range(3):
                xp, xm = x.copy(), x.copy()
                xp[a, i] += step
                xm[a, i] -= step
                num[a, i] = (field_terms(xp, code, side, radii, rot)[0]
                             - field_terms(xm, code, side, radii, rot)[0]) / (2 * step)
        scale = max(np.abs(num).max(), 1e-9)
        np.testing.assert_allclose(g, num, atol=2e-6 * scale + 1e-12, err_msg=f"u={u}")
        checked += e > 0
    assert checked >= 10                      # the wall was on for most of them


@pytest.mark.parametrize("name,code,radii", [
    ("ellipsoid", kernels.ELLIPSOID, np.array([0.02, 0.02, 0.03])),   # round about z
    ("capsule", kernels.CAPSULE, np.array([0.02, 0.02, 0.05]))])
def test_energy_is_c1_across_the_edge(name, code, radii):
    """A line parallel to the cut plane of ``side: +x``, at x = u r (and half a radius
    off the centre along z on the ellipsoid), slid through the object: its scaled
    coordinate u runs from -0.4 (behind the cut plane, beyond its 4 mm band: no energy)
    through the rounded edge to +0.7 (the curved side: the full wall). The energy E(u)
    and its derivative (the kernel's gradient, summed along x) are continuous, and E is
    the full wall where the curved surface is the nearer by the rounding."""
    z0 = 0.5 * radii[2] if name == "ellipsoid" else 0.0

    def line(u):
        return np.array([[u * radii[0], -0.06, z0 + 0.001], [u * radii[0], 0.0, z0],
                         [u * radii[0], 0.06, z0 - 0.001]])

    us = np.linspace(-0.4, 0.7, 1101)
    es, gs = [], []
    for u in us:
        e, g = field_terms(line(u), code, 1, radii)
        es.append(e)
        gs.append(g[:, 0].sum() * radii[0])          # dE/du
    es, gs = np.array(es), np.array(gs)
    assert np.all(es[us < -0.2 - 1e-3] == 0.0) and np.all(es[us > -0.2 + 1e-3] > 0)
    full = np.array([field_terms(line(u), code, 0, radii)[0] for u in us])
    rho = np.hypot(us, 0.5) if name == "ellipsoid" else np.abs(us)
    curved = rho - 1 + us >= kernels.SIDE_ROUND + 1e-3
    assert curved.sum() > 50
    np.testing.assert_allclose(es[curved], full[curved], rtol=1e-9)
    da = us[1] - us[0]
    assert np.abs(np.diff(es)).max() <= 1.5 * np.abs(gs).max() * da
    assert np.abs(np.diff(gs)).max() <= 0.05 * np.abs(gs).max()
    # the derivative is the derivative of the energy (to the central difference's own
    # error on this grid where the rounding's curvature steps: C1, not C2)
    np.testing.assert_allclose(np.gradient(es, da)[5:-5], gs[5:-5],
                               atol=1e-2 * np.abs(gs).max())


def test_sides_leave_a_field_acting_on_every_side_bit_identical():
    """side: all compiles to the plain shape codes and gives the very same numbers as a
    scene written without the key."""
    plain = scene_doc("all")
    del plain["fields"][0]["side"]
    a = Scene.from_yaml(yaml.safe_dump(plain))
    b = Scene.from_yaml(yaml.safe_dump(scene_doc("all")))
    assert np.array_equal(a.model.lines.fields.kernel_shape, a.model.lines.fields.shape)
    for q in (0.0, 0.3, -0.4):
        np.testing.assert_array_equal(a.update({"j": q}).arrays.nodes,
                                      b.update({"j": q}).arrays.nodes)


@pytest.mark.parametrize("side, shape", [("+z", "capsule"), ("x", "capsule"),
                                         ("+x", "metaball"), ("left", "ellipsoid")])
def test_bad_sides_are_refused_at_their_path(side, shape):
    with pytest.raises(SceneError) as exc:
        Scene.from_yaml(yaml.safe_dump(scene_doc(side, shape)))
    assert [p.path for p in exc.value.problems] == ["fields[0].side"]


def test_a_spec_built_in_a_program_is_checked_by_the_core():
    from muscle_ros.io.scene_file import load_scene_text
    from muscle_ros.model.scene import Scene as CoreScene
    spec = load_scene_text(yaml.safe_dump(scene_doc("+x", "capsule")), ".")
    spec.fields[0].side = "-z"                      # past the reader's check
    with pytest.raises(SceneError) as exc:
        CoreScene(spec)
    assert [p.path for p in exc.value.problems] == ["fields[0].side"]


def test_an_ellipsoid_may_take_a_side_along_z():
    x = Scene.from_yaml(yaml.safe_dump(scene_doc("+z", y0=0.0, extra={"centre": [0, 0, -0.012]}))
                        ).update({"j": 0.0})["m"].nodes
    assert (x[1:-1, 2] > 0).all()


@pytest.mark.parametrize("shape", ["ellipsoid", "capsule"])
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_random_jumps_converge_and_stay_finite(shape, mode):
    """The insertion jumps between random angles, sweeping the line round the field and
    through the blend from both halves: every update finite and converged, and the line
    never inside the allowed half of the object."""
    doc = scene_doc("+y", shape, y0=0.012)
    doc["solver"] = {"mode": mode}
    sc = Scene.from_yaml(yaml.safe_dump(doc))
    rng = np.random.default_rng(11)
    t = 0.0
    for q in rng.uniform(-1.2, 1.2, 40):
        t += 1 / 30
        r = sc.update({"j": float(q)}, t=t)
        x = r["m"].nodes
        assert np.isfinite(x).all() and np.isfinite(r.residual)
        assert r.converged, (q, r.residual)
        # sample the line: no point of the allowed half (beyond the rounded edge) is
        # inside the object by more than the wall's depth F/k (~0.2 mm here)
        s = np.linspace(0, 1, 401)[:, None]
        for a, b in zip(x[:-1], x[1:]):
            p = a + s * (b - a)
            rad = np.linalg.norm(p[:, :2] if shape == "capsule" else p, axis=1)
            allowed = p[:, 1] > 0.1 * R
            assert (rad[allowed] >= R - 5e-4).all(), q


@pytest.mark.parametrize("shape", ["ellipsoid", "capsule"])
def test_the_documented_limit_near_the_cut_plane_still_holds(shape):
    """doc/scene_format.md's known limit, measured here so the page stays true: the
    line of test_random_jumps_converge_and_stay_finite authored 5 mm off the centre
    instead of 12 mm. Quasi-static from the allowed side every update converges; from
    behind the cut plane a few stop just above the tolerance; dynamic, a large share stop
    at the cap from either side (17-18 of 40 measured). Flagged, never non-finite. When
    the solver improves, this fails: update the page."""
    def run(y0, mode):
        doc = scene_doc("+y", shape, y0=y0)
        doc["solver"] = {"mode": mode}
        sc = Scene.from_yaml(yaml.safe_dump(doc))
        rng = np.random.default_rng(11)
        stuck, worst, t = 0, 0.0, 0.0
        for q in rng.uniform(-1.2, 1.2, 40):
            t += 1 / 30
            r = sc.update({"j": float(q)}, t=t)
            assert np.isfinite(r["m"].nodes).all() and np.isfinite(r.residual)
            assert r.converged == (r.residual <= sc.options.tolerance)
            stuck += not r.converged
            worst = max(worst, r.residual)
        return stuck, worst
    assert run(0.005, "quasi_static")[0] == 0
    stuck, worst = run(-0.005, "quasi_static")
    assert 0 < stuck <= 4 and worst < 1e-3          # the tolerance is 1e-4
    for y0 in (0.005, -0.005):
        stuck, worst = run(y0, "dynamic")
        assert 10 <= stuck <= 25 and worst < 5.0, (y0, stuck, worst)
