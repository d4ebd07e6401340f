"""Behaviour of the action line (issue "Action line"): muscle_ros.model.scene / action_line.

Every scene is authored here as YAML text and run through the public entry point
``Scene.from_yaml(...).update(...)``. Expected values come from closed-form solutions
of the documented energy model where one exists (zero-rest-length belly springs
``k = EA / L0`` make many equilibria linear), and from an independent forward
kinematics (scipy rotations) for the predefined behaviour. No ROS needed.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from muscle_ros.model import action_line as al
from muscle_ros.model import fields as fieldmod
from muscle_ros import Scene

G = np.array([0.0, 0.0, -9.81])

# base (root); slider: prismatic along x; arm: revolute about z at (0.08, 0, 0);
# lift: prismatic along y
SKELETON = {
    "bones": ["base", "slider", "arm", "lift"],
    "joints": [
        {"name": "s", "type": "prismatic", "parent": "base", "child": "slider",
         "axis": [1, 0, 0]},
        {"name": "r", "type": "revolute", "parent": "base", "child": "arm",
         "origin": {"xyz": [0.08, 0, 0]}, "axis": [0, 0, 1]},
        {"name": "l", "type": "prismatic", "parent": "base", "child": "lift",
         "axis": [0, 1, 0]},
    ],
}


def scene_from(muscles, solver=None, fields=None, skeleton=None) -> Scene:
    doc = {"skeleton": skeleton or SKELETON, "muscles": muscles, "solver": solver or {}}
    if fields:
        doc["fields"] = fields
    return Scene.from_yaml(yaml.safe_dump(doc))


def straight(n=10, length=0.2, insertion="slider", name="m", start=(0.0, 0.0, 0.0),
             direction=(1.0, 0.0, 0.0), **extra):
    """A straight muscle of ``n`` evenly spaced nodes: origin on base, insertion on
    ``insertion``, inner nodes dynamic (default) and bound to base."""
    p0, u = np.asarray(start, float), np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    nodes = [{"position": (p0 + length * i / (n - 1) * u).tolist(),
              "bone": insertion if i == n - 1 else "base"} for i in range(n)]
    return dict({"name": name, "nodes": nodes}, **extra)


def segment_lengths(x):
    return np.linalg.norm(np.diff(x, axis=0), axis=1)


def lateral(x, a, b):
    """Offsets (n, 3) of points x from the straight line a -> b."""
    u = (b - a) / np.linalg.norm(b - a)
    r = x - a
    return r - np.outer(r @ u, u)


# ---------------------------------------------------------------------------
# (1) predefined behaviour: non-dynamic nodes follow their bones exactly
# ---------------------------------------------------------------------------
CHAIN = {
    "bones": ["torso", "upper", "lower"],
    "joints": [
        {"name": "j1", "type": "revolute", "parent": "torso", "child": "upper",
         "origin": {"xyz": [0.05, 0.02, 0.3], "rpy": [0.2, -0.1, 0.4]}, "axis": [0, 1, 0]},
        {"name": "j2", "type": "revolute", "parent": "upper", "child": "lower",
         "origin": {"xyz": [0.0, 0.01, -0.25], "rpy": [0.1, 0.0, 0.0]},
         "axis": [0.3, 1.0, 0.2]},
    ],
}


def _tf(xyz, rpy, axis, q):
    """URDF joint: Trans(xyz) Rot_rpy(rpy) Rot(axis, q), by scipy (independent of the package)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    T = np.eye(4)
    T[:3, :3] = (Rotation.from_euler("xyz", rpy) * Rotation.from_rotvec(axis * q)).as_matrix()
    T[:3, 3] = xyz
    return T


def _chain_fk(q1, q2):
    j1, j2 = CHAIN["joints"]
    t1 = _tf(j1["origin"]["xyz"], j1["origin"]["rpy"], j1["axis"], q1)
    t2 = t1 @ _tf(j2["origin"]["xyz"], j2["origin"]["rpy"], j2["axis"], q2)
    return {"torso": np.eye(4), "upper": t1, "lower": t2}


