"""Dynamic mode bounded: ``time_step`` within [1e-5, 0.1] s, at most ``max_steps``
internal steps per update (a longer gap is clamped, the clock re-based and the
result says so), and every time -- backwards, NaN, huge -- a defined result
without an exception. Work is asserted as the number of internal steps, never
as wall-clock time."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from muscle_ros import Scene
from muscle_ros.model.options import MAX_STEPS_PER_UPDATE, TIME_STEP_RANGE, Options
from muscle_ros.model.spec import SolverSpec

# base (root) -> arm (revolute about z at x = 0.08); one muscle with a dynamic belly
DOC = {
    "skeleton": {
        "bones": ["base", "arm"],
        "joints": [{"name": "r", "type": "revolute", "parent": "base", "child": "arm",
                    "origin": {"xyz": [0.08, 0, 0]}, "axis": [0, 0, 1]}],
    },
    "muscles": [{"name": "m", "belly": {"stiffness": 5.0, "damping": 0.05},
                 "nodes": [{"position": [0.02 * i, 0, 0], "bone": "arm" if i == 9 else "base"}
                           for i in range(10)]}],
    "solver": {"mode": "dynamic"},
}


def scene(**options) -> Scene:
    s = Scene.from_yaml(yaml.safe_dump(DOC))
    if options:
        s.set_options(**options)
    return s


def assert_defined(r):
    """A usable result: every number finite, the state not rolled back."""
    assert not r.posture_rejected
    for m in r:
        assert np.isfinite(m.nodes).all() and math.isfinite(m.length)
        assert math.isfinite(m.residual)
    assert 0 <= r.steps


# -- time_step in its documented range ------------------------------------------------
def test_the_range_is_documented_and_the_default_within_it():
    assert TIME_STEP_RANGE == (1e-5, 0.1)
    assert TIME_STEP_RANGE[0] <= Options().time_step <= TIME_STEP_RANGE[1]
    assert "[1e-5, 0.1]" in Options.__doc__
    assert MAX_STEPS_PER_UPDATE == Options().max_steps == 1000


@pytest.mark.parametrize("h", [1e-300, 1e-7, 9.99e-6, 0.1000001, 1.0, 5.0])
def test_time_step_outside_the_range_is_refused(h):
    s = scene()
    before = s.options
    with pytest.raises(ValueError, match=r"time_step must be within \[1e-05, 0.1\] s"):
        s.set_options(time_step=h)
    assert s.options is before
    r = s.update({"r": 0.1}, t=0.0)                 # still runs, with the old step
    assert_defined(r)


@pytest.mark.parametrize("h", [0.0, -0.002, math.nan, math.inf, "0.01", True, None])
def test_time_step_that_is_not_a_positive_number_is_refused(h):
    with pytest.raises(ValueError, match="time_step"):
        scene().set_options(time_step=h)


@pytest.mark.parametrize("h", [1e-5, 0.1])
def test_the_ends_of_the_range_are_accepted(h):
    s = scene(time_step=h)
    assert s.options.time_step == h
    s.update({}, t=0.0)
    assert_defined(s.update({"r": 0.2}, t=0.05))


@pytest.mark.parametrize("bad", [0, -1, 100_001, 1.5, "10", True, None])
def test_max_steps_must_be_an_integer_within_its_range(bad):
    with pytest.raises(ValueError, match="max_steps"):
        scene().set_options(max_steps=bad)


def test_an_unvalidated_time_step_is_used_at_the_nearest_end_of_the_range():
    """A solver section built in code is not validated: 1e-300 runs as 1e-5, with no
    ZeroDivisionError and at most max_steps steps."""
    s = scene()
    s.options = s.options                           # the scene's own options validate
    bad = replace(s.model.options, time_step=1e-300)
    from muscle_ros.model.update import update
    update(s.model, s.data, {}, 0.0, bad)
    r = update(s.model, s.data, {"r": 0.3}, 0.05, bad)
    assert_defined(r)
    assert r.steps == MAX_STEPS_PER_UPDATE and r.steps_clamped
    assert s.data.h == TIME_STEP_RANGE[0]
    for h in (0.0, -1.0, math.nan, math.inf, 1e300):
        r = update(s.model, s.data, {"r": 0.1}, 0.1, replace(bad, time_step=h))
        assert_defined(r)
        assert r.steps <= MAX_STEPS_PER_UPDATE


def test_a_scene_file_time_step_is_refused_by_the_options():
    spec = SolverSpec(time_step=1e-300)
    with pytest.raises(ValueError, match="time_step"):
        Options.from_solver(spec).validate()


# -- the cap on internal steps --------------------------------------------------------------
def test_a_10_s_gap_with_a_small_step_runs_at_most_the_cap():
    s = scene(time_step=1e-5, max_gap=60.0)
    s.update({"r": 0.0}, t=0.0)
    r = s.update({"r": 0.5}, t=10.0)                # 1e6 steps asked for
    assert r.steps == MAX_STEPS_PER_UPDATE and r.steps_clamped
    assert_defined(r)
    # the clock is re-based on t: the next 1 ms asks for 100 steps, not a backlog
    r = s.update({"r": 0.5}, t=10.001)
    assert r.steps == 100 and not r.steps_clamped
    assert s.data.t0 + s.data.steps * s.data.h == pytest.approx(10.001, abs=1e-5)


def test_the_cap_is_an_option():
    s = scene(time_step=1e-4, max_steps=50)
    s.update({}, t=0.0)
    r = s.update({"r": 0.2}, t=0.02)                # 200 steps asked for
    assert r.steps == 50 and r.steps_clamped
    assert r.iterations <= 50 * s.options.max_iterations
    s.set_options(max_steps=1000)
    r = s.update({"r": 0.3}, t=0.04)
    assert r.steps == 200 and not r.steps_clamped


def test_a_gap_of_exactly_the_cap_is_not_reported_clamped():
    s = scene(time_step=1e-5)
    s.update({}, t=0.0)
    r = s.update({"r": 0.1}, t=0.01)                # 1000 steps of 1e-5 s
    assert r.steps == 1000 and not r.steps_clamped


def test_a_gap_longer_than_max_gap_resets_to_the_quasi_static_equilibrium():
    s = scene()                                      # 2 ms steps, max_gap 0.1 s
    s.update({}, t=0.0)
    s.update({"r": 0.1}, t=0.01)                    # moving: velocities not zero
    r = s.update({"r": 0.2}, t=30.0)
    assert r.steps == 0 and r.reset and not r.steps_clamped
    assert not s.data.v.any()                        # at rest
    q = Scene.from_yaml(yaml.safe_dump(DOC))
    q.set_options(mode="quasi_static", tolerance=s.options.tolerance)
    # the same equilibrium, to the solver's tolerance (this muscle's energy is convex:
    # one minimum, reached from a different start)
    np.testing.assert_allclose(r["m"].nodes, q.update({"r": 0.2})["m"].nodes, rtol=0, atol=1e-6)
    r = s.update({"r": 0.2}, t=30.01)               # and the clock starts again at t
    assert r.steps == 5 and not r.reset


def test_a_clamped_gap_equals_a_gap_of_the_cap():
    """Clamping a gap to the cap runs exactly what a gap of the cap runs."""
    a, b = scene(time_step=1e-4, max_steps=100, max_gap=1.0), \
        scene(time_step=1e-4, max_steps=100, max_gap=1.0)
    a.update({}, t=1.0)
    b.update({}, t=1.0)
    ra = a.update({"r": 0.4}, t=1.5)                 # 5000 steps asked, 100 run
    rb = b.update({"r": 0.4}, t=1.01)                # exactly 100 steps
    assert ra.steps_clamped and not rb.steps_clamped and ra.steps == rb.steps == 100
    np.testing.assert_array_equal(ra["m"].nodes, rb["m"].nodes)


# -- times that are not a plain step forward ---------------------------------------
def test_time_going_backwards_resets_without_steps():
    s = scene()
    s.update({}, t=5.0)
    s.update({"r": 0.2}, t=5.05)
    r = s.update({"r": 0.3}, t=1.0)
    assert r.reset and r.steps == 0 and not r.steps_clamped
    assert_defined(r)
    r = s.update({"r": 0.3}, t=1.01)
    assert not r.reset and r.steps == 5


@pytest.mark.parametrize("t", [math.nan, math.inf, -math.inf, None, "soon", True])
def test_a_time_that_is_not_a_finite_number_is_one_step(t):
    s = scene()
    s.update({}, t=0.0)
    r = s.update({"r": 0.1}, t=t)
    assert r.steps == 1 and not r.reset and r.t is None
    assert_defined(r)
    assert s.data.t == 0.0                           # the clock's time is kept


@pytest.mark.parametrize("t", [1e300, 1.7e308, -1.7e308, 1e15, 5e-324])
def test_huge_and_tiny_times_are_defined(t):
    s = scene(time_step=1e-5, max_gap=60.0)
    s.update({}, t=0.0)
    r = s.update({"r": 0.2}, t=t)
    assert_defined(r)
    assert r.steps <= MAX_STEPS_PER_UPDATE
    r2 = s.update({"r": 0.25}, t=t)                  # the same time again: nothing to integrate
    assert_defined(r2)
    assert r2.steps == 0
    r3 = s.update({"r": 0.3}, t=0.0)                 # and back
    assert_defined(r3)
    assert r3.steps <= MAX_STEPS_PER_UPDATE


def test_a_long_random_stream_of_times_never_raises_nor_exceeds_the_cap():
    rng = np.random.default_rng(9)
    s = scene(time_step=1e-5, max_gap=60.0, max_steps=200)
    choices = [lambda: rng.uniform(-1e3, 1e3), lambda: math.nan, lambda: None,
               lambda: 10.0 ** rng.uniform(-300, 300), lambda: -(10.0 ** rng.uniform(-300, 300)),
               lambda: math.inf]
    clamped = 0
    for _ in range(300):
        k = rng.integers(0, 8)
        last = s.data.t if s.data.t is not None else 0.0
        t = last + rng.uniform(0, 0.003) if k >= len(choices) else choices[k]()
        r = s.update({"r": float(rng.uniform(-1, 1))}, t=t)
        assert_defined(r)
        assert r.steps <= 200
        assert r.iterations <= max(r.steps, 1) * s.options.max_iterations
        if r.steps_clamped:
            clamped += 1
            assert r.steps == 200
    assert clamped > 0                               # the stream did ask for more than the cap


# -- convergence over the internal steps ----------------------------------------------
_EVERY_STEP = r'''
import json, sys
from muscle_ros.model import kernels
import muscle_ros
from muscle_ros.scene import bundled_scene_path

worst = []
_minimise = kernels._minimise
def recording(*args):                   # the pure-Python kernels look _minimise up here
    it = _minimise(*args)               # one internal step; args[33]: the residuals
    worst.append(float(args[33].max()) if len(args[33]) else 0.0)
    return it
kernels._minimise = recording

names = ["shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion",
         "forearm_pronation"]
# a jump at 30 Hz whose second internal step stops above the tolerance on the bundled
# arm (the postures of the deltoids' stiff via points converge since those were softened)
postures = [[2.959, 0.375, 0.743, 0.339, 1.611], [2.938, 0.937, 1.042, 0.416, 2.056]]
scene = muscle_ros.Scene.from_file(bundled_scene_path())
scene.set_options(mode="dynamic", max_iterations=2)   # few: some steps stop short
out = []
for i, q in enumerate(postures):
    worst.clear()
    r = scene.update(dict(zip(names, q)), t=i / 30.0, meshes=False)
    out.append({"steps": list(worst), "converged": bool(r.converged), "residual": r.residual})
print(json.dumps({"tolerance": scene.options.tolerance, "updates": out}))
'''


def test_dynamic_converged_reflects_every_internal_step():
    """An update whose earlier internal step stopped above the tolerance must not be
    reported converged. Runs the pure-Python kernels in a child process, where the
    Newton solve can be wrapped to see every step's residual."""
    import json
    import os
    import subprocess
    import sys
    env = dict(os.environ, MUSCLE_ROS_NO_NUMBA="1")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-c", _EVERY_STEP], env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.splitlines()[-1])
    tol = report["tolerance"]
    hard = [u for u in report["updates"] if any(s > tol for s in u["steps"][:-1])]
    assert hard, "no update had an unconverged earlier step: the case tests nothing"
    for u in hard:
        assert not u["converged"] and u["residual"] >= max(u["steps"])
