"""muscle_ros.ros.markers: what the node draws, without ROS.

The meshes of the core become the markers' triangles, a muscle without a mesh
a tube around its action line, and every colour comes from the core's one
strain colour map (white at rest).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from conftest import TEST_SCENE
from muscle_ros import Scene
from muscle_ros.model.mesh import strain_colors
from muscle_ros.ros import diagnostics as diag
from muscle_ros.ros.marker_codec import decode_triangle_list_points
from muscle_ros.ros.markers import MuscleMarkers, apply_lod, fallback_tube, line_frames

LINE = np.array([[0.0, 0, 0], [0, 0, 0.1], [0.05, 0, 0.2], [0.05, 0.05, 0.3]])


def muscle(name="biceps", **kw):
    """A muscle result as the core returns it (attributes of MuscleResult)."""
    base = dict(name=name, nodes=LINE, elongation=np.ones(3), length=0.3, rest_length=0.3,
                iterations=1, residual=0.0, vertices=None, triangles=None, colors=None,
                frames=None, volume=None, rest_volume=None, length_ratio=1.0)
    base.update(kw)
    return SimpleNamespace(**base)


def markers(strain=False, alpha=1.0):
    scene = Scene.from_yaml(TEST_SCENE)
    return MuscleMarkers(scene.model.spec.muscles, scene.muscle_names, "f",
                         [0.1, 0.2, 0.3, alpha], strain), scene


def test_core_meshes_become_the_marker_geometry():
    mk, _ = markers()
    rng = np.random.default_rng(3)
    verts = rng.normal(size=(10, 3))
    tris = rng.integers(0, 10, size=(7, 3))
    r = muscle(vertices=verts, triangles=tris, length_ratio=0.9)
    pts, cols, idx = mk.geometry(r)
    np.testing.assert_array_equal(pts[idx].reshape(-1, 3), verts[tris].reshape(-1, 3))
    assert cols is None
    mk.strain = True
    mk.color = [0.1, 0.2, 0.3, 0.6]
    _, cols, _ = mk.geometry(r)                   # no colours from the core: its length ratio
    assert cols.shape == (10, 4) and np.ptp(cols, axis=0).max() == 0
    np.testing.assert_allclose(cols[0, :3], strain_colors([0.9], 0.05, 0.3)[0, :3])
    r.colors = rng.uniform(size=(10, 4)).astype(np.float32)
    _, cols, _ = mk.geometry(r)
    expected = r.colors.copy()
    expected[:, 3] = 0.6                           # the colour parameter sets the alpha
    np.testing.assert_allclose(cols, expected)
    assert r.colors[0, 3] != 0.6 or r.colors[1, 3] != 0.6   # the core's array is not written


def test_encoded_markers_are_the_soup_of_the_core_meshes():
    mk, scene = markers(strain=True, alpha=0.5)
    mk.frame_id = "base"
    scene.set_options(strain_colors=True)
    res = scene.update({"elbow_flexion": 1.0})
    blobs = mk.encode(res, 3, 4)
    assert len(blobs) == len(scene.muscle_names)
    for raw, r in zip(blobs, res):
        pts, cols = decode_triangle_list_points(raw)
        np.testing.assert_array_equal(pts, r.vertices[r.triangles].reshape(-1, 3))
        expected = r.colors[r.triangles].reshape(-1, 4)
        np.testing.assert_allclose(cols[:, :3], expected[:, :3], atol=1e-7)
        np.testing.assert_allclose(cols[:, 3], 0.5)


def test_fallback_tube_is_a_closed_tube_around_the_line():
    v, tri, ring_segment = fallback_tube(LINE, 0.01, rings=7, sides=8)
    assert v.shape == (7 * 8 + 2, 3) and tri.min() == 0 and tri.max() == len(v) - 1
    # every edge is shared by two triangles, once each way: closed and consistently oriented
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    assert len({tuple(e) for e in edges.tolist()}) == len(edges)
    assert {tuple(e) for e in edges[:, ::-1].tolist()} == {tuple(e) for e in edges.tolist()}
    # each ring is a circle of 1 cm about a point of the polyline
    rings = v[:-2].reshape(7, 8, 3)
    centre = rings.mean(axis=1)
    np.testing.assert_allclose(np.linalg.norm(rings - centre[:, None], axis=2), 0.01, rtol=1e-9)
    seg_a, seg_b = LINE[:-1], LINE[1:]
    d = seg_b - seg_a
    p = centre[:, None, :]
    u = np.clip(((p - seg_a) * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    assert np.linalg.norm(p - (seg_a + u[..., None] * d), axis=2).min(axis=1).max() < 1e-12
    np.testing.assert_allclose(v[-2:], LINE[[0, -1]])          # the caps' centres
    assert ring_segment.tolist() == sorted(ring_segment.tolist())
    assert ring_segment[0] == 0 and ring_segment[-1] == len(LINE) - 2


def test_line_frames_are_orthonormal_with_z_along_the_line():
    for nodes in (LINE, np.array([[0.0, 0, 0], [0, 0, 1.0], [0, 0, 2.0]]),   # along an axis
                  np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0]])):        # folding back
        f = line_frames(nodes)
        assert np.isfinite(f).all()
        np.testing.assert_allclose(np.einsum("nji,njk->nik", f, f), np.tile(np.eye(3), (len(f), 1, 1)),
                                   atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(f), 1.0)
    f = line_frames(LINE)
    np.testing.assert_allclose(f[0, :, 2], [0, 0, 1], atol=1e-12)


def test_a_muscle_without_a_mesh_is_a_tube_coloured_by_its_segments():
    mk, _ = markers(strain=True, alpha=0.7)
    e = np.array([0.6, 1.0, 1.5])                  # shortened, at rest, lengthened
    r = muscle(elongation=e)
    pts, cols, tri = mk.geometry(r)
    spec_mesh = Scene.from_yaml(TEST_SCENE).model.spec.muscles[0].mesh
    assert len(pts) == spec_mesh.rings * spec_mesh.sides + 2
    assert np.isfinite(pts).all() and len(tri) and cols.shape == (len(pts), 4)
    np.testing.assert_allclose(cols[:, 3], 0.7)
    # one map: the core's, white at rest, blue shortened, red lengthened
    lo, hi = mk.ranges["biceps"]
    palette = strain_colors(e, lo, hi)[:, :3]
    rgb = cols[:, :3]
    for k in range(3):
        assert (np.abs(rgb - palette[k]).max(axis=1) < 1e-6).any()
    assert np.allclose(palette[1], 1.0)                             # white at rest length
    assert palette[0, 2] > palette[0, 0] and palette[2, 0] > palette[2, 2]
    mk.strain = False
    assert mk.geometry(r)[1] is None
    # the core's frames are used when the result has them: frames turned 90 degrees
    # about Z give the same circles (8 sides), each vertex moved on by two places
    f = line_frames(LINE)
    turned = np.stack([f[:, :, 1], -f[:, :, 0], f[:, :, 2]], axis=2)
    a = mk.geometry(muscle())[0][:-2].reshape(-1, 8, 3)
    b = mk.geometry(muscle(frames=turned))[0][:-2].reshape(-1, 8, 3)
    assert np.abs(a - b).max() > 1e-3
    np.testing.assert_allclose(np.roll(a, -2, axis=1), b, atol=1e-4)   # frames interpolate


def test_rest_is_white_for_meshes_and_tubes_alike():
    mk, scene = markers(strain=True)
    scene.set_options(strain_colors=True)
    res = scene.update({})                          # the rest posture
    for r in res:
        mesh_cols = mk.geometry(r)[1]
        tube_cols = mk.geometry(muscle(r.name, nodes=r.nodes, elongation=r.elongation))[1]
        np.testing.assert_allclose(mesh_cols[:, :3], 1.0, atol=1e-6)
        np.testing.assert_allclose(tube_cols[:, :3], 1.0, atol=1e-6)


def test_apply_lod_scales_rings_and_sides_without_changing_the_spec():
    spec = Scene.from_yaml(TEST_SCENE).model.spec
    before = [(m.mesh.rings, m.mesh.sides) for m in spec.muscles]
    half = apply_lod(spec, 0.5)
    assert [(m.mesh.rings, m.mesh.sides) for m in half.muscles] == [(6, 4), (6, 4), (4, 3)]
    assert [(m.mesh.rings, m.mesh.sides) for m in spec.muscles] == before
    tiny = apply_lod(spec, 0.1)
    assert all(m.mesh.rings >= 2 and m.mesh.sides >= 3 for m in tiny.muscles)
    assert apply_lod(spec, 1.0) is spec


@pytest.mark.parametrize("field, bad", [("vertices", np.array([[np.nan, 0.0, 0.0]])),
                                        ("colors", np.array([[0.0, np.inf, 0.0, 1.0]])),
                                        ("nodes", np.array([[0.0, 0.0, np.nan]] * 2)),
                                        ("elongation", np.array([np.nan])),
                                        ("residual", np.nan), ("length", np.inf),
                                        ("volume", np.nan)])
def test_the_one_finiteness_check_sees_every_published_number(field, bad):
    ok = muscle("b", nodes=np.zeros((2, 3)), elongation=np.ones(1),
                vertices=np.zeros((1, 3)), colors=np.ones((1, 4)), volume=1.0, rest_volume=1.0)
    assert diag.result_is_finite([ok])
    setattr(ok, field, bad)
    assert not diag.result_is_finite([ok])


def test_the_message_size_table_in_the_doc_is_what_the_encoder_produces():
    """doc/node.md's sizes, recomputed: bundled arm scene, default parameters."""
    import os
    import re

    from muscle_ros.io.bundled import bundled_scene_path
    from muscle_ros.ros.node import DEFAULT_COLOR, load_scene
    try:
        bundled_scene_path()
    except FileNotFoundError:
        pytest.skip("the bundled arm scene is not there")
    doc = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       "doc", "node.md")
    with open(doc, encoding="utf-8") as fh:
        text = fh.read()
    table = text.split("<!-- sizes: computed from the encoder")[1]
    rows = re.findall(r"^\| ([0-9.]+) \| ([0-9,]+) \| ([0-9,]+) \| ([0-9,]+) \(.*?\) \| "
                      r"([0-9,]+) \(.*?\) \|$", table, re.M)
    assert [r[0] for r in rows] == ["0.25", "0.5", "1.0"]
    for lod, *numbers in rows:
        scene, _ = load_scene(lod=float(lod))
        spec = scene.model.spec
        row = []
        for strain in (False, True):
            scene.set_options(strain_colors=strain)
            res = scene.update({"elbow_flexion": 1.0})
            mk = MuscleMarkers(spec.muscles, scene.muscle_names, spec.frame_id, DEFAULT_COLOR,
                               strain)
            row.append(sum(len(b) for b in mk.encode(res, 1, 2)))
        counts = [sum(len(r.vertices) for r in res), sum(len(r.triangles) for r in res)]
        assert [int(n.replace(",", "")) for n in numbers] == counts + row, lod