def _carry(bone, p, q1, q2):
    """The rest position p (scene frame) carried by ``bone`` to posture (q1, q2)."""
    now, rest = _chain_fk(q1, q2)[bone], _chain_fk(0.0, 0.0)[bone]
    return (now @ np.linalg.inv(rest) @ np.append(p, 1.0))[:3]


CHAIN_NODES = [
    ([0.10, 0.05, 0.25], {"bone": "torso"}),
    ([0.07, 0.04, 0.12], {"bone": "upper", "dynamic": False}),
    ([0.06, 0.03, 0.03], {"bones": {"upper": 0.3, "lower": 0.7}, "dynamic": False}),
    ([0.05, 0.025, -0.01], {"bone": "lower"}),                    # dynamic
    ([0.04, 0.02, -0.08], {"bones": {"upper": 1, "lower": 1}}),    # end: non-dynamic
]


def _chain_scene(mode, weights=(0.3, 0.7)):
    nodes = []
    for p, how in CHAIN_NODES:
        nd = dict(how, position=p)
        if "bones" in nd and nd["bones"] == {"upper": 0.3, "lower": 0.7}:
            nd["bones"] = {"upper": weights[0], "lower": weights[1]}
        nodes.append(nd)
    return scene_from([{"name": "m", "nodes": nodes}], {"mode": mode}, skeleton=CHAIN)


POSTURES = [(0.0, 0.0), (0.7, -0.4), (-1.3, 2.1), (math.pi, 0.5), (0.25, -2.9)]


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_non_dynamic_nodes_follow_their_bones_and_blends_are_normalised(mode):
    scene = _chain_scene(mode)
    scaled = _chain_scene(mode, weights=(3.0, 7.0))    # same blend, unnormalised weights
    for i, (q1, q2) in enumerate(POSTURES):
        t = 0.1 * i
        x = scene.update({"j1": q1, "j2": q2}, t=t)["m"].nodes
        xs = scaled.update({"j1": q1, "j2": q2}, t=t)["m"].nodes
        p = [np.array(c[0]) for c in CHAIN_NODES]
        np.testing.assert_allclose(x[0], p[0], atol=1e-12)                       # torso: fixed
        np.testing.assert_allclose(x[1], _carry("upper", p[1], q1, q2), atol=1e-12)
        blend = 0.3 * _carry("upper", p[2], q1, q2) + 0.7 * _carry("lower", p[2], q1, q2)
        np.testing.assert_allclose(x[2], blend, atol=1e-12)
        mid = 0.5 * _carry("upper", p[4], q1, q2) + 0.5 * _carry("lower", p[4], q1, q2)
        np.testing.assert_allclose(x[4], mid, atol=1e-12)
        # weights 3:7 are normalised to 0.3:0.7
        np.testing.assert_allclose(xs[[0, 1, 2, 4]], x[[0, 1, 2, 4]], atol=1e-12)
        assert np.isfinite(x).all()


def test_blend_is_not_a_single_bone():
    """Guard against a degenerate check: at a bent posture the blend differs from both bones."""
    p = np.array(CHAIN_NODES[2][0])
    up, lo = _carry("upper", p, 0.7, -1.4), _carry("lower", p, 0.7, -1.4)
    assert np.linalg.norm(up - lo) > 5e-3
    x = _chain_scene("quasi_static").update({"j1": 0.7, "j2": -1.4})["m"].nodes
    # the blend sits 0.7 of the way from the upper to the lower carried position
    assert np.linalg.norm(x[2] - up) == pytest.approx(0.7 * np.linalg.norm(up - lo), rel=1e-9)
    assert np.linalg.norm(x[2] - lo) == pytest.approx(0.3 * np.linalg.norm(up - lo), rel=1e-9)


# ---------------------------------------------------------------------------
# (2) set_dynamic at run time
# ---------------------------------------------------------------------------
def _five_node(mode, damping=0.01):
    """Ends fixed on base, 0.2 m apart; node 2 bound to the lift bone (its predefined
    position moves sideways), nodes 1 and 3 on base; all inner nodes dynamic."""
    nodes = [{"position": [0.05 * i, 0, 0], "bone": "lift" if i == 2 else "base"}
             for i in range(5)]
    return scene_from([{"name": "m", "nodes": nodes,
                        "belly": {"stiffness": 5.0, "damping": damping}}], {"mode": mode})


