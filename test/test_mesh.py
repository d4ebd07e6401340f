"""Tests of muscle_ros.model.mesh and muscle_ros.io.mesh_files (paper 3.3).

Rest meshes are generated from rest lines built directly from arrays (a line
model namespace, one or two bones) or from Scene.from_yaml; each test states
the posture it deforms to. The volume figures each rule gives are printed
(run with ``-s``). A plain per-vertex Python reference of binding, spline and
deformation checks the vectorised code. No ROS needed.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from muscle_ros.synthetic import mesh_scene_yaml
from muscle_ros.io.mesh_files import load_mesh, save_mesh
from muscle_ros import Scene
from muscle_ros.model import mesh as M
from muscle_ros.model.frames import compile_frames, node_frames
from muscle_ros.model.spec import MeshSpec
from muscle_ros.model.transforms import axis_angle_matrix

IDENTITY = np.eye(4)[None]


# ----------------------------------------------------------------------------
# Building blocks
# ----------------------------------------------------------------------------
def line_model(num, tendon=None, bones=None):
    num = np.asarray(num)
    n = int(num.sum())
    seg_tendon = np.zeros(n - 1, bool) if tendon is None else np.asarray(tendon, bool)
    return SimpleNamespace(muscle_names=[f"m{i}" for i in range(len(num))],
                           adr=np.concatenate([[0], np.cumsum(num)[:-1]]), num=num,
                           pair_node=np.arange(n),
                           pair_bone=np.zeros(n, int) if bones is None else np.asarray(bones),
                           pair_weight=np.ones(n), seg_tendon=seg_tendon)


def straight(n, length=0.2):
    x = np.zeros((n, 3))
    x[:, 2] = np.linspace(0.0, length, n)
    return x


def hinge(angle, pivot):
    """Bone 0 fixed, bone 1 turned by ``angle`` about +y through ``pivot``."""
    bones = np.tile(np.eye(4), (2, 1, 1))
    R = axis_angle_matrix(np.array([0.0, 1.0, 0.0]), angle)
    bones[1, :3, :3] = R
    bones[1, :3, 3] = pivot - R @ pivot
    return bones


class Muscle:
    """One straight muscle along +z: rest line, frames and compiled mesh."""

    def __init__(self, n=7, tendon=None, spec=None, spline="area", hinge_at=None,
                 length=0.2):
        """hinge_at: nodes after this one ride on a second bone (see :func:`hinge`)."""
        self.x = straight(n, length)
        bones = None if hinge_at is None else (np.arange(n) > hinge_at).astype(int)
        self.lm = line_model([n], tendon, bones)
        self.hinge_at = hinge_at
        self.bones = IDENTITY if hinge_at is None else hinge(0.0, self.x[hinge_at])
        self.fm = compile_frames(self.lm, self.x, self.bones)
        self.spec = spec or MeshSpec("cylinder", belly_radius=0.02, tendon_radius=0.005,
                                     rings=60, sides=32)
        self.mm = M.compile_meshes(self.lm, self.x, self.fm.rest_frames, [self.spec], spline)

    def shortened(self, e):
        """Nodes and frames of the straight line with segment elongations ``e``."""
        e = np.asarray(e, dtype=float)
        seg = np.diff(self.x[:, 2]) * e
        y = np.zeros_like(self.x)
        y[1:, 2] = np.cumsum(seg)
        return y, node_frames(self.fm, y, self.bones)

    def folded(self, angle):
        """Nodes, bones and frames with the hinge turned by ``angle``."""
        k = self.hinge_at
        bones = hinge(angle, self.x[k])
        y = self.x.copy()
        y[k + 1:] = self.x[k + 1:] @ bones[1, :3, :3].T + bones[1, :3, 3]
        return y, bones, node_frames(self.fm, y, bones)

    def volume_change(self, y, f, e, rule):
        v = M.deform_meshes(self.mm, y, f, e, rule)
        return float(M.volumes(self.mm, v)[0] / self.mm.rest_volume[0] - 1.0), v


def tm(vertices, triangles):
    return trimesh.Trimesh(vertices, triangles, process=False)


# ----------------------------------------------------------------------------
# Rest meshes
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("profile", ["fusiform", "cylinder"])
def test_rest_mesh_closed_watertight_outward(profile):
    x = np.array([[0, 0, 0], [0.05, 0, 0.05], [0.1, 0.02, 0.12], [0.12, 0.03, 0.2],
                  [0.1, 0.05, 0.28]])
    lm = line_model([5], tendon=[True, False, False, True])
    fm = compile_frames(lm, x, IDENTITY)
    spec = MeshSpec(profile, belly_radius=0.02, tendon_radius=0.004, rings=30, sides=20)
    v, t = M.tube_mesh(x, fm.rest_frames, lm.seg_tendon, profile, 0.02, 0.004, 30, 20)
    assert v.shape == (30 * 20 + 2, 3) and t.shape == (2 * 20 * 29 + 2 * 20, 3)
    assert M.is_closed(t)
    ref = tm(v, t)
    assert ref.is_watertight and ref.is_winding_consistent and ref.is_volume
    vol = M.signed_volume(v, t)[0]
    assert vol > 0
    assert vol == pytest.approx(ref.volume, rel=1e-12)
    # every edge shared by exactly two triangles, once in each direction
    e = np.sort(t[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, count = np.unique(e, axis=0, return_counts=True)
    assert np.all(count == 2)
    mm = M.compile_meshes(lm, x, fm.rest_frames, [spec])
    assert mm.closed[0] and mm.rest_volume[0] == pytest.approx(vol, rel=1e-12)


def test_cylinder_volume_is_the_prism_volume():
    m = Muscle(n=5, spec=MeshSpec("cylinder", belly_radius=0.02, rings=10, sides=12))
    polygon = 0.5 * 12 * 0.02 ** 2 * math.sin(2 * math.pi / 12)
    assert m.mm.rest_volume[0] == pytest.approx(polygon * 0.2, rel=1e-12)


def test_radius_profiles():
    node_s = np.array([0.0, 0.02, 0.1, 0.18, 0.2])
    tendon = np.array([True, False, False, True])
    s = np.linspace(0, 0.2, 2001)
    r = M.radius_profile(s, node_s, tendon, "fusiform", 0.02, 0.004)
    np.testing.assert_allclose(r[(s <= 0.02) | (s >= 0.18)], 0.004)
    assert r.max() == pytest.approx(0.02, rel=1e-6)
    assert s[np.argmax(r)] == pytest.approx(0.1, abs=1e-4)
    assert np.abs(np.diff(r, 2)).max() < 1e-5            # smooth (C1, no kinks)
    r = M.radius_profile(s, node_s, tendon, "cylinder", 0.02, 0.004)
    assert set(np.unique(r)) == {0.004, 0.02}
    np.testing.assert_allclose(M.radius_profile(s, node_s, np.ones(4, bool), "fusiform",
                                                0.02, 0.004), 0.004)
    with pytest.raises(ValueError, match="profile"):
        M.radius_profile(s, node_s, tendon, "conical")


# ----------------------------------------------------------------------------
# Mesh files
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("ext", [".stl", ".obj", ".ply"])
def test_load_mesh_merges_and_orients(tmp_path, ext):
    m = Muscle(n=4, spec=MeshSpec("fusiform", rings=12, sides=10))
    v, t = m.mm.rest_vertices, m.mm.triangles
    path = tmp_path / f"m{ext}"
    save_mesh(path, v, t[:, ::-1])                     # stored inside-out
    lv, lt = load_mesh(path)
    assert lv.dtype == np.float64 and lt.dtype == np.int64
    assert len(lv) == len(v)                           # duplicates merged (STL: 3 per face)
    assert M.is_closed(lt)
    assert M.signed_volume(lv, lt)[0] == pytest.approx(m.mm.rest_volume[0], rel=1e-6)
    # bound from the file, it reproduces itself at rest
    mm = M.compile_meshes(m.lm, m.x, m.fm.rest_frames,
                          [MeshSpec(None, file=str(path), vertices=lv, triangles=lt)])
    f = node_frames(m.fm, m.x, m.bones)
    out = M.deform_meshes(mm, m.x, f, np.ones(3))
    np.testing.assert_allclose(out, mm.rest_vertices, atol=1e-12)


def test_load_open_mesh_and_errors(tmp_path):
    m = Muscle(n=3, spec=MeshSpec("cylinder", rings=4, sides=6))
    path = tmp_path / "open.obj"
    save_mesh(path, m.mm.rest_vertices, m.mm.triangles[:-3])
    v, t = load_mesh(path)
    assert not M.is_closed(t)
    with pytest.raises(ValueError, match="not closed"):
        load_mesh(path, require_closed=True)
    with pytest.raises(ValueError, match="expected an .obj"):
        load_mesh(tmp_path / "m.dae")
    bad = tmp_path / "bad.stl"
    bad.write_text("not a mesh")
    with pytest.raises(ValueError):
        load_mesh(bad)
    # an open mesh compiles, is flagged, and the exact rule leaves it alone
    mm = M.compile_meshes(m.lm, m.x, m.fm.rest_frames, [(v, t)])
    assert not mm.closed[0]
    y, f = m.shortened([0.7, 0.7])
    np.testing.assert_allclose(M.deform_meshes(mm, y, f, [0.7, 0.7], "exact"),
                               M.deform_meshes(mm, y, f, [0.7, 0.7], "volume"), atol=1e-15)


def test_scene_with_mesh_file(tmp_path):
    """A scene file's ``mesh: {file: ...}`` reaches compile_meshes through MeshSpec."""
    m = Muscle(n=3, spec=MeshSpec("fusiform", rings=8, sides=8))
    save_mesh(tmp_path / "m.ply", m.mm.rest_vertices, m.mm.triangles)
    scene = Scene.from_yaml("""
skeleton: {bones: [a]}
muscles:
  - name: m
    nodes:
      - {position: [0, 0, 0.0], bone: a}
      - {position: [0, 0, 0.1], bone: a}
      - {position: [0, 0, 0.2], bone: a}
    mesh: {file: m.ply}
""", base_dir=str(tmp_path))
    fm = compile_frames(scene.model.lines, scene.model.rest_nodes, scene.model.rest_bones)
    mm = M.compile_meshes(scene.model.lines, scene.model.rest_nodes, fm.rest_frames,
                          [s.mesh for s in scene.spec.muscles])
    assert mm.closed[0] and mm.n_vertices == m.mm.n_vertices


