"""The action lines are a function of the posture (quasi-static mode): whatever came
before, a posture gives the lines a fresh scene gives at that posture -- after a
long random run, along a sweep forwards or backwards, after a bag loops; and in
dynamic mode a reset or a long gap comes back to that same equilibrium.

"The same" means within 0.1 mm for every node. A muscle a field acts on starts
every solve from the same posture-only guess, so it is bitwise the same; a muscle
no field acts on has one equilibrium, reached from its last one to the solver's
tolerance. The opt-in ``warm_start`` is tested to be history dependent, which
shows that the comparison can see what it is meant to catch.

``MUSCLE_ROS_HARD_N`` (default 150) sets the length of the random runs.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from muscle_ros import Scene
from muscle_ros.model.data import make_data
from muscle_ros.model.update import update
from muscle_ros.scene import bundled_scene_path

HARD_N = int(os.environ.get("MUSCLE_ROS_HARD_N", "150"))
SAME = 1e-4                 # m: the history-dependence target for nodes


@pytest.fixture(scope="module")
def arm():
    return Scene.from_file(bundled_scene_path())


def fresh(scene):
    """A scene sharing ``scene``'s compiled model, in a fresh state."""
    s = Scene.__new__(Scene)
    s.model, s.data, s._options = scene.model, make_data(scene.model), scene.options
    return s


def random_postures(scene, n, seed):
    sk = scene.model.skeleton
    rng = np.random.default_rng(seed)
    q = rng.uniform(sk.input_lower, sk.input_upper, size=(n, len(sk.input_lower)))
    return [dict(zip(scene.joint_names, row.tolist())) for row in q]


def node_gap(scene, a, b):
    """{muscle: largest node distance (m)} between two results."""
    d = np.linalg.norm(a.arrays.nodes - b.arrays.nodes, axis=1)
    lay = scene.model.layout
    return {m: float(d[s:s + n].max()) for m, s, n in zip(lay.muscle_names, lay.adr, lay.num)}


def jump_from_rest(scene, posture, options=None):
    """The result of ``posture`` in a fresh state (a reset followed by the posture)."""
    return update(scene.model, make_data(scene.model), posture,
                  options=options or scene.options, meshes=False)


def test_a_long_random_run_gives_what_a_reset_and_a_jump_give(arm):
    scene = fresh(arm)
    worst = {}
    for i, p in enumerate(random_postures(scene, HARD_N, seed=11)):
        r = scene.update(p, meshes=False)
        if i % 5 == 4:
            for m, g in node_gap(scene, r, jump_from_rest(scene, p)).items():
                worst[m] = max(worst.get(m, 0.0), g)
    assert max(worst.values()) <= SAME, worst


def test_the_warm_start_option_is_history_dependent(arm):
    """Control: the old start (last equilibrium moved by the bones) gives other
    equilibria on the same run -- measured up to 116 mm (brachioradialis) before
    the posture-only start was the default."""
    scene = fresh(arm)
    opt = scene.set_options(warm_start=True)
    worst = 0.0
    for i, p in enumerate(random_postures(scene, 60, seed=11)):
        r = scene.update(p, meshes=False)
        if i % 3 == 2:
            worst = max(worst, max(node_gap(scene, r, jump_from_rest(scene, p, opt)).values()))
    assert worst > 1e-3, worst


@pytest.mark.parametrize("joint", ["shoulder_flexion", "shoulder_abduction", "elbow_flexion"])
def test_forward_and_backward_sweeps_agree(arm, joint):
    """biceps_long over the shoulder sweep was 7 mm apart forward and backward."""
    scene = fresh(arm)
    j = scene.joint_names.index(joint)
    sk = scene.model.skeleton
    angles = np.arange(sk.input_lower[j], sk.input_upper[j], np.radians(1.0))
    forward = [scene.update({joint: float(a)}, meshes=False) for a in angles]
    scene.reset()
    backward = [scene.update({joint: float(a)}, meshes=False) for a in angles[::-1]][::-1]
    gaps = [max(node_gap(scene, f, b).values()) for f, b in zip(forward, backward)]
    assert max(gaps) <= SAME, (max(gaps), np.degrees(angles[int(np.argmax(gaps))]))