def test_set_dynamic_quasi_static_follow_then_continue_and_relax():
    scene = _five_node("quasi_static")
    free = _five_node("quasi_static")                   # never switched: the reference
    x = scene.update({"l": 0.02})["m"].nodes
    assert abs(x[2, 1]) < 1e-9                           # dynamic: on the straight line
    scene.set_dynamic("m", 2, False)
    for lift in (0.02, 0.035, -0.01):
        x = scene.update({"l": lift})["m"].nodes
        np.testing.assert_allclose(x[2], [0.1, lift, 0.0], atol=1e-12)   # its predefined position
        # the free neighbours relax around it: midpoints of their fixed neighbours
        np.testing.assert_allclose(x[1], 0.5 * (x[0] + x[2]), atol=1e-7)
        np.testing.assert_allclose(x[3], 0.5 * (x[2] + x[4]), atol=1e-7)
    before = scene.data.x.copy()
    scene.set_dynamic("m", 2, True)
    np.testing.assert_allclose(scene.data.x, before, atol=1e-9)       # switching moves nothing
    r = scene.update({"l": -0.01})                                     # same posture, recomputed
    assert r.recomputed
    ref = free.update({"l": -0.01})
    np.testing.assert_allclose(r["m"].nodes, ref["m"].nodes, atol=1e-9)  # relaxed: on the line
    assert abs(r["m"].nodes[2, 1]) < 1e-9


def test_set_dynamic_dynamic_mode_no_jump_then_relaxes():
    scene = _five_node("dynamic", damping=0.05)
    h = scene.options.time_step
    scene.set_dynamic("m", 2, False)

    def lift(t):
        return 0.02 * math.sin(2 * math.pi * 2 * t)

    i = 0
    for i in range(101):
        x = scene.update({"l": lift(i * h)}, t=i * h)["m"].nodes
        np.testing.assert_allclose(x[2], [0.1, lift(i * h), 0.0], atol=1e-12)
    before = scene.data.x.copy()
    v_bone = (lift(i * h) - lift((i - 1) * h)) / h
    assert abs(scene.data.v[2, 1] - v_bone) < 1e-9 * max(1.0, abs(v_bone))  # velocity kept
    scene.set_dynamic("m", 2, True)
    np.testing.assert_allclose(scene.data.x, before, atol=1e-9)        # no jump on switching
    offset = abs(before[2, 1])
    assert offset > 5e-3
    x1 = scene.update({"l": lift((i + 1) * h)}, t=(i + 1) * h)["m"].nodes
    step = np.linalg.norm(x1[2] - before[2])
    assert step < 0.1 * offset                          # one internal step: a small move
    # ... carrying on in the direction it moved (velocity continuity)
    assert np.sign(x1[2, 1] - before[2, 1]) == np.sign(v_bone)
    for k in range(i + 2, i + 2 + 1000):                # 2 s: relaxes onto the straight line
        x = scene.update({"l": lift(k * h)}, t=k * h)["m"].nodes
    assert abs(x[2, 1]) < 1e-4 and np.isfinite(x).all()


def test_set_dynamic_rejects_bad_node_index():
    scene = _five_node("quasi_static")
    with pytest.raises(IndexError):
        scene.set_dynamic("m", 5, False)


# ---------------------------------------------------------------------------
# (3) per-segment stiffness: tendons keep their length, the belly shortens
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("ratio", [1e4, 1e5, 1e6])
def test_tendons_keep_length_belly_takes_up_shortening(ratio):
    belly = 5.0
    flags = [True, True, False, False, False, False, False, True, True]
    segs = [{"tendon": True, "stiffness": belly * ratio} if f else {"stiffness": belly}
            for f in flags]
    scene = scene_from([straight(10, segments=segs)])
    tendon, bel = np.array(flags), ~np.array(flags)
    seg0 = 0.2 / 9
    for s in np.linspace(0.0, -0.06, 7)[1:]:
        r = scene.update({"s": s})
        m = r["m"]
        assert r.residual < scene.options.tolerance
        np.testing.assert_allclose(m.elongation[tendon], 1.0, atol=1e-3)
        # the belly takes up the whole change, uniformly
        expect = (bel.sum() * seg0 + s) / (bel.sum() * seg0)
        np.testing.assert_allclose(m.elongation[bel], expect, atol=1e-3)
        assert m.length == pytest.approx(0.2 + s, abs=1e-9)