# ----------------------------------------------------------------------------
# Binding and deformation
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("rule", M.RULES)
@pytest.mark.parametrize("spline", M.SPLINES)
def test_rest_posture_reproduces_rest_mesh(rule, spline):
    scene, fm, mm = scene_and_meshes(3, spline=spline)
    f = node_frames(fm, scene.model.rest_nodes, scene.model.rest_bones)
    out = M.deform_meshes(mm, scene.model.rest_nodes, f, np.ones(len(scene.model.rest_nodes) - 1), rule)
    np.testing.assert_allclose(out, mm.rest_vertices, rtol=0, atol=1e-12)


def test_binding_weights_and_planes():
    """Every vertex lies between its two planes (or beyond an end plane with weight
    0 or 1), on a bent rest line whose planes intersect inside the mesh."""
    x = np.array([[0, 0, 0], [0, 0, 0.05], [0.03, 0, 0.08], [0.08, 0, 0.08], [0.12, 0, 0.1]])
    lm = line_model([5])
    fm = compile_frames(lm, x, IDENTITY)
    v, t = M.tube_mesh(x, fm.rest_frames, lm.seg_tendon, "cylinder", 0.03, 0.03, 40, 24)
    seg, w, loc = M.bind_vertices(v, x, fm.rest_frames)
    assert np.all((w >= 0) & (w <= 1))
    z = fm.rest_frames[:, :, 2]
    da = np.einsum("vk,vk->v", v - x[seg], z[seg])
    db = np.einsum("vk,vk->v", v - x[seg + 1], z[seg + 1])
    inside = (da >= -1e-15) & (db <= 1e-15)
    before = (seg == 0) & (w == 0) & (da < 0)
    after = (seg == 3) & (w == 1) & (db > 0)
    assert np.all(inside | before | after)
    np.testing.assert_allclose(loc[:, 0, 2], da, atol=1e-15)
    np.testing.assert_allclose(loc[:, 1, 2], db, atol=1e-15)


