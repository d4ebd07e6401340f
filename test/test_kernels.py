"""The compiled kernels do the same arithmetic as the numpy reference (and LAPACK)."""
import numpy as np
import pytest
from scipy.linalg.lapack import dpbsv

from muscle_ros.bench import motion, synthetic_scene_yaml
from muscle_ros import Scene
from muscle_ros.model import action_line as al
from muscle_ros.model import fields as fieldmod
from muscle_ros.model import kernels

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

FIELDS = """fields:
  - {name: cap, shape: capsule, effect: repel, bone: upper, centre: [0.0, 0.0, 0.0],
     rpy: [1.5707963, 0, 0], radius: 0.02, half_length: 1.0, strength: 1.0e+5, influence: 0.002}
  - {name: ball, shape: ellipsoid, effect: repel, bone: fore, centre: [0.03, 0.0, -0.06],
     radii: [0.012, 0.02, 0.015], rpy: [0.2, 0.1, 0.0], strength: 2.0e+4, influence: 0.004}
  - {name: blob, shape: metaball, effect: attract, bone: upper, centre: [0.04, 0.0, 0.15],
     radii: [0.01, 0.01, 0.03], strength: 1.0e+3, influence: 0.02}
  - {name: pull, shape: ellipsoid, effect: attract, bone: upper, centre: [0.05, 0.0, 0.1],
     radii: [0.005, 0.005, 0.02], strength: 1.0e+3, influence: 0.02}
  - {name: soft, shape: metaball, effect: repel, bone: fore, centre: [0.02, 0.0, -0.03],
     radii: [0.01, 0.01, 0.01], strength: 1.0e+3, influence: 0.01}
"""


@pytest.fixture(scope="module")
def scene():
    text = synthetic_scene_yaml(4, nodes=9, with_field=False) + FIELDS
    sc = Scene.from_yaml(text.replace("skeleton:", "solver: {gravity: [0, 0, -9.81]}\nskeleton:"))
    return sc


def postures(sc, n=12):
    return motion(sc, n * 10, seed=3)[::10]


