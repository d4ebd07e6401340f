"""Accuracy of wrapping action lines against exact geodesics (muscle_ros.bench.accuracy).

(1) The exact lengths against hand cases: the sphere's closed form for opposite
    points, straight chords, the cylinder with no axial separation reducing to the
    planar case and unrolling with one, the ellipse with equal radii equal to the
    sphere, and the ellipse against an independent elliptic-integral reference.
(2) Simulated wrapped lengths converge to the geodesic: over a sweep of the end
    position (wrap 30..120 deg) the error decreases with the node count and is within
    0.5 % at DEFAULT_NODES = 16 nodes (our default recommendation for a wrapping line)
    for a sphere, a cylinder (long capsule) and an ellipsoid.
(3) The relaxed line stays outside the obstacle: every node and every segment's
    closest point at a scaled radius >= 1 - 1e-3.

Nothing here asserts timings. ``muscle-ros bench --stage accuracy`` prints the full table.
"""
import math

import numpy as np
import pytest
from scipy.special import ellipeinc

from muscle_ros.bench.accuracy import (DEFAULT_NODES, NODE_COUNTS, SHAPES, WRAPS_DEG,
                                       geodesic_length_cylinder, geodesic_length_ellipse_plane,
                                       geodesic_length_sphere, run_sweep, wrap_case,
                                       wrap_scene_yaml)
from muscle_ros import Scene