def test_rigid_motion_moves_mesh_rigidly():
    scene, fm, mm = scene_and_meshes(2)
    scene.update({"elbow": 1.3})
    bones = scene.model.skeleton.forward(scene.data.q)
    x = scene.data.x.copy()
    e = np.linalg.norm(np.diff(x, axis=0), axis=1) / scene.model.rest_segment_length
    G = axis_angle_matrix(np.array([0.0, 0.6, 0.8]), 2.4)
    t = np.array([1.0, -2.0, 0.5])
    g_bones = bones.copy()
    g_bones[:, :3, :3] = G @ bones[:, :3, :3]
    g_bones[:, :3, 3] = bones[:, :3, 3] @ G.T + t
    for rule in M.RULES:
        v = M.deform_meshes(mm, x, node_frames(fm, x, bones), e, rule)
        gx = x @ G.T + t
        gv = M.deform_meshes(mm, gx, node_frames(fm, gx, g_bones), e, rule)
        np.testing.assert_allclose(gv, v @ G.T + t, atol=1e-12)
        np.testing.assert_allclose(M.volumes(mm, gv), M.volumes(mm, v), rtol=1e-10)


def test_straight_muscle_shortened_30_percent():
    """Uniform 30 % shortening of a straight cylinder, and 30 % of a fusiform muscle
    whose tendons keep their length (the belly takes it all)."""
    rows = []
    cyl = Muscle(n=7)
    y, f = cyl.shortened(np.full(6, 0.7))
    out = {rule: cyl.volume_change(y, f, np.full(6, 0.7), rule)[0] for rule in M.RULES}
    rows.append(("cylinder, uniform e = 0.7", out))
    assert out["paper"] == pytest.approx(0.7 ** 2 - 1, abs=1e-9)      # -51 %: volume ~ e^2
    assert abs(out["volume"]) < 1e-9
    assert abs(out["exact"]) < 1e-9
    fus = Muscle(n=8, tendon=[1, 0, 0, 0, 0, 0, 1],
                 spec=MeshSpec("fusiform", belly_radius=0.02, tendon_radius=0.004, rings=80,
                               sides=32))
    L0 = np.diff(fus.x[:, 2])
    belly_e = (0.7 * L0.sum() - L0[[0, -1]].sum()) / L0[1:-1].sum()
    e = np.array([1.0] + [belly_e] * 5 + [1.0])
    y, f = fus.shortened(e)
    assert y[-1, 2] == pytest.approx(0.7 * 0.2)
    out = {rule: fus.volume_change(y, f, e, rule)[0] for rule in M.RULES}
    rows.append((f"fusiform + tendons, belly e = {belly_e:.3f}", out))
    print("\nvolume change at 30 % shortening (paper bound: 6 %):")
    for name, o in rows:
        print(f"  {name:34s} " + "  ".join(f"{r} {100 * o[r]:+8.3f} %" for r in M.RULES))
    assert out["paper"] < -0.3                      # the text's sqrt(e) thins the muscle
    assert abs(out["volume"]) < 0.06
    assert abs(out["exact"]) < 1e-3


