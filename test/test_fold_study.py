"""The fold study (muscle_ros/bench/fold_study.py) runs, its numpy copy of the binding is
the update's own (it checks that on every posture), and on the first random postures
the flattened, elongation-scaled variant inverts biceps_long no more often than the
two-plane binding while the others stay uninverted, and the shipped scene (biceps_long
bound as rings) inverts none; its two prototype bindings (a
sliding tendon, rings at the nodes) give the rest mesh at rest (doc/arm_scene.md, "The
biceps_long fold", has the 200-posture figures)."""
import numpy as np

from muscle_ros.bench.fold_study import _facing, _node_rings, _sliding, main, study
from muscle_ros.io.bundled import bundled_scene_path
from muscle_ros.io.scene_file import load_scene_file
from muscle_ros.model import mesh as M
from muscle_ros.model.scene import Scene


def test_the_study_counts_inversions_per_variant():
    r = study(postures=12, thin=(0.002,))
    v = r["variants"]
    j = r["muscles"].index("biceps_long")
    planes, combined = v["planes"]["inverted"], v["flatten + axial + guard"]["inverted"]
    assert 0 < planes[j] <= 12
    assert combined[j] <= planes[j]
    assert v["shipped"]["inverted"] == [0] * len(r["muscles"])     # biceps_long as rings
    for name in ("shipped", "planes", "flatten", "flatten + axial + guard"):
        others = [n for i, n in enumerate(v[name]["inverted"]) if i != j]
        assert others == [0] * len(others), name
        for lo, hi in v[name]["volume_range"]:
            assert 0.9 <= lo <= hi <= 1.1
    assert 0 <= v["thin tendon 2 mm"]["biceps_long_inverted"] <= 12
    for name in ("sliding tendon", "node rings C=0.5", "node rings C=0.3"):
        assert 0 <= v[name]["biceps_long_inverted"] <= 12, name


def test_the_two_prototype_bindings_give_the_rest_mesh_at_rest():
    """At the rest line the sliding tendon puts every vertex back on the shipped rest
    mesh, and the node-ring mesh is closed, outward (positive volume) and uninverted;
    a shortened belly bulges under the sliding tendon (its radial parts grow)."""
    spec = load_scene_file(bundled_scene_path())
    scene = Scene(spec)
    mm, lines = scene.model.meshes, scene.model.lines
    j = scene.muscle_names.index("biceps_long")
    a0, n = int(lines.adr[j]), int(lines.num[j])
    tendon = np.asarray(lines.seg_tendon[a0:a0 + n - 1], bool)
    rest = scene.update({}).arrays
    x0, F0 = rest.nodes[a0:a0 + n], rest.frames[a0:a0 + n]
    v, rad = _sliding(mm, tendon, j, x0, F0)(x0, F0)
    np.testing.assert_allclose(v, mm.rest_vertices[mm.vertex_slice(j)], rtol=0, atol=1e-12)
    # the belly shortened by 20 mm: the distal end pulled along the last segment
    x1 = x0.copy()
    x1[-1] -= 0.02 * (x0[-1] - x0[-2]) / np.linalg.norm(x0[-1] - x0[-2])
    _, rad1 = _sliding(mm, tendon, j, x0, F0)(x1, F0)
    belly = ~mm.vert_tendon[mm.vertex_slice(j)]
    assert np.all(np.linalg.norm(rad1, axis=1)[belly] >=
                  np.linalg.norm(rad, axis=1)[belly] * (1 + 1e-3))
    mesh_spec = next(m for m in spec.muscles if m.name == "biceps_long").mesh
    deform, tri, side = _node_rings(mesh_spec, tendon, x0, F0, 0.5)
    v, rad = deform(x0, F0)
    assert M.is_closed(tri)
    assert M.signed_volume(v, tri)[0] > 0
    assert side.sum() > 0.9 * len(tri)
    assert not np.any(side & (_facing(tri, v, rad) < 0.0))


def test_the_command_prints_a_table(capsys):
    assert main(["--postures", "3"]) == 0
    out = capsys.readouterr().out
    assert "shipped:" in out and "biceps_long" in out
