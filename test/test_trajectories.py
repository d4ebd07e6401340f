"""Hard-case trajectories on the bundled arm: sweeps of every joint in 0.5 degree
steps, random smooth motion within the joint limits at 30 and 100 Hz, fast punches
(wrist above 2 m/s), jumps between random postures (200 mm of wrist travel between
30 Hz frames), a clip looping back to its start, in quasi-static and dynamic mode.

Every result must be converged or flagged (each muscle's ``converged`` is exactly
``residual <= tolerance``, the update's is all of them), nothing non-finite, no
posture refused. With the scene's default options the quasi-static solves must
all converge. ``MUSCLE_ROS_HARD_N`` (default 150) sets the length of the runs.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from muscle_ros import Scene
from muscle_ros.model.data import make_data
from muscle_ros.model.update import update
from muscle_ros.scene import bundled_scene_path

HARD_N = int(os.environ.get("MUSCLE_ROS_HARD_N", "150"))
STEP = math.radians(0.5)
#: m per 0.5 degree step: the bound on a node's motion relative to its carried
#: prediction. Measured on the bundled arm, every node of every muscle on a smooth
#: branch stays below 0.65 mm per step (the largest: deltoid_middle near full
#: abduction, brachioradialis and the biceps crossing the elbow); a wrap changing
#: side or a line released by a field moves nodes 4.8 .. 36 mm in one step.
SNAP = 2e-3
#: (muscle, joint) sweeps from rest where the bundled scene has a genuine snap --
#: the line leaves a wrap or an attracting field in one step -- with the largest
#: step measured (mm) and where. They are asserted to still snap, so that this list
#: can only shrink when the scene is fixed, never hide a new one.
KNOWN_SNAPS = {
    # its string passes either side of the 3 mm glenoid capsule, from one step to the
    # next, near 146-149, 165 and 176-180 deg
    ("triceps_long", "shoulder_flexion"): "7.6 mm at 179.5 deg",
}


@pytest.fixture(scope="module")
def arm():
    return Scene.from_file(bundled_scene_path())


def fresh(scene, **options):
    s = Scene.__new__(Scene)
    s.model, s.data, s._options = scene.model, make_data(scene.model), scene.options
    if options:
        s.set_options(**options)
    return s


def check(scene, r):
    """Converged or flagged, finite, not refused."""
    assert not r.posture_rejected
    tol = scene.options.tolerance
    flags = []
    for m in r:
        assert np.isfinite(m.nodes).all() and math.isfinite(m.length)
        assert math.isfinite(m.residual) and m.residual >= 0
        assert m.converged == (m.residual <= tol), (m.name, m.residual)
        flags.append(m.converged)
        if m.vertices is not None:
            assert np.isfinite(m.vertices).all()
    assert r.converged == all(flags)
    assert r.residual == max(m.residual for m in r)


def wrist(r):
    """The wrist centre (m): the wrist joint's origin carried by the radius."""
    j = WRIST_JOINT
    return (r.bones[r.bone_names.index(j.parent)] @ np.r_[j.xyz, 1.0])[:3]


def _wrist_joint():
    spec = Scene.from_file(bundled_scene_path()).spec
    return next(j for j in spec.skeleton.joints if j.name == "wrist")


WRIST_JOINT = _wrist_joint()


def within_limits(scene, q):
    sk = scene.model.skeleton
    return np.clip(q, sk.input_lower, sk.input_upper)


def smooth_trajectory(scene, n, rate, seed):
    """Random smooth motion within the limits: per joint a sum of three sines of
    0.1 .. 1 Hz about a random centre, clipped to the joint's range."""
    sk = scene.model.skeleton
    rng = np.random.default_rng(seed)
    lo, hi = sk.input_lower, sk.input_upper
    t = np.arange(n)[:, None] / rate
    mid, amp = rng.uniform(lo, hi), (hi - lo) / 2
    q = mid + sum(amp * rng.uniform(0.1, 0.5, len(lo))
                  * np.sin(2 * math.pi * rng.uniform(0.1, 1.0, len(lo)) * t
                           + rng.uniform(0, 2 * math.pi, len(lo))) for _ in range(3))
    return [dict(zip(scene.joint_names, within_limits(scene, row).tolist())) for row in q]