def test_bend_90_degrees():
    """A straight rest cylinder bent 90 deg at its middle node (a hinge), lengths kept."""
    m = Muscle(n=9, hinge_at=4, spec=MeshSpec("cylinder", belly_radius=0.015, rings=97,
                                              sides=32))
    y, _, f = m.folded(math.pi / 2)
    e = np.ones(8)
    out = {rule: m.volume_change(y, f, e, rule)[0] for rule in M.RULES}
    print("\nvolume change at a 90 deg bend (two-plane binding alone, e = 1): "
          + "  ".join(f"{r} {100 * o:+.3f} %" for r, o in out.items()))
    assert out["volume"] == pytest.approx(out["paper"], abs=1e-12)   # e = 1: no scaling
    # the linear blend of the two frames lost 1.2 % here; blending the radial part at its
    # rest length loses a few hundredths of a per cent
    assert -0.001 < out["volume"] < 0.0
    assert abs(out["exact"]) < 1e-3


def test_tendon_vertices_are_not_scaled():
    m = Muscle(n=6, tendon=[1, 0, 0, 0, 1],
               spec=MeshSpec("fusiform", belly_radius=0.02, tendon_radius=0.004, rings=50,
                             sides=16))
    e = np.array([1.3, 0.6, 0.7, 0.65, 0.8])          # even a stretched tendon is not scaled
    y, f = m.shortened(e)
    tend = m.mm.vert_tendon
    assert tend.any() and (~tend).any()
    rest_r = np.linalg.norm(m.mm.rest_vertices[:, :2], axis=1)
    for rule in M.RULES:
        v = M.deform_meshes(m.mm, y, f, e, rule)
        r = np.linalg.norm(v[:, :2], axis=1)
        np.testing.assert_allclose(r[tend], rest_r[tend], atol=1e-15)
        belly = ~tend & (rest_r > 1e-9)
        assert np.all(np.abs(r[belly] / rest_r[belly] - 1) > 1e-3)


