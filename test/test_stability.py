"""Hard cases for the action-line core (muscle_ros.model.scene / action_line / fields).

Each test drives a scene authored here as YAML through ``Scene.from_yaml(...).update``
and asserts bounded, finite and correct behaviour: extreme stiffness ratios and time
steps, a 180 degree fold, coincident nodes, nodes inside repulsive fields, overlapping
fields, a posture jump of pi, non-finite joint input, and a property-based test over
random scenes and postures. No ROS needed.
"""
from __future__ import annotations

import math

import numpy as np

from muscle_ros.model.model import run_line_kernel
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from muscle_ros.model import action_line as al
from muscle_ros.model import fields as fieldmod
from muscle_ros import Scene

G = [0.0, 0.0, -9.81]

# base (root); slider: prismatic along x; arm: revolute about z at (0.08, 0, 0);
# lift: prismatic along y; fore: revolute about y on the arm at (0.16, 0, 0)
SKELETON = {
    "bones": ["base", "slider", "arm", "lift", "fore"],
    "joints": [
        {"name": "s", "type": "prismatic", "parent": "base", "child": "slider",
         "axis": [1, 0, 0]},
        {"name": "r", "type": "revolute", "parent": "base", "child": "arm",
         "origin": {"xyz": [0.08, 0, 0]}, "axis": [0, 0, 1]},
        {"name": "l", "type": "prismatic", "parent": "base", "child": "lift",
         "axis": [0, 1, 0]},
        {"name": "f", "type": "revolute", "parent": "arm", "child": "fore",
         "origin": {"xyz": [0.08, 0, 0]}, "axis": [0, 1, 0]},
    ],
}
BONES = SKELETON["bones"]


def scene_from(muscles, solver=None, fields=None) -> Scene:
    doc = {"skeleton": SKELETON, "muscles": muscles, "solver": solver or {}}
    if fields:
        doc["fields"] = fields
    return Scene.from_yaml(yaml.safe_dump(doc))


def straight(n=10, length=0.2, insertion="slider", name="m", start=(0.0, 0.0, 0.0), **extra):
    p0 = np.asarray(start, float)
    nodes = [{"position": (p0 + [length * i / (n - 1), 0, 0]).tolist(),
              "bone": insertion if i == n - 1 else "base"} for i in range(n)]
    return dict({"name": name, "nodes": nodes}, **extra)


def tendon_segments(n_seg, ratio, belly=5.0, n_tendon=2):
    return [{"tendon": True, "stiffness": belly * ratio}
            if i < n_tendon or i >= n_seg - n_tendon else {"stiffness": belly}
            for i in range(n_seg)]


def segment_lengths(x):
    return np.linalg.norm(np.diff(x, axis=0), axis=1)


def assert_finite(result):
    for m in result:
        assert np.isfinite(m.nodes).all(), m.name
        assert np.isfinite(m.length) and np.isfinite(m.rest_length), m.name
        assert np.isfinite(m.elongation).all(), m.name
        assert np.isfinite(m.residual), m.name
    assert np.isfinite(result.residual)