def test_terms_match_the_reference(scene):
    lm = scene.lines
    rng = np.random.default_rng(0)
    fs = lm.fields
    n = lm.n_nodes
    for p in postures(scene):
        scene.joints.set(p)
        bones = scene.skeleton.forward(scene.joints.values)
        pred = al.predicted_positions(lm, bones)
        rot, centre = fieldmod.pose_fields(fs, bones)
        x = pred + rng.normal(scale=0.01, size=pred.shape)
        for inertia in (None, al.Inertia(0.002, x + 0.001, x - 0.0005,
                                         np.tile([0.0, 0.0, 1.0], (n - 1, 1)))):
            ref = al.evaluate(lm, x, pred, (rot, centre), inertia)
            buf = [np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n - 1, 3, 3)),
                   np.zeros((n, 3, 3)), np.zeros((n - 1, 3, 3))]
            if inertia is None:
                h, y, xp, up = 0.0, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n - 1, 3))
            else:
                h, y, xp, up = inertia.h, inertia.y, inertia.x_prev, inertia.u_prev
            e, neg = kernels.terms(x, pred, lm.seg_k, lm.seg_ell, lm.seg_delta, lm.seg_c, lm.mass, lm.anchor,
                                   lm.gravity, h, y, xp, up, rot, centre, fs.radii, fs.shape,
                                   fs.repel, fs.strength, fs.influence, fs.scale, fs.reach,
                                   fs.minor, fs.pair_field, fs.pair_seg, *buf)
            np.testing.assert_allclose(e, ref.energy, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(buf[0], ref.grad, rtol=1e-10, atol=1e-9)
            np.testing.assert_allclose(buf[1], ref.diag, rtol=1e-10, atol=1e-7)
            np.testing.assert_allclose(buf[2], ref.off, rtol=1e-10, atol=1e-7)
            if ref.neg_diag is not None:
                assert neg
                np.testing.assert_allclose(buf[3], ref.neg_diag, rtol=1e-10, atol=1e-7)
                np.testing.assert_allclose(buf[4], ref.neg_off, rtol=1e-10, atol=1e-7)


def test_fields_were_exercised(scene):
    """The comparison above is only worth something if every field shape acted."""
    lm = scene.lines
    seen = set()
    rng = np.random.default_rng(0)
    for p in postures(scene):
        scene.joints.set(p)
        bones = scene.skeleton.forward(scene.joints.values)
        pred = al.predicted_positions(lm, bones)
        rot, centre = fieldmod.pose_fields(lm.fields, bones)
        x = pred + rng.normal(scale=0.01, size=pred.shape)
        e, si, t, g, h, n, _ = fieldmod.field_terms(lm.fields, rot, centre, x)
        if si is not None:
            active = np.abs(g).sum(axis=1) > 0
            seen |= {int(lm.fields.shape[f]) for f in lm.fields.pair_field[
                np.isin(lm.fields.pair_seg, si[active])]}
    assert seen == {fieldmod.ELLIPSOID, fieldmod.METABALL, fieldmod.CAPSULE}


def test_block_tridiagonal_solve_matches_lapack():
    rng = np.random.default_rng(1)
    n = 17
    A = np.zeros((3 * n, 3 * n))
    for i in range(n):
        B = rng.normal(size=(3, 3))
        A[3 * i:3 * i + 3, 3 * i:3 * i + 3] = B @ B.T + 6 * np.eye(3)
        if i < n - 1:
            C = rng.normal(size=(3, 3))
            A[3 * i:3 * i + 3, 3 * i + 3:3 * i + 6] = C
            A[3 * i + 3:3 * i + 6, 3 * i:3 * i + 3] = C.T
    free = np.ones(n, dtype=bool)
    free[[0, 7, 16]] = False                      # fixed nodes: rows and columns removed
    keep = np.repeat(free, 3)
    b = rng.normal(size=3 * n)
    M = A.copy()
    M[~keep, :] = 0
    M[:, ~keep] = 0
    M[~keep, ~keep] = 1.0
    ab = np.zeros((6, 3 * n))
    for j in range(3 * n):
        for i in range(max(0, j - 5), j + 1):
            ab[5 + i - j, j] = M[i, j]
    _, ref, info = dpbsv(ab, np.where(keep, b, 0.0)[:, None])
    assert info == 0
    diag = np.array([A[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(n)])
    off = np.array([A[3 * i:3 * i + 3, 3 * i + 3:3 * i + 6] for i in range(n - 1)])
    out = np.zeros((n, 3))
    assert kernels.block_tridiagonal_solve(diag, off, b.reshape(n, 3), free, 0.0, out)
    np.testing.assert_allclose(out.reshape(-1), ref[:, 0], rtol=1e-10, atol=1e-12)
    # not positive definite -> refused, not garbage
    diag[3] = -np.eye(3)
    assert not kernels.block_tridiagonal_solve(diag, off, b.reshape(n, 3), free, 0.0, out)


def test_minimise_matches_the_reference(scene):
    lm = scene.lines
    st = scene.state
    for p in postures(scene, 6):
        scene.joints.set(p)
        bones = scene.skeleton.forward(scene.joints.values)
        pred = al.predicted_positions(lm, bones)
        pose = fieldmod.pose_fields(lm.fields, bones)
        x0 = np.where(st.dynamic[:, None], st.x + (pred - st.pred), pred)
        a = al.minimise(lm, x0, st.dynamic, pred, pose, 1e-8, 60)
        b = al.minimise(lm, x0, st.dynamic, pred, pose, 1e-8, 60, reference=True)
        assert a[1] == b[1]
        np.testing.assert_allclose(a[0], b[0], atol=1e-12)
        np.testing.assert_allclose(a[2], b[2], rtol=1e-6, atol=1e-12)
        st.x, st.pred = a[0], pred


def test_kinematics_and_behaviours_match_the_reference(scene):
    sk, lm = scene.skeleton, scene.lines
    for p in postures(scene):
        scene.joints.set(p)
        q = sk.joint_values(scene.joints.values)
        T = sk.forward(scene.joints.values)
        np.testing.assert_allclose(T, sk.forward_reference(q), atol=1e-14)
        carried = np.einsum("pij,pj->pi", T[lm.pair_bone, :3, :3], lm.pair_local) \
            + T[lm.pair_bone, :3, 3]
        ref = np.zeros((lm.n_nodes, 3))
        np.add.at(ref, lm.pair_node, carried * lm.pair_weight[:, None])
        np.testing.assert_allclose(al.predicted_positions(lm, T), ref, atol=1e-14)


def test_mesh_volumes_match_the_reference():
    from muscle_ros.model import mesh as meshmod
    sc = Scene.from_yaml(synthetic_scene_yaml(3, nodes=6, with_field=False))
    r = sc.update({"elbow": 1.1})
    verts = np.concatenate([m.vertices for m in r])
    got = sc._volumes(verts)
    ref = meshmod.volumes(sc.mesh_model, verts)
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    assert (got > 0).all()