def punch(scene, rate, speed=2.2, n_punches=3):
    """Punches: from a guard (elbow flexed, arm at the side) to full reach forward
    and back, each a minimum-jerk move whose duration gives a peak wrist speed of
    about ``speed`` m/s (peak = 1.875 L / T for a path of length L)."""
    names = scene.joint_names
    guard = {"shoulder_flexion": 0.4, "shoulder_abduction": 0.2, "shoulder_rotation": 0.3,
             "elbow_flexion": 2.1, "forearm_pronation": 1.4}
    reach = {"shoulder_flexion": 1.55, "shoulder_abduction": 0.1, "shoulder_rotation": 0.0,
             "elbow_flexion": 0.05, "forearm_pronation": 1.6}
    a = np.array([guard[j] for j in names])
    b = np.array([reach[j] for j in names])
    probe = fresh(scene)
    s = np.linspace(0, 1, 200)
    path = np.array([wrist(probe.update(dict(zip(names, (a + (b - a) * u).tolist())),
                                        meshes=False)) for u in s])
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    duration = 1.875 * length / speed
    k = max(int(round(duration * rate)), 2)
    u = np.linspace(0, 1, k)
    mj = 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5
    out = []
    for _ in range(n_punches):
        for f in np.concatenate([mj, mj[::-1]]):
            out.append(dict(zip(names, (a + (b - a) * f).tolist())))
    return out


def sweep(scene, joint, direction):
    sk = scene.model.skeleton
    j = scene.joint_names.index(joint)
    angles = np.arange(sk.input_lower[j], sk.input_upper[j] + 1e-12, STEP)
    return angles if direction > 0 else angles[::-1]


def step_motion(scene, joint, direction):
    """{muscle: (largest node motion relative to its carried prediction per step (m),
    angle (deg))} over a sweep of ``joint`` from rest, every result checked."""
    lm, lay = scene.model.lines, scene.model.layout
    dyn = lm.dynamic0
    worst, prev = {}, None
    for a in sweep(scene, joint, direction):
        r = scene.update({joint: float(a)}, meshes=False)
        check(scene, r)
        x, pred = r.arrays.nodes, scene.data.pred
        if prev is not None:
            d = np.where(dyn, np.linalg.norm((x - prev[0]) - (pred - prev[1]), axis=1), 0.0)
            for m, s, n in zip(lay.muscle_names, lay.adr, lay.num):
                if d[s:s + n].max() > worst.get(m, (0.0,))[0]:
                    worst[m] = (float(d[s:s + n].max()), math.degrees(a))
        prev = (x, pred)
    return worst


JOINTS = ["shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion",
          "forearm_pronation"]


@pytest.mark.parametrize("joint", JOINTS)
def test_sweeps_of_every_joint_move_every_node_smoothly(arm, joint):
    """The measure: per step, how far each dynamic node moves apart from how its
    carried prediction (its rest position carried by its bones) moves. Whatever the
    bones do, a node riding with them scores zero; a line sliding over a wrap scores
    the slide, which is proportional to the step; a snap scores the jump. So one
    bound holds for every muscle and joint, independent of the lever arm."""
    for direction in (1, -1):
        worst = step_motion(fresh(arm), joint, direction)
        smooth = {m: w for m, w in worst.items() if (m, joint) not in KNOWN_SNAPS}
        bad = {m: (f"{w[0] * 1e3:.2f} mm", f"{w[1]:.1f} deg") for m, w in smooth.items()
               if w[0] > SNAP}
        assert not bad, bad
        known = [m for m, j in KNOWN_SNAPS if j == joint]
        for m in known:                    # still there: the list is not stale
            if direction > 0:
                assert worst[m][0] > SNAP, (m, joint, "no longer snaps: remove it from "
                                            "KNOWN_SNAPS", worst[m])