def test_strain_colors():
    m = Muscle(n=4)
    e = np.array([0.7, 1.0, 1.3])
    ve = M.vertex_elongation(m.mm, e)
    c = M.strain_colors(ve, shortening=0.3)
    assert c.shape == (m.mm.n_vertices, 4) and c.dtype == np.float32
    assert c.min() >= 0 and c.max() <= 1 and np.all(c[:, 3] == 1)
    first = m.mm.vert_s < 0.02                 # shortened end: blue
    last = m.mm.vert_s > 0.18                  # lengthened end: red
    blue = first & (ve <= 0.7 + 1e-9)
    assert blue.sum() > 10
    np.testing.assert_allclose(c[blue], np.tile([0, 0, 1, 1], (blue.sum(), 1)), atol=1e-6)
    assert np.all(c[last, 0] == 1) and np.all(c[last, 2] < 0.5)
    np.testing.assert_allclose(M.strain_colors(np.ones(3)), np.ones((3, 4)))
    # per-vertex ranges; halfway to blue, halfway to red; non-finite -> rest colour
    c = M.strain_colors(np.array([0.9, 1.25, np.nan]), np.array([0.2, 0.2, 0.2]),
                        np.array([0.5, 0.5, 0.5]))
    np.testing.assert_allclose(c, [[0.5, 0.5, 1, 1], [1, 0.5, 0.5, 1], [1, 1, 1, 1]], atol=1e-6)


# ----------------------------------------------------------------------------
# Hard cases
# ----------------------------------------------------------------------------
def check_mesh(mm, v):
    assert np.isfinite(v).all()
    assert M.is_closed(mm.triangles)
    assert tm(v, mm.triangles).is_watertight
    assert np.isfinite(M.volumes(mm, v)).all()


@pytest.mark.parametrize("rule", M.RULES)
def test_hard_cases_stay_finite_and_watertight(rule):
    m = Muscle(n=5, hinge_at=2, spec=MeshSpec("fusiform", rings=40, sides=16))
    n_seg = 4
    # 180-degree fold at node 2
    y, bones, _ = m.folded(math.pi)
    y[3:, 0] = 0.0
    f = node_frames(m.fm, y, bones)
    check_mesh(m.mm, M.deform_meshes(m.mm, y, f, np.ones(n_seg), rule))
    # coincident nodes (a zero-length segment: elongation 0)
    y = m.x.copy()
    y[2] = y[1]
    e = np.linalg.norm(np.diff(y, axis=0), axis=1) / np.diff(m.x[:, 2])
    f = node_frames(m.fm, y, m.bones)
    check_mesh(m.mm, M.deform_meshes(m.mm, y, f, e, rule))
    # every node on one point
    y = np.zeros_like(m.x)
    f = node_frames(m.fm, y, m.bones)
    check_mesh(m.mm, M.deform_meshes(m.mm, y, f, np.zeros(n_seg), rule))
    # large shortening, and non-finite elongations
    for e in (np.full(n_seg, 0.2), np.array([np.nan, np.inf, -1.0, 0.5])):
        y, f = m.shortened(np.clip(np.nan_to_num(e, nan=1.0, posinf=1.0), 0.05, None))
        v = M.deform_meshes(m.mm, y, f, e, rule)
        check_mesh(m.mm, v)
        if rule == "exact":
            vol = M.volumes(m.mm, v)
            assert vol[0] == pytest.approx(m.mm.rest_volume[0], rel=1e-9)