RNG = np.random.default_rng(20240611)


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _random_rotation():
    q, r = np.linalg.qr(RNG.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# ----------------------------------------------------------------------------
# (1) exact functions
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("d_over_r", [1.0001, 1.07, 2.0, 5.0, 40.0])
def test_sphere_opposite_points_closed_form(d_over_r):
    r = 0.037
    d = d_over_r * r
    centre = np.array([0.3, -0.2, 1.1])
    for _ in range(5):
        u = _unit(RNG.normal(size=3))
        a, b = centre + d * u, centre - d * u
        expected = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
        assert geodesic_length_sphere(a, b, centre, r) == pytest.approx(expected, rel=1e-12)


def test_sphere_hand_value():
    # r = 1, d = 2: 2 sqrt(3) + (pi - 2 pi/3)
    assert geodesic_length_sphere([2, 0, 0], [-2, 0, 0], [0, 0, 0], 1.0) == pytest.approx(
        2 * math.sqrt(3) + math.pi / 3, rel=1e-14)
    # quarter turn at d = sqrt(2): both tangents have length 1 and meet at the sphere -> 2
    s = math.sqrt(2.0)
    assert geodesic_length_sphere([s, 0, 0], [0, s, 0], [0, 0, 0], 1.0) == pytest.approx(2.0)


def test_sphere_chord_missing_is_straight():
    c, r = np.array([0.1, 0.2, 0.3]), 0.05
    for _ in range(20):
        u = _unit(RNG.normal(size=3))
        v = _unit(np.cross(u, RNG.normal(size=3)))
        a = c + 2 * r * u + RNG.uniform(-0.1, 0.1) * v
        b = c + 1.5 * r * u + RNG.uniform(-0.1, 0.1) * v   # both beyond the tangent plane
        assert geodesic_length_sphere(a, b, c, r) == pytest.approx(np.linalg.norm(b - a),
                                                                   rel=1e-14)


def test_sphere_is_continuous_where_the_chord_starts_to_touch():
    # chord at distance r +- eps from the centre: the lengths agree to O(eps^1.5)
    r = 1.0
    for eps in (1e-4, 1e-6):
        out = [geodesic_length_sphere([-3, r + s, 0], [3, r + s, 0], [0, 0, 0], r)
               for s in (eps, -eps)]
        assert out[0] == pytest.approx(6.0, rel=1e-12)
        assert abs(out[1] - out[0]) < 10 * eps ** 1.5 + 1e-12


def test_sphere_symmetric_and_invariant_under_rigid_motion():
    r = 0.04
    for _ in range(10):
        a = _unit(RNG.normal(size=3)) * RNG.uniform(1.01, 3) * r
        b = _unit(RNG.normal(size=3)) * RNG.uniform(1.01, 3) * r
        rot, t = _random_rotation(), RNG.normal(size=3)
        ref = geodesic_length_sphere(a, b, [0, 0, 0], r)
        assert geodesic_length_sphere(b, a, [0, 0, 0], r) == pytest.approx(ref, rel=1e-12)
        assert geodesic_length_sphere(rot @ a + t, rot @ b + t, t, r) == pytest.approx(ref,
                                                                                        rel=1e-12)
        assert ref >= np.linalg.norm(b - a) - 1e-15


def test_sphere_rejects_points_inside():
    with pytest.raises(ValueError, match="outside"):
        geodesic_length_sphere([0.5, 0, 0], [2, 0, 0], [0, 0, 0], 1.0)


def _circle_2d(u, v, r):
    """Hand formula for the planar case: tangents + arc (chord assumed to hit)."""
    du, dv = np.linalg.norm(u), np.linalg.norm(v)
    gamma = math.acos(np.dot(u, v) / (du * dv))
    return (math.sqrt(du * du - r * r) + math.sqrt(dv * dv - r * r)
            + r * (gamma - math.acos(r / du) - math.acos(r / dv)))


def test_cylinder_without_axial_separation_is_the_planar_case():
    r = 0.03
    for _ in range(10):
        rot = _random_rotation()
        axis, e1, e2 = rot[:, 2], rot[:, 0], rot[:, 1]
        p0 = RNG.normal(size=3)
        z = RNG.uniform(-1, 1)
        ang = RNG.uniform(0, 2 * math.pi)
        gam = RNG.uniform(2.2, 3.1)       # wide enough that the chord hits
        da, db = RNG.uniform(1.05, 2) * r, RNG.uniform(1.05, 2) * r
        u = da * np.array([math.cos(ang), math.sin(ang)])
        v = db * np.array([math.cos(ang + gam), math.sin(ang + gam)])
        a = p0 + z * axis + u[0] * e1 + u[1] * e2
        b = p0 + z * axis + v[0] * e1 + v[1] * e2
        got = geodesic_length_cylinder(a, b, p0, 3.7 * axis, r)   # axis need not be unit
        assert got == pytest.approx(_circle_2d(u, v, r), rel=1e-12)
        # the same cross-section as a sphere through the same plane
        assert got == pytest.approx(geodesic_length_sphere(a, b, p0 + z * axis, r), rel=1e-12)


def test_cylinder_unrolls_with_axial_separation():
    r = 0.03
    a0, b0 = np.array([0.04, 0.0, 0.0]), np.array([-0.035, 0.01, 0.0])
    l2 = geodesic_length_cylinder(a0, b0, [0, 0, 0], [0, 0, 1], r)
    assert l2 == pytest.approx(_circle_2d(a0[:2], b0[:2], r), rel=1e-12)
    for dz in (0.01, 0.1, 1.0):
        got = geodesic_length_cylinder(a0, b0 + [0, 0, dz], [0, 0, 0], [0, 0, 1], r)
        assert got == pytest.approx(math.hypot(l2, dz), rel=1e-12)
    # projected chord misses the circle: straight, whatever the axial separation
    a, b = np.array([0.05, 0.04, -0.3]), np.array([-0.05, 0.04, 0.5])
    assert geodesic_length_cylinder(a, b, [0, 0, 0], [0, 0, 1], r) == pytest.approx(
        np.linalg.norm(b - a), rel=1e-14)
    with pytest.raises(ValueError, match="outside"):
        geodesic_length_cylinder([0.01, 0, 5], [0.1, 0, 0], [0, 0, 0], [0, 0, 1], r)


def test_ellipse_with_equal_radii_is_the_sphere():
    r = 0.04
    c = np.array([0.2, -0.1, 0.05])
    for _ in range(5):
        pa, pb = RNG.uniform(0, 2 * math.pi, size=2)
        da, db = RNG.uniform(1.02, 2.5, size=2) * r
        a = c + da * np.array([math.cos(pa), math.sin(pa), 0.0])
        b = c + db * np.array([math.cos(pb), math.sin(pb), 0.0])
        got = geodesic_length_ellipse_plane(a, b, c, [r, r])
        assert got == pytest.approx(geodesic_length_sphere(a, b, c, r), rel=1e-8)


def _ellipse_reference(p, q, rx, ry):
    """Independent reference: tangent points from the polar lines
    ``x cos(t)/rx + y sin(t)/ry = 1`` and the arc as an incomplete elliptic integral;
    the shortest of the tangent/direction combinations (the others backtrack)."""
    m = 1.0 - (rx / ry) ** 2            # ds = ry sqrt(1 - m sin^2 t) dt

    def arc(t1, t2):                    # counter-clockwise from t1 to t2
        t2 = t1 + (t2 - t1) % (2 * math.pi)
        return ry * (ellipeinc(t2, m) - ellipeinc(t1, m))

    def point(t):
        return np.array([rx * math.cos(t), ry * math.sin(t)])

    def tangents(p):
        aa, bb = p[0] / rx, p[1] / ry
        psi, delta = math.atan2(bb, aa), math.acos(1.0 / math.hypot(aa, bb))
        return psi - delta, psi + delta

    best = math.inf
    for tp in tangents(p):
        for tq in tangents(q):
            for t1, t2 in ((tp, tq), (tq, tp)):
                best = min(best, np.linalg.norm(p - point(tp)) + arc(t1, t2)
                           + np.linalg.norm(q - point(tq)))
    return best


@pytest.mark.parametrize("radii", [(0.05, 0.03), (0.02, 0.06), (0.05, 0.049)])
def test_ellipse_against_elliptic_integral(radii):
    rx, ry = radii
    checked = 0
    for _ in range(5):
        pa = RNG.uniform(0, 2 * math.pi)
        pb = pa + RNG.uniform(2.3, 3.1) * RNG.choice([-1, 1])
        a = RNG.uniform(1.05, 1.4) * np.array([rx * math.cos(pa), ry * math.sin(pa)])
        b = RNG.uniform(1.05, 1.4) * np.array([rx * math.cos(pb), ry * math.sin(pb)])
        inv = np.array([1 / rx, 1 / ry])
        d = (b - a) * inv
        t = np.clip(-np.dot(a * inv, d) / np.dot(d, d), 0, 1)
        if np.linalg.norm(a * inv + t * d) >= 1:
            continue                    # chord misses: covered below
        got = geodesic_length_ellipse_plane(a, b, [0, 0], radii)
        assert got == pytest.approx(_ellipse_reference(a, b, rx, ry), rel=1e-9)
        checked += 1
    assert checked >= 3


def test_ellipse_straight_cases_and_errors():
    radii = (0.05, 0.03)
    # chord misses the ellipse
    a, b = np.array([0.08, 0.04]), np.array([-0.08, 0.05])
    assert geodesic_length_ellipse_plane(a, b, [0, 0], radii) == pytest.approx(
        np.linalg.norm(b - a), rel=1e-14)
    # one point in the other's tangent cone (not a hull vertex): straight as well
    a, b = np.array([0.2, 0.0]), np.array([0.06, 0.001])
    assert geodesic_length_ellipse_plane(a, b, [0, 0], radii) == pytest.approx(
        np.linalg.norm(b - a), rel=1e-14)
    with pytest.raises(ValueError, match="inside"):
        geodesic_length_ellipse_plane([0.01, 0.0], [0.1, 0.0], [0, 0], radii)
    with pytest.raises(ValueError, match="plane"):
        geodesic_length_ellipse_plane([0.1, 0.0, 0.01], [-0.1, 0.0, 0.0], [0, 0, 0], radii)


def test_ellipse_in_a_rotated_plane():
    rot = _random_rotation()
    c = np.array([0.3, 0.1, -0.2])
    radii = (0.05, 0.03)
    a2, b2 = np.array([0.06, -0.02]), np.array([-0.055, 0.01])
    a, b = c + rot[:, :2] @ a2, c + rot[:, :2] @ b2
    assert geodesic_length_ellipse_plane(a, b, c, radii, axes=rot[:, :2].T) == pytest.approx(
        geodesic_length_ellipse_plane(a2, b2, [0, 0], radii), rel=1e-12)


# ----------------------------------------------------------------------------
# The test scenes
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cases():
    return {s: wrap_case(s) for s in SHAPES}


@pytest.mark.parametrize("shape", SHAPES)
def test_sweep_positions_and_scene(shape, cases):
    case = cases[shape]
    qs = [case.q_for_wrap(w) for w in WRAPS_DEG]
    assert np.all(np.diff(qs) > 0)
    for w, q in zip(WRAPS_DEG, qs):      # (the ellipse's on the 20 000-point polygon)
        assert math.degrees(case.wrap_angle(q, 20_000)) == pytest.approx(w, abs=1e-6)
    scene = Scene.from_yaml(wrap_scene_yaml(shape, 8, case=case))
    assert scene.joint_names == [case.joint]
    r = scene.update({case.joint: qs[-1]})["wrap"]
    np.testing.assert_allclose(r.nodes[0], case.origin, atol=1e-12)
    np.testing.assert_allclose(r.nodes[-1], case.insertion(qs[-1]), atol=1e-12)
    assert r.length >= case.exact_length(qs[-1])


# ----------------------------------------------------------------------------
# (2) convergence to the geodesic, (3) clearance
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sweeps(cases):
    return {(s, n): run_sweep(s, n, case=cases[s]) for s in SHAPES for n in NODE_COUNTS}


def _fmt(sw):
    return ", ".join(f"{100 * e:.3f}%" for e in sw.error)


def _converged(sweeps, cases, shape, n):
    """The sweep of ``n`` nodes, rerun with 200 iterations where an update stopped at
    the default cap: an unconverged update's error says nothing about the node count
    (the 32-node sphere sweep needs 70-79 iterations at its two largest wraps; with 60
    its errors were wherever those updates stopped)."""
    sw = sweeps[shape, n]
    if sw.converged < len(sw.error):
        sw = run_sweep(shape, n, case=cases[shape], max_iterations=200)
    assert sw.converged == len(sw.error), (shape, n, sw.residual.tolist())
    return sw


@pytest.mark.parametrize("shape", SHAPES)
def test_error_decreases_with_node_count(shape, sweeps, cases):
    conv = {n: _converged(sweeps, cases, shape, n) for n in NODE_COUNTS}
    worst = [abs(conv[n].worst_error) for n in NODE_COUNTS]
    mean = [conv[n].mean_error for n in NODE_COUNTS]
    assert np.all(np.diff(worst) < 0), f"{shape} worst errors by node count {worst}"
    assert np.all(np.diff(mean) < 0), f"{shape} mean errors by node count {mean}"
    for n in NODE_COUNTS:
        # a polygon resting outside the obstacle is never shorter than the geodesic
        assert np.all(conv[n].error > 0), f"{shape} n={n}: {_fmt(conv[n])}"
    # at a fixed node count the error grows with the wrap (more turning per segment)
    assert np.all(np.diff(sweeps[shape, DEFAULT_NODES].error) > 0)


@pytest.mark.parametrize("shape", SHAPES)
def test_default_node_count_within_half_percent(shape, sweeps):
    sw = sweeps[shape, DEFAULT_NODES]
    assert len(sw.error) >= 5 and min(sw.wraps_deg) <= 30 and max(sw.wraps_deg) >= 120
    assert np.all(np.abs(sw.error) < 5e-3), \
        f"{shape}, {DEFAULT_NODES} nodes, wraps {list(sw.wraps_deg)} deg: {_fmt(sw)}"


@pytest.mark.parametrize("shape", SHAPES)
def test_line_stays_outside_the_obstacle(shape, sweeps):
    for n in NODE_COUNTS:
        sw = sweeps[shape, n]
        assert sw.clearance.min() >= 1 - 1e-3, \
            f"{shape} n={n}: smallest scaled radius {sw.clearance.min():.6f}"


def test_length_barely_depends_on_the_solver_tolerance(cases):
    # the solver's leftover error is far below the discretisation error
    ref = run_sweep("sphere", DEFAULT_NODES, case=cases["sphere"], tolerance=1e-6)
    loose = run_sweep("sphere", DEFAULT_NODES, case=cases["sphere"], tolerance=1e-2)
    assert np.abs(loose.length - ref.length).max() / ref.length.min() < 1e-5


def test_ellipsoid_line_returns_to_the_symmetry_plane():
    """The docstring of geodesic_length_ellipse_plane: with the perpendicular radius the
    largest, the planar path is the one the line settles on, even from a start lifted
    well out of the plane over the ellipsoid."""
    case = wrap_case("ellipsoid", rest_wrap_deg=120.0)
    exact = case.exact_length(0.0)
    for tilt in (0.005, 0.02, 0.04):        # m, up to half the perpendicular radius
        scene = Scene.from_yaml(wrap_scene_yaml("ellipsoid", DEFAULT_NODES, case=case,
                                                tilt=tilt))
        x = scene.model.rest_nodes
        assert np.abs(x[:, 2]).max() < 1e-9, f"tilt {tilt}: max |z| {np.abs(x[:, 2]).max()}"
        length = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
        assert 0 < (length - exact) / exact < 5e-3
        assert case.clearance(x) >= 1 - 1e-3


# ----------------------------------------------------------------------------
# Solver behaviour: every update of the sweep reaches the default tolerance
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("shape", SHAPES)
def test_every_update_reaches_the_default_tolerance(shape, sweeps):
    sw = sweeps[shape, DEFAULT_NODES]
    assert sw.converged == len(sw.error), \
        f"{shape}: residuals {sw.residual.tolist()}, iterations {sw.iterations.tolist()}"


@pytest.mark.parametrize("shape", SHAPES)
def test_thick_bands_start_near_the_obstacle_and_surface_wraps_stay_flat(shape, cases):
    """Bands up to 4 mm (the bundled scene's): the authored start stays near the
    obstacle (a band thicker than the end points' clearance used to push the first
    inner node out to 1e14 m), every update converges, a band wrap's error grows with
    its thickness and a surface wrap's stays within 0.01 % of its 20 um value."""
    from muscle_ros.bench.accuracy import _initial_nodes
    case = cases[shape]
    size = float(np.max(case.radii[:2] if shape == "cylinder" else case.radii))
    errors = {}
    for h in (2e-5, 2e-3, 4e-3):
        x = _initial_nodes(case, DEFAULT_NODES, h)
        assert np.linalg.norm(x[:, :2] if shape == "cylinder" else x, axis=1).max() < 2 * size
        for wrap in ("band", "surface"):
            sw = run_sweep(shape, DEFAULT_NODES, influence=h, case=case, wrap=wrap,
                           wraps_deg=WRAPS_DEG[::2])
            assert sw.converged == len(sw.error), (h, wrap)
            errors[h, wrap] = float(np.abs(sw.error).max())
    assert errors[2e-5, "band"] < errors[2e-3, "band"] < errors[4e-3, "band"]
    for h in (2e-3, 4e-3):
        assert abs(errors[h, "surface"] - errors[2e-5, "surface"]) < 1e-4
