"""``mesh: {elongation: belly}``: the belly bulges as a whole (muscle_ros.model.mesh).

A line whose path points are bound to bones changes length only in the segments that
cross a joint; per segment (the paper's rule) its belly would bulge at that end only.
With ``elongation: belly`` every belly segment takes the belly's rest-volume weighted
mean elongation. Checked here on straight muscles with prescribed segment elongations
(the same building blocks as test_mesh.py) and on the bundled arm scene, which uses it
for its arm26 muscles.
"""
import numpy as np
import pytest

from muscle_ros import Scene
from muscle_ros.io.bundled import bundled_scene_path
from muscle_ros.io.scene_file import read_scene
from muscle_ros.model import SceneError
from muscle_ros.model import mesh as M
from muscle_ros.model.frames import compile_frames, node_frames
from muscle_ros.model.spec import MeshSpec

from test_mesh import IDENTITY, line_model, straight

TENDON = [1, 0, 0, 0, 0, 0, 1]          # 8 nodes: a tendon at each end, a 5-segment belly


def compiled(elongation, profile="fusiform"):
    x = straight(8)
    lm = line_model([8], TENDON)
    fm = compile_frames(lm, x, IDENTITY)
    spec = MeshSpec(profile, belly_radius=0.02, tendon_radius=0.004, rings=80, sides=32,
                    elongation=elongation)
    return x, fm, M.compile_meshes(lm, x, fm.rest_frames, [spec])


def stretched(x, fm, e):
    y = np.zeros_like(x)
    y[1:, 2] = np.cumsum(np.diff(x[:, 2]) * e)
    return y, node_frames(fm, y, IDENTITY)


# one belly segment shortened to 40 %, the rest of the belly unchanged: a joint-crossing
# segment between two bound path points
E_ONE_END = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.4, 1.0])


def test_every_belly_segment_gets_one_elongation_and_tendons_keep_theirs():
    """The belly mesh is what the paper's spline makes of one elongation ``e_b`` on every
    belly segment (and each tendon segment's own): the same vertex elongations as the
    per-segment mesh given ``[e_0, e_b, ..., e_b, e_6]``."""
    x, fm, mm = compiled("belly")
    _, _, ref = compiled("segment")
    e = E_ONE_END.copy()
    e[0] = 1.2                                        # a stretched tendon keeps its own
    pooled = mm.pool @ e
    e_b = pooled[1]
    assert 0.4 < e_b < 1.0                            # a mean of 1 and 0.4
    np.testing.assert_allclose(pooled, [1.2] + [e_b] * 5 + [1.0], rtol=1e-12)
    np.testing.assert_allclose(M.vertex_elongation(mm, e),
                               M.vertex_elongation(ref, pooled), rtol=1e-12)
    ve_seg = M.vertex_elongation(ref, e)
    assert np.ptp(ve_seg[~ref.vert_tendon]) > 0.3     # per segment: one end only
    # the tendon part is not scaled (its radius stays)
    y, f = stretched(x, fm, e)
    v = M.deform_meshes(mm, y, f, e, "volume")
    rest_r = np.linalg.norm(mm.rest_vertices[:, :2], axis=1)
    r = np.linalg.norm(v[:, :2], axis=1)
    np.testing.assert_allclose(r[mm.vert_tendon], rest_r[mm.vert_tendon], atol=1e-15)


@pytest.mark.parametrize("profile", ["fusiform", "cylinder"])
def test_the_volume_rule_keeps_the_volume_when_one_end_takes_it_all(profile):
    """The weights are the segments' shares of the rest volume, so the tapered end of
    a fusiform belly shortening alone does not shrink its thick middle."""
    x, fm, mm = compiled("belly", profile)
    y, f = stretched(x, fm, E_ONE_END)
    v = M.deform_meshes(mm, y, f, E_ONE_END, "volume")
    change = M.volumes(mm, v)[0] / mm.rest_volume[0] - 1.0
    assert abs(change) < 0.01, change
    v = M.deform_meshes(mm, y, f, E_ONE_END, "exact")
    assert abs(M.volumes(mm, v)[0] / mm.rest_volume[0] - 1.0) < 1e-6