# ----------------------------------------------------------------------------
# A scene of 10 muscles, >= 20,000 vertices
# ----------------------------------------------------------------------------
def scene_text(n_muscles, rings=24, sides=16):
    return mesh_scene_yaml(n_muscles, rings, sides, profiles=("fusiform", "cylinder"))


def scene_and_meshes(n_muscles, rings=24, sides=16, spline="area"):
    """A two-bone elbow scene of ``n_muscles`` 8-node muscles around the arm (tendons at
    both ends, fusiform and cylinder alternating), its frames and meshes."""
    scene = Scene.from_yaml(scene_text(n_muscles, rings, sides))
    fm = compile_frames(scene.model.lines, scene.model.rest_nodes, scene.model.rest_bones)
    mm = M.compile_meshes(scene.model.lines, scene.model.rest_nodes, fm.rest_frames,
                          [s.mesh for s in scene.spec.muscles], spline)
    return scene, fm, mm


def test_ten_muscles_twenty_thousand_vertices():
    scene, fm, mm = scene_and_meshes(10, rings=64, sides=32)
    assert mm.n_vertices >= 20000
    assert len(mm.vert_adr) == 10 and mm.closed.all()
    for q in (0.0, 0.8, 1.6):
        scene.update({"elbow": q})
        bones = scene.model.skeleton.forward(scene.data.q)
        x = scene.data.x
        e = np.linalg.norm(np.diff(x, axis=0), axis=1) / scene.model.rest_segment_length
        f = node_frames(fm, x, bones)
        for rule in M.RULES:
            v = M.deform_meshes(mm, x, f, e, rule)
            assert v.shape == (mm.n_vertices, 3) and np.isfinite(v).all()
            vol = M.volumes(mm, v)
            assert np.all(vol > 0)
            if rule == "exact":
                np.testing.assert_allclose(vol, mm.rest_volume, rtol=1e-9)
        for m in range(10):               # per-muscle views index their own vertices
            t = mm.muscle_triangles(m)
            assert t.min() == 0 and t.max() == mm.vert_num[m] - 1
            assert M.is_closed(t)


# ----------------------------------------------------------------------------
# Vectorised vs a plain per-vertex Python reference
# ----------------------------------------------------------------------------
def ref_bind(p, x, F):
    """One vertex: (segment, weight, local a, local b), by loops."""
    n = len(x)
    d = [float(F[j][:, 2] @ (p - x[j])) for j in range(n)]
    best = (math.inf, None, None)
    for j in range(n - 1):
        seg = x[j + 1] - x[j]
        t = min(max(float((p - x[j]) @ seg / (seg @ seg)), 0.0), 1.0)
        dist = float(np.linalg.norm(p - x[j] - t * seg))
        if d[j] >= 0 >= d[j + 1] and dist < best[0]:
            w = d[j] / (d[j] - d[j + 1]) if d[j] - d[j + 1] > 0 else 0.5
            best = (dist, j, w)
        if j == 0 and d[0] < 0 and dist < best[0]:
            best = (dist, 0, 0.0)
        if j == n - 2 and d[-1] > 0 and dist < best[0]:
            best = (dist, n - 2, 1.0)
    _, j, w = best
    return j, w, F[j].T @ (p - x[j]), F[j + 1].T @ (p - x[j + 1])


def ref_vertex_e(s, x, e, kind):
    L = np.linalg.norm(np.diff(x, axis=0), axis=1)
    node_s = np.concatenate([[0.0], np.cumsum(L)])
    e = np.clip(np.where(np.isfinite(e), e, 1.0), M.E_MIN, M.E_MAX)
    if kind == "midpoint":
        mid = 0.5 * (node_s[:-1] + node_s[1:])
        if len(mid) == 1:
            return float(e[0])
        return float(np.clip(CubicSpline(mid, e)(min(max(s, mid[0]), mid[-1])),
                             M.E_MIN, M.E_MAX))
    g = np.concatenate([[0.0], np.cumsum(L / e)])
    val = float(CubicSpline(node_s, g).derivative()(s))
    return 1.0 / min(max(val, 1.0 / M.E_MAX), 1.0 / M.E_MIN)