def closest_on_segment(a, b, c):
    """Closest point to c on segment a-b."""
    ab = b - a
    t = np.clip(np.dot(c - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return a + t * ab


def min_scaled_radius(x, centre, radii, samples=4001):
    """Smallest scaled radius |(p - c) / radii| over all segments of x (axis-aligned
    ellipsoid), by dense sampling: an independent check of the field's closest point."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    out = np.inf
    for a, b in zip(x[:-1], x[1:]):
        p = a + t * (b - a)
        out = min(out, np.linalg.norm((p - centre) / radii, axis=1).min())
    return out


def settle(scene, q, t0, seconds, h=None):
    """Dynamic mode: hold posture q for ``seconds`` from t0, updating every internal step."""
    h = h or scene.options.time_step
    n = int(round(seconds / h))
    for i in range(1, n + 1):
        r = scene.update(q, t=t0 + i * h)
    return r, t0 + n * h


# ---------------------------------------------------------------------------
# stiffness ratio 1e6
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_tendon_belly_ratio_1e6(mode):
    segs = tendon_segments(9, 1e6)
    tendon = np.array([s.get("tendon", False) for s in segs])
    scene = scene_from([straight(10, segments=segs)], {"mode": mode})
    t = 0.0
    for i in range(1, 21):                       # shorten by 0.08 m over 0.2 s
        t = 0.01 * i
        r = scene.update({"s": -0.004 * i}, t=t)
        assert_finite(r)
    if mode == "dynamic":
        r, t = settle(scene, {"s": -0.08}, t, 0.5)
    assert_finite(r)
    assert r.residual < scene.options.tolerance
    m = r["m"]
    np.testing.assert_allclose(m.elongation[tendon], 1.0, atol=1e-5)
    belly_rest = (~tendon).sum() * 0.2 / 9
    # the residual tolerance (1e-4 of the pretension) allows an elongation error of
    # about that size in each belly segment
    np.testing.assert_allclose(m.elongation[~tendon], (belly_rest - 0.08) / belly_rest, atol=3e-4)
    assert m.length == pytest.approx(0.12, abs=1e-6)


# ---------------------------------------------------------------------------
# extreme time steps (dynamic mode)
# ---------------------------------------------------------------------------
def _sine_scene(h):
    scene = scene_from([straight(10, insertion="arm", belly={"stiffness": 5.0, "damping": 0.05})],
                       {"mode": "dynamic"})
    scene.set_options(time_step=h)
    return scene


def _run_sine(scene, rate, seconds):
    for i in range(int(round(rate * seconds)) + 1):
        t = i / rate
        r = scene.update({"r": 0.5 * math.sin(2 * math.pi * t)}, t=t)
        assert_finite(r)
    return r


def test_time_step_1e_4():
    fine = _sine_scene(1e-4)
    ref = _sine_scene(0.002)
    r = _run_sine(fine, 300.0, 0.25)
    rr = _run_sine(ref, 300.0, 0.25)
    assert fine.data.steps == 2500
    assert r.residual < fine.options.tolerance
    # the same motion as with the default step (measured: 0.7 mm apart)
    assert np.linalg.norm(r["m"].nodes - rr["m"].nodes, axis=1).max() < 2e-3
    x = r["m"].nodes
    assert np.all(np.abs(x) < 0.25)


@pytest.mark.parametrize("timestamps", [True, False])
def test_time_step_largest(timestamps):
    """The largest internal step allowed (0.1 s) is close to a quasi-static solve
    (m / h^2 << k)."""
    scene = _sine_scene(0.1)
    q = scene_from([straight(10, insertion="arm", belly={"stiffness": 5.0, "damping": 0.05})])
    target = q.update({"r": 0.5})["m"].nodes
    rate = 30.0
    for i in range(int(rate * 3.25) + 1):               # ramp 0.25 s, then hold 3 s
        t = i / rate
        r = scene.update({"r": 0.5 * math.sin(2 * math.pi * min(t, 0.25))},
                         t=t if timestamps else None)
        assert_finite(r)
        assert r.iterations <= scene.options.max_iterations
    if timestamps:
        assert scene.data.steps == 32
    assert r.residual < scene.options.tolerance
    assert np.linalg.norm(r["m"].nodes - target, axis=1).max() < 1e-4   # measured 1e-5


# ---------------------------------------------------------------------------
# a 180 degree fold
# ---------------------------------------------------------------------------
def _fold_scene(mode):
    """Origin at 0 on base, a via point (non-dynamic) at 0.14 and the insertion at 0.2 on
    the arm (joint at 0.08). Rotating the arm by pi puts the via point at 0.02 and the
    insertion at -0.04, past the origin: the line doubles back at the via point."""
    xs = np.round(np.arange(0.0, 0.2001, 0.02), 10)
    nodes = []
    for x in xs:
        nd = {"position": [float(x), 0, 0], "bone": "base" if x < 0.08 else "arm"}
        if abs(x - 0.14) < 1e-9:
            nd["dynamic"] = False
        nodes.append(nd)
    return scene_from([{"name": "m", "nodes": nodes,
                        "belly": {"stiffness": 5.0, "damping": 0.05}}], {"mode": mode})


def _on_segment(p, a, b, tol):
    c = closest_on_segment(a, b, p)
    return np.linalg.norm(p - c) < tol


@pytest.mark.parametrize("steps", [1, 12])
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_fold_180_degrees(mode, steps):
    scene = _fold_scene(mode)
    t = 0.0
    for i in range(1, steps + 1):
        t = 0.01 * i
        r = scene.update({"r": math.pi * i / steps}, t=t)
        assert_finite(r)
    if mode == "dynamic":
        r, t = settle(scene, {"r": math.pi}, t, 0.4)
    x = r["m"].nodes
    via, end = x[7], x[-1]
    np.testing.assert_allclose(via, [0.02, 0, 0], atol=1e-12)
    np.testing.assert_allclose(end, [-0.04, 0, 0], atol=1e-12)
    assert r.residual < scene.options.tolerance
    tol = 1e-6 if mode == "quasi_static" else 2e-3     # dynamic: lateral waves die slowly
    for p in x[1:7]:
        assert _on_segment(p, x[0], via, tol)
    for p in x[8:-1]:
        assert _on_segment(p, via, end, tol)
    # the two parts point opposite ways: the line doubles back at the via point
    u1, u2 = (via - x[0]) / np.linalg.norm(via - x[0]), (end - via) / np.linalg.norm(end - via)
    assert np.dot(u1, u2) == pytest.approx(-1.0, abs=1e-9)
    assert r["m"].length == pytest.approx(0.08, abs=1e-6 if mode == "quasi_static" else 2e-4)


@pytest.mark.parametrize("in_one_message", [True, False])
def test_insertion_rotated_back_past_the_origin_stays_taut(in_one_message):
    scene = scene_from([straight(10, insertion="arm")])
    angles = [math.pi] if in_one_message else np.linspace(0.1, math.pi, 15)
    for a in angles:
        r = scene.update({"r": a})
        assert_finite(r)
        assert r.residual < scene.options.tolerance
        x = r["m"].nodes
        for p in x[1:-1]:
            assert _on_segment(p, x[0], x[-1], 1e-6)
    np.testing.assert_allclose(x[-1], [-0.04, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r["m"].elongation, 0.2, atol=1e-6)


# ---------------------------------------------------------------------------
# coincident nodes, zero-length segments
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_non_dynamic_nodes_made_coincident_by_a_motion(mode):
    """Nodes 2 (base, 0.125) and 3 (slider, 0.1875) are predefined: s = -0.0625 makes them
    one point (binary fractions: exactly one point)."""
    nodes = [{"position": [0, 0, 0], "bone": "base"},
             {"position": [0.0625, 0, 0], "bone": "base"},
             {"position": [0.125, 0, 0], "bone": "base", "dynamic": False},
             {"position": [0.1875, 0, 0], "bone": "slider", "dynamic": False},
             {"position": [0.21875, 0, 0], "bone": "slider"},
             {"position": [0.25, 0, 0], "bone": "slider"}]
    scene = scene_from([{"name": "m", "nodes": nodes,
                         "belly": {"stiffness": 5.0, "damping": 0.05}}], {"mode": mode})
    t = 0.0
    for s in (-0.03125, -0.0625, -0.0625, -0.09375, -0.0625, 0.0, -0.0625):
        t += 0.05
        r = scene.update({"s": s}, t=t)
        assert_finite(r)
        x = r["m"].nodes
        if s == -0.0625:
            np.testing.assert_array_equal(x[2], x[3])             # one point
            assert r["m"].elongation[2] == 0.0
    if mode == "dynamic":
        r, t = settle(scene, {"s": -0.0625}, t, 0.5)
    x = r["m"].nodes
    np.testing.assert_array_equal(x[2], x[3])
    assert r["m"].elongation[2] == 0.0
    assert r.residual < scene.options.tolerance
    assert r["m"].length == pytest.approx(segment_lengths(x).sum(), abs=1e-12)
    assert r["m"].length == pytest.approx(0.1875, abs=1e-5)
    np.testing.assert_allclose(x[1], 0.5 * (x[0] + x[2]), atol=1e-5)   # relaxed around it


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
@pytest.mark.parametrize("tendons", [False, True])
def test_insertion_moved_onto_the_origin(mode, tendons):
    """Full collapse: the insertion is brought onto the origin -- and back out again."""
    kw = {"segments": tendon_segments(9, 1e3, n_tendon=1)} if tendons else \
        {"belly": {"stiffness": 5.0, "damping": 0.05}}
    m = straight(10, **kw)
    if tendons:
        # 1 um off the line: an exactly collinear fold is a saddle (the dynamic mode stays
        # on it, belly elongation 0.285, before springs became tension-only)
        m["nodes"][-1]["position"][1] = 1e-6
    scene = scene_from([m], {"mode": mode})
    t = 0.0
    path = (-0.1, -0.2, -0.2, -0.15, -0.2) if tendons else (-0.1, -0.2, -0.2, -0.25, -0.2)
    for s in path:
        t += 0.05
        r = scene.update({"s": s}, t=t)
        assert_finite(r)
    if mode == "dynamic":
        r, t = settle(scene, {"s": -0.2}, t, 1.0)
    m = r["m"]
    assert np.linalg.norm(m.nodes[-1] - m.nodes[0]) < 1e-12 + (1e-6 if tendons else 0.0)
    assert r.residual < scene.options.tolerance
    if tendons:           # springs pull, never push: folded tendons go slack, never stretch
        assert np.all(m.elongation[[0, -1]] <= 1.0 + 2e-3)
        assert m.length <= 2 * 0.2 / 9 * (1.0 + 2e-3)
    else:                 # every node in one point
        assert m.length < (1e-6 if mode == "quasi_static" else 1e-4)
    r = scene.update({"s": 0.0}, t=t + 0.05)                   # and back to the rest length
    if mode == "dynamic":
        r, t = settle(scene, {"s": 0.0}, t + 0.05, 1.0)
    assert_finite(r)
    np.testing.assert_allclose(r["m"].elongation, 1.0, atol=1e-3)


def test_tendon_rotates_round_when_the_insertion_passes_the_origin():
    """Tendon ends (EA 5e3 N) on a 5 N belly, insertion 1e-6 m off the line: the insertion
    goes from 0.2 to -0.05 along x, past the origin."""
    m = straight(10, segments=tendon_segments(9, 1e3, n_tendon=1))
    m["nodes"][-1]["position"][1] = 1e-6
    scene = scene_from([m])
    for s in (-0.1, -0.2, -0.2, -0.25):
        r = scene.update({"s": s})
        assert_finite(r)
    assert r.residual < scene.options.tolerance
    # minimum: tendons 1 and 9 both point along -x, the belly spans the remaining 5.6 mm
    belly = (0.05 - 2 * 0.2 / 9) / (7 * 0.2 / 9)
    np.testing.assert_allclose(r["m"].elongation[1:-1], belly, atol=0.02)


# ---------------------------------------------------------------------------
# repulsive fields: nodes inside, at the centre, overlapping fields, no cutting through
# ---------------------------------------------------------------------------
ELLIPSOID_RADII = [0.02, 0.01, 0.015]        # shortest axis (y) across the line


@pytest.mark.parametrize("n", [3, 5, 9])
@pytest.mark.parametrize("where", ["centre", "inside"])
def test_node_authored_inside_a_repulsive_ellipsoid_ends_outside(n, where):
    radii = np.array(ELLIPSOID_RADII)
    centre = np.array([0.1, 0.0, 0.0]) if where == "centre" else np.array([0.1, 0.004, -0.003])
    scene = scene_from([straight(n)], {}, [
        {"name": "e", "shape": "ellipsoid", "effect": "repel", "bone": "base",
         "centre": centre.tolist(), "radii": radii.tolist()}])
    mid = scene.spec.muscles[0].nodes[(n - 1) // 2].position
    assert np.linalg.norm((mid - centre) / radii) < 0.6             # authored inside
    for s in (0.0, -0.03, 0.02):
        r = scene.update({"s": s})
        assert_finite(r)
        # measured: 9 nodes need up to 58 iterations (default max 30 stops at 9.2e-4)
        assert r.residual < 1e-2
        x = r["m"].nodes
        assert np.linalg.norm((x - centre) / radii, axis=1).min() >= 0.95
        assert min_scaled_radius(x, centre, radii) >= 0.95


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_field_jumping_onto_the_line_pushes_it_out(mode):
    """The ellipsoid moves with the lift bone from 5 cm aside onto the line in one message."""
    radii = np.array(ELLIPSOID_RADII)
    scene = scene_from([straight(10)], {"mode": mode}, [
        {"name": "e", "shape": "ellipsoid", "effect": "repel", "bone": "lift",
         "centre": [0.1, -0.05, 0.0], "radii": radii.tolist()}])
    scene.update({"l": 0.0}, t=0.0)
    r = scene.update({"l": 0.05}, t=0.01)
    if mode == "dynamic":
        r, _ = settle(scene, {"l": 0.05}, 0.01, 1.0)
    assert_finite(r)
    assert r.residual < scene.options.tolerance
    assert min_scaled_radius(r["m"].nodes, np.array([0.1, 0.0, 0.0]), radii) >= 0.95


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_overlapping_repulsive_spheres(mode):
    R = 0.015
    c1, c2 = np.array([0.09, 0.0, 0.0]), np.array([0.11, 0.004, 0.002])
    assert np.linalg.norm(c1 - c2) < 2 * R                     # they overlap
    scene = scene_from([straight(10)], {"mode": mode}, [
        {"name": "a", "shape": "ellipsoid", "effect": "repel", "bone": "base",
         "centre": c1.tolist(), "radii": [R] * 3},
        {"name": "b", "shape": "ellipsoid", "effect": "repel", "bone": "base",
         "centre": c2.tolist(), "radii": [R] * 3}])
    t = 0.0
    for s in (0.0, -0.03, 0.02):
        t += 0.1
        r = scene.update({"s": s}, t=t)
        if mode == "dynamic":
            r, t = settle(scene, {"s": s}, t, 0.4)
        assert_finite(r)
        x = r["m"].nodes
        for c in (c1, c2):
            assert np.linalg.norm(x - c, axis=1).min() >= 0.95 * R
            assert min_scaled_radius(x, c, np.full(3, R)) >= 0.95
        # measured: quasi-static at s = 0.02 stops at max_iterations with residual 2.8e-3
        # (the crease between the spheres converges linearly); it is still finite and small
        assert r.residual < 1e-2


def _three_node_over_sphere(offset, mode="quasi_static"):
    R = 0.01
    centre = np.array([0.05, offset, 0.0])        # at the middle of the first segment
    nodes = [{"position": [0, 0, 0], "bone": "base"},
             {"position": [0.1, 0, 0], "bone": "base"},
             {"position": [0.2, 0, 0], "bone": "base"}]
    scene = scene_from([{"name": "m", "nodes": nodes}], {"mode": mode}, [
        {"name": "ball", "shape": "ellipsoid", "effect": "repel", "bone": "base",
         "centre": centre.tolist(), "radii": [R, R, R]}])
    return scene, centre, R


@pytest.mark.parametrize("offset", [-0.002, 0.003, 0.006])
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_segment_does_not_cut_through_a_sphere_between_outside_nodes(offset, mode):
    scene, centre, R = _three_node_over_sphere(offset, mode)
    p = scene.spec.muscles[0].nodes
    for a, b in zip(p[:-1], p[1:]):                            # all nodes authored outside
        assert np.linalg.norm(a.position - centre) > R and np.linalg.norm(b.position - centre) > R
    # ... but the authored chord passes through the sphere
    assert np.linalg.norm(closest_on_segment(p[0].position, p[1].position, centre) - centre) < R
    r = scene.update({}, t=0.0)
    if mode == "dynamic":
        r, _ = settle(scene, {}, 0.0, 1.0)
    assert_finite(r)
    assert r.residual < scene.options.tolerance
    x = r["m"].nodes
    for a, b in zip(x[:-1], x[1:]):
        assert np.linalg.norm(closest_on_segment(a, b, centre) - centre) >= R * (1 - 1e-3)


def min_capsule_distance(x, centre, half_length, samples=4001):
    """Smallest distance of the line x to the axis segment of a capsule along world z."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    out = np.inf
    for a, b in zip(x[:-1], x[1:]):
        p = a + t * (b - a) - centre
        axial = np.clip(p[:, 2], -half_length, half_length)
        q = p.copy()
        q[:, 2] -= axial
        out = min(out, np.linalg.norm(q, axis=1).min())
    return out


@pytest.mark.parametrize("case", ["sphere_mid_segment", "sphere_node_at_centre",
                                  "ellipsoid_short_axis_along_line", "metaball_sphere",
                                  "capsule_crossing_axis"])
def test_line_exactly_through_a_field_centre_is_lifted_off(case):
    centre = np.array([0.1, 0.0, 0.0])
    if case == "sphere_mid_segment":
        scene, centre, R = _three_node_over_sphere(0.0)
        radii = np.full(3, R)
    elif case == "capsule_crossing_axis":       # capsule axis z, the line along x through it
        scene = scene_from([straight(5)], {}, [
            {"name": "c", "shape": "capsule", "effect": "repel", "bone": "base",
             "centre": centre.tolist(), "radius": 0.01, "half_length": 0.02}])
    else:
        radii = np.array({"sphere_node_at_centre": [0.01] * 3,
                          "ellipsoid_short_axis_along_line": [0.01, 0.02, 0.015],
                          "metaball_sphere": [0.01] * 3}[case])
        shape = "metaball" if case == "metaball_sphere" else "ellipsoid"
        scene = scene_from([straight(5)], {}, [
            {"name": "e", "shape": shape, "effect": "repel", "bone": "base",
             "centre": centre.tolist(), "radii": radii.tolist()}])
    r = scene.update({"s": -0.01})
    assert_finite(r)
    if case == "capsule_crossing_axis":
        assert min_capsule_distance(r["m"].nodes, centre, 0.02) >= 0.95 * 0.01
    else:
        assert min_scaled_radius(r["m"].nodes, centre, radii) >= 0.95
    # lifted off, but Newton converges slowly while a node presses on a small field
    # (measured: residual 1.05e-3 after 60 iterations for the node-at-centre sphere and
    # the capsule; the known limitation noted in the action-line issue)
    assert r.residual < (scene.options.tolerance if case in ("sphere_mid_segment",
                         "ellipsoid_short_axis_along_line", "metaball_sphere") else 1e-2)


# ---------------------------------------------------------------------------
# a posture jump of pi in one message
# ---------------------------------------------------------------------------
def _initial_residual(scene, q_input):
    """Residual of the warm start the scene would use for posture q_input."""
    m, d = scene.model, scene.data
    out = run_line_kernel(m.kernel_args, m.lines.n_nodes, m.skeleton.n_bones, len(m.lines.adr),
                          np.asarray(q_input, dtype=np.float64), d.x, d.v, d.pred,
                          d.dynamic, 0, 0, 0.0, 1.0, 0, m.reg)   # no iteration
    return float(out[-1].max())


def _jump_scene(mode, with_field):
    segs = tendon_segments(9, 1e3, n_tendon=1)
    fields = [{"name": "pulley", "shape": "capsule", "effect": "repel", "bone": "arm",
               "centre": [0.08, 0, 0], "radius": 0.01, "half_length": 0.03}] if with_field else None
    return scene_from([straight(10, insertion="arm", start=(0, 0.015, 0), segments=segs)],
                      {"mode": mode, "gravity": G}, fields)


@pytest.mark.parametrize("with_field", [False, True])
@pytest.mark.parametrize("target", [math.pi, -math.pi])
def test_posture_jump_of_pi_quasi_static(target, with_field):
    scene = _jump_scene("quasi_static", with_field)
    scene.update({"r": 0.0})
    q = scene.data.q.copy()
    q[scene.model.skeleton.input_index["r"]] = target
    before = _initial_residual(scene, q)
    r = scene.update({"r": target})
    assert_finite(r)
    assert r.iterations <= scene.options.max_iterations
    # measured: 30 iterations take the residual from 8.9e3 to 0.86 (no field); it would
    # converge in 43
    assert r.residual < scene.options.tolerance or r.residual < 1e-3 * before
    x = r["m"].nodes
    assert np.all(np.abs(x) < 0.3)
    # the next message converges
    r = scene.update({"r": target + 1e-6})
    assert_finite(r)
    assert r.residual < scene.options.tolerance
    # and with more iterations allowed the jump converges in one message
    fresh = _jump_scene("quasi_static", with_field)
    fresh.set_options(max_iterations=200)
    fresh.update({"r": 0.0})
    r2 = fresh.update({"r": target})
    assert r2.residual < fresh.options.tolerance
    np.testing.assert_allclose(r2["m"].nodes, r["m"].nodes, atol=1e-4)


@pytest.mark.parametrize("with_field", [False, True])
def test_posture_jump_of_pi_dynamic(with_field):
    scene = _jump_scene("dynamic", with_field)
    scene.update({"r": 0.0}, t=0.0)
    r = scene.update({"r": math.pi}, t=0.01)
    assert_finite(r)
    assert r.residual < scene.options.tolerance
    r, _ = settle(scene, {"r": math.pi}, 0.01, 0.5)
    assert_finite(r)
    assert np.all(np.abs(r["m"].nodes) < 0.3)
    assert r.residual < scene.options.tolerance


# ---------------------------------------------------------------------------
# non-finite joint input
# ---------------------------------------------------------------------------
BAD = [float("nan"), float("inf"), -float("inf")]


def test_non_finite_joint_input_rejected_quasi_static():
    scene = scene_from([straight(10, insertion="arm")])
    r0 = scene.update({"r": 0.3, "s": 0.01})
    x0, q0 = r0["m"].nodes.copy(), scene.data.q.copy()
    for bad in BAD:
        r = scene.update({"r": bad})
        assert r.rejected_joints == ["r"]
        np.testing.assert_array_equal(scene.data.q, q0)   # keeps its last value
        np.testing.assert_array_equal(r["m"].nodes, x0)          # nodes unchanged
        np.testing.assert_array_equal(scene.data.x, x0)
        assert np.isfinite(scene.data.v).all()
    # a valid value in the same message is applied; the bad one is still rejected
    r = scene.update({"r": float("nan"), "l": 0.0, "f": float("-inf")})
    assert sorted(r.rejected_joints) == ["f", "r"]
    np.testing.assert_array_equal(scene.data.q, q0)
    r = scene.update({"r": float("nan"), "s": 0.02})
    assert r.rejected_joints == ["r"]
    assert scene.data.q[scene.model.skeleton.input_index["s"]] == 0.02
    assert scene.data.q[scene.model.skeleton.input_index["r"]] == 0.3
    assert_finite(r)


def test_non_finite_joint_input_rejected_dynamic():
    """A rejected joint keeps its last value: the scene evolves exactly like a twin that
    received no value for it."""
    def make():
        sc = scene_from([straight(10, insertion="arm",
                                  belly={"stiffness": 5.0, "damping": 0.05})], {"mode": "dynamic"})
        sc.update({"r": 0.3}, t=0.0)
        settle(sc, {"r": 0.3}, 0.0, 0.2)
        return sc
    scene, twin = make(), make()
    q0 = scene.data.q.copy()
    x_pred = scene.data.x[[0, -1]].copy()
    t = 0.2
    for bad in BAD:
        t += 0.01
        r = scene.update({"r": bad}, t=t)
        rt = twin.update({}, t=t)
        assert r.rejected_joints == ["r"] and rt.rejected_joints == []
        np.testing.assert_array_equal(scene.data.q, q0)
        np.testing.assert_array_equal(r["m"].nodes, rt["m"].nodes)
        np.testing.assert_array_equal(r["m"].nodes[[0, -1]], x_pred)    # predefined: same
        assert np.isfinite(scene.data.x).all() and np.isfinite(scene.data.v).all()
    r = scene.update({"r": 0.3}, t=float("nan"))     # a non-finite time: one internal step
    assert_finite(r)


# ---------------------------------------------------------------------------
# property: random valid scenes and postures never give non-finite output
# ---------------------------------------------------------------------------
JOINT_RANGE = {"s": (-0.15, 0.15), "r": (-math.pi, math.pi), "l": (-0.1, 0.1),
               "f": (-math.pi, math.pi)}

unit = st.floats(0.0, 1.0, allow_nan=False)
signed = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def random_muscle(draw, name="m"):
    n = draw(st.integers(2, 12))
    a = np.array([draw(signed) for _ in range(3)]) * 0.05
    d = np.array([draw(signed) for _ in range(3)])
    if np.linalg.norm(d) < 0.1:
        d = np.array([1.0, 0.0, 0.0])
    d /= np.linalg.norm(d)
    length = 0.05 + 0.25 * draw(unit)
    nodes = []
    for i in range(n):
        p = a + d * length * i / (n - 1)
        if 0 < i < n - 1:
            p = p + np.array([draw(signed) for _ in range(3)]) * 0.2 * length / (n - 1)
        nd = {"position": p.tolist()}
        if draw(st.booleans()) and draw(st.booleans()):
            b1, b2 = draw(st.sampled_from(BONES)), draw(st.sampled_from(BONES))
            w = 0.05 + draw(unit)
            nd["bones"] = {b1: w} if b1 == b2 else {b1: w, b2: 1.0}
        else:
            nd["bone"] = draw(st.sampled_from(BONES))
        if 0 < i < n - 1:
            nd["dynamic"] = draw(st.booleans()) or draw(st.booleans())
            if draw(st.integers(0, 4)) == 0:
                nd["anchor"] = 10.0 ** draw(st.floats(0, 4))
        nodes.append(nd)
    segments = [{"stiffness": 10.0 ** draw(st.floats(0.0, 5.0)),
                 "damping": draw(st.sampled_from([0.0, 0.01, 0.1])),
                 "tendon": draw(st.booleans())} for _ in range(n - 1)]
    muscle = {"name": name, "nodes": nodes, "segments": segments,
              "node_mass": 10.0 ** draw(st.floats(-3, -1)),
              "pretension": draw(st.sampled_from([0.0, 0.3, 1.0])),
              "mesh": {"rings": 6, "sides": 5}}
    return muscle, a, d, length


@st.composite
def random_scene(draw):
    """1 to 3 random muscles, fields near the first one, random mode and postures."""
    drawn = [draw(random_muscle(f"m{i}")) for i in range(draw(st.integers(1, 3)))]
    muscles = [m for m, *_ in drawn]
    _, a, d, length = drawn[0]
    fields = []
    for k in range(draw(st.integers(0, 3))):
        shape = draw(st.sampled_from(["ellipsoid", "metaball", "capsule"]))
        on_line = a + d * length * draw(unit)
        size = 0.005 + 0.025 * draw(unit)
        f = {"name": f"f{k}", "shape": shape,
             "effect": draw(st.sampled_from(["repel", "attract"])),
             "bone": draw(st.sampled_from(BONES)),
             "centre": (on_line + np.array([draw(signed) for _ in range(3)]) * 1.5 * size).tolist(),
             "rpy": [draw(signed) * math.pi for _ in range(3)],
             "strength": 10.0 ** draw(st.floats(2, 5)),
             "influence": 0.001 + 0.01 * draw(unit)}
        if shape == "capsule":
            f["radius"] = size
            f["half_length"] = 0.04 * draw(unit)
        else:
            f["radii"] = [size * (0.5 + draw(unit)) for _ in range(3)]
        fields.append(f)
    solver = {"mode": draw(st.sampled_from(["quasi_static", "dynamic"]))}
    if draw(st.booleans()):
        solver["gravity"] = G
    postures = []
    for _ in range(draw(st.integers(1, 4))):
        q = {j: lo + (hi - lo) * draw(unit) for j, (lo, hi) in JOINT_RANGE.items()
             if draw(st.booleans())}
        postures.append((q, draw(st.sampled_from([None, 0.0, 0.004, 0.033, 0.05, 0.5]))))
    return muscles, fields, solver, postures


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_scene())
def test_random_scenes_and_postures_never_give_non_finite_output(case):
    muscles, fields, solver, postures = case
    scene = scene_from(muscles, solver, fields)
    assert np.isfinite(scene.model.rest_nodes).all()
    t = 0.0
    for q, dt in postures:
        if dt is None:
            r = scene.update(q)
        else:
            t += dt
            r = scene.update(q, t=t)
        # postures within the joint ranges are always usable: none may be rolled back
        assert not r.posture_rejected
        assert_finite(r)
        for m in r:
            assert np.isfinite(m.vertices).all() and np.isfinite(m.volume)
        assert np.isfinite(scene.data.x).all() and np.isfinite(scene.data.v).all()
        for muscle in muscles:
            m = r[muscle["name"]]
            assert m.nodes.shape == (len(muscle["nodes"]), 3)
            assert m.elongation.shape == (len(muscle["nodes"]) - 1,)
            assert np.abs(m.nodes).max() < 100.0
        assert 0 <= r.iterations