@pytest.mark.parametrize("rate", [30.0, 100.0])
@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_random_smooth_trajectories_within_the_limits(arm, rate, mode):
    scene = fresh(arm, mode=mode)
    traj = smooth_trajectory(scene, HARD_N, rate, seed=int(rate) + len(mode))
    for i, p in enumerate(traj):
        r = scene.update(p, t=i / rate, meshes=False)
        check(scene, r)
        if mode == "quasi_static":
            assert r.converged, (i, r.residual)
            if i % 10 == 9:                 # and a function of the posture
                g = np.abs(r.arrays.nodes - update(scene.model, make_data(scene.model), p,
                                                   options=scene.options,
                                                   meshes=False).arrays.nodes).max()
                assert g <= 1e-4, (i, g)


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_fast_punches(arm, mode):
    rate = 100.0
    traj = punch(arm, rate)
    scene = fresh(arm, mode=mode)
    speeds = []
    last = None
    for i, p in enumerate(traj):
        r = scene.update(p, t=i / rate, meshes=(i % 7 == 0))
        check(scene, r)
        if mode == "quasi_static":
            assert r.converged, (i, r.residual)
        w = wrist(r)
        if last is not None:
            speeds.append(float(np.linalg.norm(w - last)) * rate)
        last = w
    assert max(speeds) >= 2.0, max(speeds)          # the wrist really moves that fast


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_jumps_between_random_postures_at_30_hz(arm, mode):
    scene = fresh(arm, mode=mode)
    sk = scene.model.skeleton
    rng = np.random.default_rng(30)
    jumps, last = [], None
    for i in range(max(HARD_N // 3, 20)):
        q = rng.uniform(sk.input_lower, sk.input_upper)
        r = scene.update(dict(zip(scene.joint_names, q.tolist())), t=i / 30.0, meshes=False)
        check(scene, r)
        if mode == "quasi_static":
            assert r.converged, (i, r.residual)
        w = wrist(r)
        if last is not None:
            jumps.append(float(np.linalg.norm(w - last)))
        last = w
    assert np.median(jumps) >= 0.2, np.median(jumps)   # the case is what it says


@pytest.mark.parametrize("mode", ["quasi_static", "dynamic"])
def test_a_clip_looping_back_to_its_start_repeats_itself(arm, mode):
    """The clip's end jumps to its start (time going back in dynamic mode: a reset);
    the second pass gives the first pass's lines."""
    rate = 100.0
    clip = smooth_trajectory(arm, 60, rate, seed=4)
    scene = fresh(arm, mode=mode)
    passes = []
    for _ in range(2):
        out = []
        for i, p in enumerate(clip):
            r = scene.update(p, t=i / rate, meshes=False)
            check(scene, r)
            out.append(r.arrays.nodes)
        passes.append(np.array(out))
    assert np.abs(passes[0] - passes[1]).max() <= 1e-4


def figures(n: int = 5000) -> None:
    """Print the figures doc/posture_function.md quotes (run this file as a script:
    ``python test/test_trajectories.py [N]``): history dependence over a random run
    of N postures against a reset and a jump, and the updates that did not
    converge on N/2 random postures at 30 Hz and on 20 punches at 100 Hz, in both
    modes."""
    arm = Scene.from_file(bundled_scene_path())
    sk = arm.model.skeleton
    s, rng, worst, stuck = fresh(arm), np.random.default_rng(123), 0.0, 0
    for i in range(n):
        p = dict(zip(arm.joint_names, rng.uniform(sk.input_lower, sk.input_upper).tolist()))
        r = s.update(p, meshes=False)
        check(s, r)
        stuck += not r.converged
        if i % 10 == 9:
            f = update(arm.model, make_data(arm.model), p, options=arm.options, meshes=False)
            worst = max(worst, float(np.abs(r.arrays.nodes - f.arrays.nodes).max()))
    print(f"random run of {n} postures: largest node gap against a reset and a jump "
          f"{worst:.2e} m (every 10th posture); {stuck} postures not converged (flagged)")
    for mode in ("quasi_static", "dynamic"):
        s, rng, jumps, last, stuck = fresh(arm, mode=mode), np.random.default_rng(7), [], None, 0
        for i in range(n // 2):
            p = dict(zip(arm.joint_names, rng.uniform(sk.input_lower, sk.input_upper).tolist()))
            r = s.update(p, t=i / 30, meshes=False)
            check(s, r)
            stuck += not r.converged
            w = wrist(r)
            if last is not None:
                jumps.append(float(np.linalg.norm(w - last)))
            last = w
        print(f"{mode}: {n // 2} random postures at 30 Hz (median wrist jump "
              f"{np.median(jumps) * 1e3:.0f} mm): {stuck} not converged (flagged)")
        traj, s, stuck, speed, last = punch(arm, 100.0, n_punches=20), fresh(arm, mode=mode), \
            0, 0.0, None
        for i, p in enumerate(traj):
            r = s.update(p, t=i / 100, meshes=False)
            check(s, r)
            stuck += not r.converged
            w = wrist(r)
            if last is not None:
                speed = max(speed, float(np.linalg.norm(w - last)) * 100)
            last = w
        print(f"{mode}: {len(traj)} frames of punches at 100 Hz (peak wrist {speed:.2f} m/s): "
              f"{stuck} not converged (flagged)")


if __name__ == "__main__":
    import sys
    figures(int(sys.argv[1]) if len(sys.argv) > 1 else 5000)