def ref_deform(mm_inputs, x_post, f_post, e, rule, kind):
    """Per-vertex loops: bind at rest, interpolate (the radial part at its rest length),
    scale; exact rule by secant on a loop-computed volume."""
    rest_x, rest_f, meshes, adr, num, tendon = mm_inputs
    out = []
    for (v, t), a, n in zip(meshes, adr, num):
        xr, fr = rest_x[a:a + n], rest_f[a:a + n]
        xp, fp = x_post[a:a + n], f_post[a:a + n]
        em = e[a:a + n - 1]
        parts = []
        for p in v:
            j, w, la, lb = ref_bind(p, xr, fr)
            seg_len = np.linalg.norm(np.diff(xr, axis=0), axis=1)
            s = float(seg_len[:j].sum() + w * seg_len[j])
            # the elongation is read at the arc length quantised to PARAM_STEP
            s = min(max(round(s / M.PARAM_STEP) * M.PARAM_STEP, 0.0), float(seg_len.sum()))
            ev = ref_vertex_e(s, xr, em, kind)
            k = 1.0 if tendon[a + j] else (math.sqrt(ev) if rule == "paper"
                                            else 1.0 / math.sqrt(ev))
            ax = (1 - w) * (xp[j] + fp[j][:, 2] * la[2]) + w * (xp[j + 1] + fp[j + 1][:, 2] * lb[2])
            rad = (1 - w) * (fp[j][:, :2] @ la[:2]) + w * (fp[j + 1][:, :2] @ lb[:2])
            # the blended radial part keeps its rest length (the blend with the rest frames)
            rest_len = np.linalg.norm((1 - w) * (fr[j][:, :2] @ la[:2])
                                      + w * (fr[j + 1][:, :2] @ lb[:2]))
            if np.linalg.norm(rad) > 1e-9 * rest_len:
                rad = rad * (rest_len / np.linalg.norm(rad))
            rad = k * rad
            parts.append((ax, rad, bool(tendon[a + j])))

        def build(lam):
            return np.array([ax + (1.0 if tend else lam) * rad for ax, rad, tend in parts])

        def volume(pts):
            total = 0.0
            for i0, i1, i2 in t:
                total += pts[i0] @ np.cross(pts[i1], pts[i2]) / 6.0
            return total

        if rule == "exact":
            target = volume(v)
            l0, l1 = 1.0, 1.05
            f0, f1 = volume(build(l0)) - target, volume(build(l1)) - target
            for _ in range(30):
                if f1 == f0:
                    break
                l0, l1, f0 = l1, l1 - f1 * (l1 - l0) / (f1 - f0), f1
                f1 = volume(build(l1)) - target
                if abs(f1) < 1e-18:
                    break
            pts = build(l1)
        else:
            pts = build(1.0)
        out.append(pts)
    return np.concatenate(out)


@pytest.mark.parametrize("kind", M.SPLINES)
@pytest.mark.parametrize("rule", M.RULES)
def test_vectorised_matches_per_vertex_reference(rule, kind):
    rng = np.random.default_rng(20240917)
    num = [4, 6, 2]
    tendon = np.array([1, 0, 0, 0,  0, 0, 0, 0, 1, 0,  0], bool)
    xs = []
    for n in num:
        t = np.linspace(0, 1, n)[:, None]
        xs.append(rng.normal(size=3) * 0.05 + t * [0.02, 0.01, 0.2]
                  + np.sin(2 * t) * rng.normal(size=3) * 0.02)
    x = np.concatenate(xs)
    lm = line_model(num, tendon=tendon, bones=rng.integers(0, 2, sum(num)))
    bones = np.tile(np.eye(4), (2, 1, 1))
    bones[1, :3, :3] = axis_angle_matrix(np.array([0.0, 0.6, 0.8]), 0.4)
    fm = compile_frames(lm, x, bones)
    meshes = []
    for m, (a, n) in enumerate(zip(lm.adr, lm.num)):
        v, t = M.tube_mesh(x[a:a + n], fm.rest_frames[a:a + n], tendon[a:a + n - 1],
                           "fusiform", 0.012, 0.003, 7, 6)
        v = v + rng.normal(size=v.shape) * 0.0015       # a bumpy but closed mesh
        meshes.append((v, t))
    mm = M.compile_meshes(lm, x, fm.rest_frames, meshes, kind)
    # a posture: bones moved, nodes displaced, uneven elongations
    moved = bones.copy()
    moved[1, :3, :3] = axis_angle_matrix(np.array([1.0, 0, 0]), 0.9) @ bones[1, :3, :3]
    y = x + rng.normal(size=x.shape) * 0.01
    e = rng.uniform(0.6, 1.3, len(x) - 1)
    f = node_frames(fm, y, moved)
    got = M.deform_meshes(mm, y, f, e, rule)
    want = ref_deform((x, fm.rest_frames, meshes, lm.adr, lm.num, tendon), y, f, e, rule, kind)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 if rule != "exact" else 1e-10)
    # binding of the first muscle, vertex by vertex
    a, n = lm.adr[0], lm.num[0]
    for i, p in enumerate(meshes[0][0]):
        j, w, la, lb = ref_bind(p, x[a:a + n], fm.rest_frames[a:a + n])
        assert mm.bind_node[i, 0] == a + j
        assert mm.bind_weight[i] == pytest.approx(w, abs=1e-14)
        np.testing.assert_allclose(mm.bind_local[i], [la, lb], atol=1e-15)