# ---------------------------------------------------------------------------
# (4) taut under shortening up to 40 %
# ---------------------------------------------------------------------------
DIAG = np.array([1.0, 2.0, 2.0]) / 3.0
DIAG_START = np.array([0.01, -0.02, 0.03])
DIAG_SKELETON = {
    "bones": ["base", "slider"],
    "joints": [{"name": "s", "type": "prismatic", "parent": "base", "child": "slider",
                "axis": DIAG.tolist()}],
}


def _check_taut(x, length, gravity):
    a, b = x[0], x[-1]
    off = lateral(x, a, b)[1:-1]
    d = np.diff(x, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    dots = np.einsum("ij,ij->i", u[:-1], u[1:])
    assert dots.min() > 0.999, dots                       # no zigzag
    if not gravity:
        assert np.linalg.norm(off, axis=1).max() < 1e-6 * length
        return 0.0
    # smooth sag: in the plane of the line and gravity, all to one side, convex
    ax = (b - a) / np.linalg.norm(b - a)
    n = G - (G @ ax) * ax
    n /= np.linalg.norm(n)
    side = off @ n
    assert side.min() > 0
    assert np.abs(off - np.outer(side, n)).max() < 1e-9 * length + 1e-12   # no off-plane part
    full = np.concatenate([[0.0], side, [0.0]])
    assert np.all(np.diff(full, 2) < 0)                  # single hump, no ripple
    return float(side.max())


@pytest.mark.parametrize("gravity", [False, True])
@pytest.mark.parametrize("in_one_message", [False, True])
def test_taut_line_under_shortening_to_60_percent(gravity, in_one_message):
    length = 0.2
    solver = {"gravity": G.tolist()} if gravity else {}
    scene = scene_from([straight(10, length, start=DIAG_START, direction=DIAG)], solver,
                       skeleton=DIAG_SKELETON)
    # disturb the inner nodes sideways first: the line must come back taut, not just stay so
    rng = np.random.default_rng(7)
    x = scene.data.x.copy()
    x[1:-1] += rng.normal(scale=0.005, size=(8, 3))
    scene.data.x = x
    scene.data.invalidate()
    steps = [0.4] if in_one_message else np.linspace(0.05, 0.4, 8)
    for frac in steps:
        r = scene.update({"s": -frac * length})
        x = r["m"].nodes
        assert r.residual < scene.options.tolerance
        assert np.linalg.norm(x[-1] - x[0]) == pytest.approx((1 - frac) * length, abs=1e-12)
        _check_taut(x, length, gravity)
    if not gravity:                        # uniform belly: it shortens uniformly
        np.testing.assert_allclose(r["m"].elongation, 0.6, rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------
# (5) gravity sag: the discrete catenary of zero-rest-length springs is a parabola
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [3, 6, 10])
def test_gravity_sag_matches_the_discrete_parabola(n):
    length, ea, mass = 0.2, 5.0, 0.01
    k = ea / (length / (n - 1))
    with_g = scene_from([straight(n, length, belly={"stiffness": ea}, node_mass=mass)],
                        {"gravity": G.tolist()})
    without = scene_from([straight(n, length, belly={"stiffness": ea}, node_mass=mass)])
    for s in (0.0, -0.04):
        xg = with_g.update({"s": s})["m"].nodes
        x0 = without.update({"s": s})["m"].nodes
        i = np.arange(n)
        # k (z[i+1] - 2 z[i] + z[i-1]) = m g  =>  z_i = -(m g / 2k) i (n - 1 - i)
        expect = -(mass * 9.81 / (2 * k)) * i * (n - 1 - i)
        np.testing.assert_allclose(xg[:, 2], expect, atol=1e-9)
        assert np.all(xg[1:-1, 2] < 0)                    # below the straight line
        np.testing.assert_allclose(x0[:, 1:], 0.0, atol=1e-12)   # without gravity: on it
        np.testing.assert_allclose(xg[:, 1], 0.0, atol=1e-12)


# ---------------------------------------------------------------------------
# (6) anchor springs
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("anchor", [0.0, 20.0, 100.0, 1000.0])
def test_anchor_spring_pulls_toward_predefined_position(anchor):
    ea, L0 = 5.0, 0.1
    k = ea / L0
    nodes = [{"position": [0, 0, 0], "bone": "base"},
             {"position": [0.1, 0, 0], "bone": "lift", "anchor": anchor},
             {"position": [0.2, 0, 0], "bone": "base"}]
    scene = scene_from([{"name": "m", "nodes": nodes, "belly": {"stiffness": ea}}])
    for lift in (0.02, -0.01):
        x = scene.update({"l": lift})["m"].nodes
        p = np.array([0.1, lift, 0.0])
        # k (x0 - x) + k (x2 - x) + k_a (p - x) = 0
        expect = (k * x[0] + k * x[2] + anchor * p) / (2 * k + anchor)
        np.testing.assert_allclose(x[1], expect, atol=1e-9)


def test_stronger_anchors_pull_closer():
    dist = []
    for anchor in (0.0, 10.0, 100.0, 1000.0):
        m = straight(10, insertion="slider")
        for nd in m["nodes"][1:-1]:
            nd["anchor"] = anchor
        scene = scene_from([m], {"gravity": G.tolist()})
        x = scene.update({"s": -0.06})["m"].nodes
        pred = np.array([nd["position"] for nd in m["nodes"]])   # inner nodes: on base
        dist.append(np.linalg.norm(x[1:-1] - pred[1:-1], axis=1).max())
    assert all(a > b for a, b in zip(dist, dist[1:])), dist
    assert dist[-1] < 0.25 * dist[0]


# ---------------------------------------------------------------------------
# (7) quasi-static relaxation
# ---------------------------------------------------------------------------
def _nonlinear_scene(**solver):
    """Stiff tendons (non-zero rest length: a non-linear problem) and gravity."""
    segs = [{"tendon": True, "stiffness": 5e3}] + [{"stiffness": 5.0}] * 7 + \
           [{"tendon": True, "stiffness": 5e3}]
    return scene_from([straight(10, insertion="arm", segments=segs, pretension=0.5)],
                      dict({"gravity": G.tolist()}, **solver))


def _cold_iterations(scene):
    """Relaxation of the current posture started from the predefined positions."""
    lm = scene.model.lines
    bones = scene.model.skeleton.forward(scene.data.q)
    pred = al.predicted_positions(lm, bones)
    pose = fieldmod.pose_fields(lm.fields, bones)
    x, it, res = al.minimise(lm, pred.copy(), scene.data.dynamic, pred, pose,
                             scene.options.tolerance, scene.options.max_iterations)
    return it, x, res


def test_quasi_static_converges_and_reports_iterations():
    scene = _nonlinear_scene()
    for q in (0.3, 0.8, -0.5):
        r = scene.update({"r": q})
        assert r.recomputed
        assert 1 <= r.iterations <= scene.options.max_iterations
        assert r["m"].iterations == r.iterations
        assert r.residual < scene.options.tolerance
        assert r["m"].residual == pytest.approx(r.residual)
    again = scene.update({"r": -0.5})                    # identical posture: nothing to do
    assert not again.recomputed
    np.testing.assert_array_equal(again["m"].nodes, r["m"].nodes)
    scene.set_options(tolerance=1e-9)                        # run-time change of the tolerance
    r = scene.update({"r": -0.45})
    assert r.residual < 1e-9


def test_warm_start_needs_fewer_iterations_than_cold_relaxation():
    scene = _nonlinear_scene()
    scene.update({"r": 0.3})
    warm = scene.update({"r": 0.3001})
    cold, x_cold, res = _cold_iterations(scene)
    fresh = _nonlinear_scene().update({"r": 0.3001})     # a fresh scene jumping there
    assert warm.residual < scene.options.tolerance and res.max() < scene.options.tolerance
    np.testing.assert_allclose(warm["m"].nodes, x_cold, atol=1e-6)   # the same equilibrium
    assert warm.iterations < cold / 2, (warm.iterations, cold)
    assert warm.iterations < fresh.iterations / 2, (warm.iterations, fresh.iterations)


# ---------------------------------------------------------------------------
# (8) dynamic mode: sampling-rate independence, gaps, time going backwards
# ---------------------------------------------------------------------------
def _dyn_scene():
    return scene_from([straight(10, insertion="arm", belly={"stiffness": 5.0, "damping": 0.01})],
                      {"mode": "dynamic"})


def _run_sine(rate):
    scene = _dyn_scene()
    n = int(round(rate))
    for i in range(n + 1):
        t = i / rate
        r = scene.update({"r": 0.5 * math.sin(2 * math.pi * t)}, t=t)
    return scene, r


# measured: 0.33 mm (largest node distance) between 30 Hz and 1 kHz sampling after 1 s
SAMPLING_BOUND = 1e-3


def test_dynamic_same_motion_at_30hz_and_1khz_ends_in_the_same_state():
    a, ra = _run_sine(30.0)
    b, rb = _run_sine(1000.0)
    assert a.data.steps == b.data.steps == 500          # the same internal clock
    diff = np.linalg.norm(ra["m"].nodes - rb["m"].nodes, axis=1).max()
    assert diff < SAMPLING_BOUND, diff
    assert np.isfinite(ra["m"].nodes).all() and np.isfinite(rb["m"].nodes).all()
    np.testing.assert_allclose(ra["m"].nodes[[0, -1]], rb["m"].nodes[[0, -1]], atol=1e-12)


@pytest.mark.parametrize("t0", [0.0, 3.7])
def test_dynamic_long_gap_resets_to_the_quasi_static_equilibrium(t0):
    a, b = _dyn_scene(), _dyn_scene()
    a.update({"r": 0.0}, t=t0)
    a.update({"r": 0.2}, t=t0 + 0.02)                # moving
    ra = a.update({"r": 0.5}, t=t0 + 10.0)           # a pause: longer than max_gap
    rb = b.update({"r": 0.5}, t=t0 + 10.0)           # a fresh scene, first posture there
    assert ra.reset and rb.reset and a.data.steps == b.data.steps == 0
    assert not a.data.v.any()
    np.testing.assert_allclose(ra["m"].nodes, rb["m"].nodes, rtol=0, atol=1e-6)
    # and the clocks carry on in step
    ra = a.update({"r": 0.5}, t=t0 + 10.05)
    rb = b.update({"r": 0.5}, t=t0 + 10.05)
    assert ra.steps == rb.steps == round(0.05 / a.options.time_step)
    np.testing.assert_allclose(ra["m"].nodes, rb["m"].nodes, rtol=0, atol=1e-6)


def test_dynamic_time_going_backwards_resets():
    scene = _dyn_scene()
    for i in range(20):
        r = scene.update({"r": 0.02 * i}, t=0.01 * i)
        assert not r.reset                              # the first at the rest posture
    r = scene.update({"r": 0.1}, t=0.05)
    assert r.reset
    assert np.isfinite(r["m"].nodes).all() and np.isfinite(scene.data.v).all()
    assert np.abs(scene.data.v).max() == 0.0
    assert r.residual < scene.options.tolerance          # restarted from an equilibrium
    r = scene.update({"r": 0.1}, t=0.06)
    assert not r.reset and np.isfinite(r["m"].nodes).all()


# ---------------------------------------------------------------------------
# (9) numerical damping of the implicit step
# ---------------------------------------------------------------------------
def test_undamped_5hz_mode_keeps_most_of_its_amplitude_after_one_period():
    """Middle node of a 3-node line, ends fixed, zero-rest-length springs k = EA / L0:
    both lateral and axial stiffness are 2k, so omega^2 = 2k / m. For 5 Hz with
    m = 0.01 kg and L0 = 0.1 m: k = (10 pi)^2 m / 2 = 4.9348 N/m, EA = k L0 = 0.49348 N."""
    m, f, L0 = 0.01, 5.0, 0.1
    w = 2 * math.pi * f
    ea = w * w * m / 2 * L0
    nodes = [{"position": [0, 0, 0], "bone": "base"},
             {"position": [0.1, 0, 0], "bone": "lift", "dynamic": False},
             {"position": [0.2, 0, 0], "bone": "base"}]
    scene = scene_from([{"name": "m", "nodes": nodes, "node_mass": m,
                         "belly": {"stiffness": ea, "damping": 0.0}}])
    amp = 0.01
    scene.update({"l": amp})                        # hold it displaced sideways, at rest
    scene.set_options(mode="dynamic")
    scene.set_dynamic("m", 1, True)                 # ... and release it
    h = scene.options.time_step
    assert h == 0.002                               # the default internal step
    y = [scene.update({"l": amp}, t=0.0)["m"].nodes[1, 1]]
    for i in range(1, 301):
        y.append(scene.update({"l": amp}, t=i * h)["m"].nodes[1, 1])
    y = np.array(y)
    t = np.arange(len(y)) * h
    # period from the zero crossings
    s = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
    zc = t[s] + h * y[s] / (y[s] - y[s + 1])
    period = 2 * np.mean(np.diff(zc))
    assert period == pytest.approx(1 / f, rel=0.01), period      # measured 0.2003 s
    n_period = int(round(1 / f / h))
    ratio = y[n_period] / amp
    assert ratio >= 0.5, ratio                                    # measured 0.8212
    # backward Euler: |z| = (1 + (w h)^2)^(-1/2) per step
    assert ratio == pytest.approx((1 + (w * h) ** 2) ** (-n_period / 2), rel=0.01)


# ---------------------------------------------------------------------------
# (10) energy never grows without input
# ---------------------------------------------------------------------------
def _spring_energy(scene, x):
    """sum of k * hinge(L - l) with k = EA/L0, l = L0 - T0/k (T0 = pretension x max belly
    EA), from the authored spec: k/2 (L - l)^2 in tension, 0 when slack."""
    e = 0.0
    start = 0
    for spec in scene.spec.muscles:
        n = len(spec.nodes)
        p = np.array([nd.position for nd in spec.nodes])
        L0 = segment_lengths(p)
        ea = np.array([sg.stiffness for sg in spec.segments])
        belly = np.array([not sg.tendon for sg in spec.segments])
        t0 = spec.pretension * ea[belly if belly.any() else slice(None)].max()
        k = ea / L0
        ell = L0 - t0 / k
        # tension only, the kink smoothed over +-delta = 1e-5 L0 (the documented law)
        st = segment_lengths(x[start:start + n]) - ell
        d = 1e-5 * L0
        e += np.sum(k * np.where(st >= d, 0.5 * st ** 2 + d ** 2 / 6,
                                 np.where(st <= -d, 0.0, (st + d) ** 3 / (12 * d))))
        start += n
    return e


def _mechanical_energy(scene, g):
    x, v, dyn = scene.data.x, scene.data.v, scene.data.dynamic
    mass = np.array([spec.node_mass for spec in scene.spec.muscles
                     for _ in spec.nodes])
    kinetic = 0.5 * np.sum(mass[dyn] * np.einsum("ij,ij->i", v[dyn], v[dyn]))
    return kinetic + _spring_energy(scene, x) - np.sum(mass * (x @ g))


def _released(segs, gravity, disturbance, steps=1000, tolerance=None):
    """Relax at a shortened posture (quasi-static), switch to dynamic, displace the inner
    nodes by ``disturbance`` (8, 3) and let go with the posture held: (energy per step,)."""
    solver = {"gravity": G.tolist()} if gravity else {}
    scene = scene_from([straight(10, segments=segs)], solver)
    g = G if gravity else np.zeros(3)
    scene.update({"s": -0.05})
    scene.set_options(mode="dynamic")
    if tolerance is not None:
        scene.set_options(tolerance=tolerance)
    h = scene.options.time_step
    scene.update({"s": -0.05}, t=0.0)
    x = scene.data.x.copy()
    x[1:-1] += disturbance
    scene.data.x = x
    scene.data.invalidate()
    energy = [_mechanical_energy(scene, g)]
    for i in range(1, steps + 1):
        r = scene.update({"s": -0.05}, t=i * h)
        energy.append(_mechanical_energy(scene, g))
    assert np.isfinite(r["m"].nodes).all()
    return np.array(energy)


def _segments(damping, tendons=True):
    tendon = {"tendon": True, "stiffness": 5e3, "damping": damping}
    belly = {"stiffness": 5.0, "damping": damping}
    return [tendon] + [belly] * 7 + [tendon] if tendons else [belly] * 9


def _pluck(amplitude=0.01, noise=0.002, seed=3):
    """A smooth sideways pluck of the belly plus a little random disturbance (m)."""
    i = np.arange(1, 9)
    d = np.zeros((8, 3))
    d[:, 1] = amplitude * np.sin(np.pi * i / 9)
    d[:, 2] = 0.5 * amplitude * np.sin(2 * np.pi * i / 9)
    return d + np.random.default_rng(seed).normal(scale=noise, size=(8, 3))


# Largest single-step growth relative to the initial energy. Measured with the default
# tolerance (1e-4): 6e-8 (2e-8 J), only at steps that take 0 Newton iterations (the
# inertial prediction already meets the tolerance, an explicit drift); with the
# tolerance at 1e-8 every step decreases the energy.
ENERGY_TOL = {None: 2e-7, 1e-8: 1e-12}


@pytest.mark.parametrize("damping,gravity,tendons,tolerance", [
    (0.0, False, True, None), (0.0, True, True, None), (0.05, False, True, None),
    (0.05, True, True, None), (0.0, True, False, None), (0.0, True, False, 1e-8)])
def test_dynamic_energy_never_grows_without_input(damping, gravity, tendons, tolerance):
    energy = _released(_segments(damping, tendons), gravity, _pluck(), tolerance=tolerance)
    growth = np.diff(energy) / abs(energy[0])
    assert growth.max() <= ENERGY_TOL[tolerance], (growth.max(), int(np.argmax(growth)))
    assert energy[-1] < energy[0]
    if damping:                 # physical damping on top of the numerical one: lower still
        undamped = _released(_segments(0.0, tendons), gravity, _pluck(), steps=200)
        assert energy[200] < undamped[-1]


def test_dynamic_energy_never_grows_after_a_large_random_release():
    d = np.random.default_rng(3).normal(scale=0.01, size=(8, 3))
    energy = _released(_segments(0.0), False, d, steps=200)
    growth = np.diff(energy) / abs(energy[0])
    assert growth.max() <= ENERGY_TOL[None], (growth.max(), int(np.argmax(growth)))


# ---------------------------------------------------------------------------
# (11) results
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("gravity", [False, True])
def test_results_length_elongation_rest_length(gravity):
    segs = [{"tendon": True, "stiffness": 5e3}] + [{"stiffness": 5.0}] * 6 + \
           [{"tendon": True, "stiffness": 5e3}]
    solver = {"gravity": G.tolist()} if gravity else {}
    scene = scene_from([straight(9, insertion="arm", segments=segs),
                        straight(4, name="other", start=(0, 0.05, 0))], solver)
    rest = scene.update({})
    for name in ("m", "other"):
        m = rest[name]
        np.testing.assert_allclose(m.elongation, 1.0, atol=1e-9)       # rest posture: all ones
        assert m.rest_length == pytest.approx(segment_lengths(m.nodes).sum(), abs=1e-12)
        assert m.length == pytest.approx(m.rest_length, abs=1e-12)
        assert m.length_ratio == pytest.approx(1.0)
    if not gravity:                           # a straight authored line is its own rest line
        assert rest["m"].rest_length == pytest.approx(0.2, abs=1e-12)
        assert rest["other"].rest_length == pytest.approx(0.2, abs=1e-12)
    rest_seg = {name: segment_lengths(rest[name].nodes) for name in ("m", "other")}
    for q in ({"r": 0.6}, {"r": -0.9, "s": 0.03}):
        r = scene.update(q)
        for name in ("m", "other"):
            m = r[name]
            seg = segment_lengths(m.nodes)
            assert m.nodes.shape == (len(seg) + 1, 3) and m.elongation.shape == seg.shape
            assert m.length == pytest.approx(seg.sum(), abs=1e-12)
            np.testing.assert_allclose(m.elongation, seg / rest_seg[name], rtol=1e-12)
            assert m.rest_length == pytest.approx(rest[name].rest_length, abs=0)
    if not gravity:
        assert r["other"].length == pytest.approx(0.23, abs=1e-9)      # moved with the slider