def test_uniform_elongation_is_the_same_for_both():
    """Where every belly segment has the same elongation the two options agree."""
    x, fm, mm = compiled("belly")
    _, _, ref = compiled("segment")
    e = np.array([1.0, 0.7, 0.7, 0.7, 0.7, 0.7, 1.0])
    np.testing.assert_allclose(M.vertex_elongation(mm, e), M.vertex_elongation(ref, e),
                               rtol=1e-12)
    np.testing.assert_allclose(M.vertex_elongation(mm, np.ones(7)), 1.0, rtol=1e-12)


def test_scene_key_is_read_and_checked():
    doc = {"skeleton": {"bones": ["a"], "joints": []},
           "muscles": [{"name": "m", "nodes": [
               {"position": [0, 0, 0], "bone": "a"}, {"position": [0, 0, 0.1], "bone": "a",
                                                      "dynamic": True},
               {"position": [0, 0, 0.2], "bone": "a"}],
               "mesh": {"profile": "fusiform", "elongation": "belly"}}]}
    assert read_scene(doc).muscles[0].mesh.elongation == "belly"
    doc["muscles"][0]["mesh"]["elongation"] = "whole"
    with pytest.raises(SceneError, match=r"muscles\[0\]\.mesh\.elongation"):
        read_scene(doc)
    del doc["muscles"][0]["mesh"]["elongation"]
    assert read_scene(doc).muscles[0].mesh.elongation == "segment"


def test_bundled_biceps_bulges_along_its_whole_belly():
    """The bundled biceps_long has its belly path points bound to the humerus: flexing
    the elbow shortens only the segment that crosses it, yet its whole belly thickens."""
    scene = Scene.from_file(bundled_scene_path())
    assert scene.spec.muscles[scene.muscle_names.index("biceps_long")].mesh.elongation == \
        "belly"
    mm = scene.model.meshes
    j = scene.muscle_names.index("biceps_long")
    sl = mm.vertex_slice(j)
    a = scene.update({"elbow_flexion": 2.0}).arrays
    seg = scene.model.lines.segments_of(j)
    e_line = a.elongation[seg]
    assert np.ptp(e_line[~scene.model.lines.seg_tendon[seg]]) > 0.2   # one end takes it
    pooled = (mm.pool @ a.elongation)[seg]
    belly = ~scene.model.lines.seg_tendon[seg]
    assert np.ptp(pooled[belly]) < 1e-12 and pooled[belly][0] < 0.95
    # the belly's vertices all thicken (its middle too, far from the elbow)
    mid = (~mm.vert_tendon[sl]) & (np.abs(mm.vert_s[sl] - np.median(mm.vert_s[sl])) < 0.02)
    ve = M.vertex_elongation(mm, a.elongation)[sl]
    assert mid.sum() > 100 and np.all(ve[mid] < 0.97)
    vol = M.volumes(mm, a.vertices)[j] / mm.rest_volume[j]
    assert 0.9 < vol < 1.1


def test_a_pooled_muscle_after_another_pools_only_its_own_belly():
    """Two muscles in one scene array (the second at node 8, after a boundary
    pseudo-segment): the first keeps its segment elongations, the second pools."""
    x = np.vstack([straight(8), straight(8) + [0.05, 0.0, 0.0]])
    tendon = TENDON + [0] + TENDON                  # the pseudo-segment between them
    lm = line_model([8, 8], tendon)
    fm = compile_frames(lm, x, IDENTITY)
    specs = [MeshSpec("fusiform", rings=40, sides=16),
             MeshSpec("fusiform", rings=40, sides=16, elongation="belly")]
    mm = M.compile_meshes(lm, x, fm.rest_frames, specs)
    e = np.r_[E_ONE_END, 1.0, E_ONE_END]
    pooled = mm.pool @ e
    np.testing.assert_array_equal(pooled[:8], e[:8])          # the first muscle, and the gap
    second = pooled[8:]
    assert second[0] == e[8] and second[-1] == e[-1]          # its tendons keep theirs
    assert np.ptp(second[1:-1]) < 1e-12 and 0.4 < second[1] < 1.0