# ----------------------------------------------------------------------------
# Property: never non-finite, whatever the posture
# ----------------------------------------------------------------------------
_PROP = Muscle(n=6, hinge_at=2, tendon=[1, 0, 0, 0, 1],
               spec=MeshSpec("fusiform", belly_radius=0.02, tendon_radius=0.004, rings=12,
                             sides=8))

finite = st.floats(-0.3, 0.3, allow_nan=False, width=64)


@settings(max_examples=60, deadline=None)
@given(moves=st.lists(st.tuples(finite, finite, finite), min_size=6, max_size=6),
       snap=st.lists(st.integers(0, 5), max_size=3),
       angle=st.floats(-4.0, 4.0), e=st.lists(st.floats(0.0, 30.0), min_size=5, max_size=5))
def test_frames_and_meshes_never_non_finite(moves, snap, angle, e):
    """Random node positions (some snapped onto their neighbour or onto a fold), a
    random hinge angle and arbitrary elongations: frames stay orthonormal and every
    rule gives finite vertices and volumes."""
    m = _PROP
    y, bones, _ = m.folded(angle)
    y = y + np.array(moves)
    for i in snap:                           # coincident nodes
        y[i] = y[max(i - 1, 0)]
    f = node_frames(m.fm, y, bones)
    assert np.isfinite(f).all()
    np.testing.assert_allclose(np.einsum("nki,nkj->nij", f, f),
                               np.broadcast_to(np.eye(3), f.shape), atol=1e-9)
    for rule in M.RULES:
        v = M.deform_meshes(m.mm, y, f, np.array(e), rule)
        assert np.isfinite(v).all()
        assert np.isfinite(M.volumes(m.mm, v)).all()


def test_quantised_parameters_move_vertices_by_under_a_micrometre(monkeypatch):
    """Vertex arc lengths are quantised to PARAM_STEP to share their elongation
    (fewer parameters for the spline): on the bundled scene, over random postures, the
    vertices stay within 1 um and the belly elongations within 2e-3 of the ones read at
    each vertex's exact arc length, with well under half the parameters."""
    from pathlib import Path
    from muscle_ros.bench.volumes import random_postures
    arm = Path(__file__).resolve().parents[1] / "config" / "arm.yaml"
    quantised = Scene.from_file(arm)
    monkeypatch.setattr(M, "PARAM_STEP", 1e-12)
    exact = Scene.from_file(arm)
    mq, me = quantised.model.meshes, exact.model.meshes
    assert len(mq.param_s) < 0.5 * len(me.param_s)
    belly = ~mq.vert_tendon
    for q in random_postures(quantised, 40, seed=11):
        pos = dict(zip(quantised.joint_names, q))
        a, b = quantised.update(pos).arrays, exact.update(pos).arrays
        assert np.abs(a.vertices - b.vertices).max() < 1e-6
        de = M.vertex_elongation(mq, a.elongation) - M.vertex_elongation(me, b.elongation)
        assert np.abs(de[belly]).max() < 2e-3