def test_replaying_the_same_postures_twice_gives_the_same_lines(arm):
    """A bag played twice on one scene (the second pass starts where the first
    ended, not at rest): the lines of both passes are the same."""
    scene = fresh(arm)
    clip = random_postures(scene, 40, seed=5)
    first = [scene.update(p, meshes=False) for p in clip]
    second = [scene.update(p, meshes=False) for p in clip]
    for a, b in zip(first, second):
        assert max(node_gap(scene, a, b).values()) <= SAME


def test_the_result_does_not_depend_on_the_muscles_compiled_with_it(arm):
    """Each muscle is solved on its own: a scene of one muscle gives that muscle's
    lines as the whole scene does (no shared step length or iteration count)."""
    p = random_postures(arm, 1, seed=2)[0]
    whole = jump_from_rest(arm, p)
    for name in ("biceps_long", "pectoralis_major"):
        alone = Scene.from_file(bundled_scene_path(), muscles=[name])
        r = alone.update(p, meshes=False)
        np.testing.assert_allclose(r[name].nodes, whole[name].nodes, rtol=0, atol=SAME)


def test_dynamic_mode_comes_back_to_the_quasi_static_equilibrium(arm):
    """After moving in dynamic mode, a pause longer than max_gap and time going
    backwards both reset the state to the quasi-static lines of the posture."""
    scene = fresh(arm)
    scene.set_options(mode="dynamic")
    clip = random_postures(scene, 6, seed=8)
    t = 0.0
    for p in clip:                        # fast, far from any equilibrium
        scene.update(p, t=t, meshes=False)
        t += 1 / 30
    target = clip[0]
    quasi = jump_from_rest(arm, target)
    r = scene.update(target, t=t + 10 * scene.options.max_gap, meshes=False)
    assert r.reset and r.steps == 0
    assert max(node_gap(scene, r, quasi).values()) <= SAME
    assert not scene.data.v.any()
    scene.update(clip[1], t=t + 11 * scene.options.max_gap, meshes=False)   # moving again
    r = scene.update(target, t=0.0, meshes=False)                            # a bag loop
    assert r.reset and max(node_gap(scene, r, quasi).values()) <= SAME


def test_each_muscle_takes_the_newton_path_it_takes_alone(arm):
    """kernels.minimise steps all muscles together, but each with its own line
    search, shift and regularisation: every muscle ends bitwise where a solve of
    that muscle alone ends, from the same start, whatever the others do."""
    from muscle_ros.model import kernels
    from muscle_ros.model.fields import pose_fields
    m, lm = arm.model, arm.model.lines
    fs = lm.fields
    p = random_postures(arm, 1, seed=21)[0]
    q, _, _ = m.skeleton.apply_positions(m.skeleton.rest, p)
    bones = m.skeleton.forward(q)
    pred = kernels.carry_nodes(bones, lm.pair_node, lm.pair_bone, lm.pair_weight,
                               lm.pair_local, np.empty((lm.n_nodes, 3)))
    x0 = np.where(lm.dynamic0[:, None], m.rest_nodes, pred)     # far from the solution
    rot, centre = pose_fields(fs, bones)
    n = lm.n_nodes

    def solve(a, b, pairs, adr):
        z = np.zeros((b - a, 3))
        return kernels.minimise(
            np.ascontiguousarray(x0[a:b]), lm.dynamic0[a:b], pred[a:b], lm.seg_k[a:b - 1],
            lm.seg_ell[a:b - 1], lm.seg_delta[a:b - 1], lm.seg_c[a:b - 1], lm.mass[a:b],
            lm.anchor[a:b], lm.gravity, 0.0, z, z, np.zeros((b - a - 1, 3)), rot, centre,
            fs.radii, fs.shape, fs.repel, fs.strength, fs.influence, fs.scale, fs.reach,
            fs.minor, fs.pair_field[pairs], fs.pair_seg[pairs] - a, lm.node_scale[a:b], adr,
            1e-9, 200, m.reg)

    whole, _, res = solve(0, n, np.arange(len(fs.pair_seg)), lm.adr)
    for k in range(len(lm.adr)):
        a, b = lm.adr[k], lm.adr[k] + lm.num[k]
        pairs = np.flatnonzero(lm.node_muscle[fs.pair_seg] == k)
        alone, _, r = solve(a, b, pairs, np.zeros(1, dtype=np.intp))
        np.testing.assert_array_equal(whole[a:b], alone, err_msg=lm.muscle_names[k])
        assert r[0] == res[k]
