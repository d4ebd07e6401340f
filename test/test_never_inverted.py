"""The bundled arm's meshes over random postures within the joint limits.

Each posture is drawn uniformly in the box of the joint limits and reached from a
reset (:mod:`muscle_ros.bench.volumes`, the same measurement as ``muscle-ros bench
--stage volumes``). For every muscle: the default rule (``volume``) keeps the mesh
volume within 0.9 .. 1.1 of its rest volume, the ``exact`` rule within 0.1 %, no
segment collapses (elongation below the mesh layer's clamp ``E_MIN``), and no mesh
turns inside out (:func:`muscle_ros.model.mesh.inverted_triangles`).

A CI-sized run by default (POSTURES random postures); set
``MUSCLE_ROS_RANDOM_POSTURES=10000`` for the long run.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from muscle_ros import Scene
from muscle_ros.bench.volumes import (COLLAPSED, EXACT_TOL, VOLUME_RANGE, measure,
                                      random_postures)
from muscle_ros.io.bundled import bundled_scene_path
from muscle_ros.model import mesh as M

POSTURES = int(os.environ.get("MUSCLE_ROS_RANDOM_POSTURES") or 120)
SEED = 11

SCENE = Scene.from_file(bundled_scene_path())
MUSCLES = SCENE.muscle_names


@pytest.fixture(scope="module")
def figures():
    scene = Scene.from_file(bundled_scene_path())
    return measure(scene, random_postures(scene, POSTURES, SEED))


def test_postures_are_within_the_limits_and_cover_them():
    sk = SCENE.model.skeleton
    Q = random_postures(SCENE, 2000, SEED)
    assert np.all(Q >= sk.input_lower) and np.all(Q <= sk.input_upper)
    span = sk.input_upper - sk.input_lower
    assert np.all(Q.min(0) < sk.input_lower + 0.01 * span)
    assert np.all(Q.max(0) > sk.input_upper - 0.01 * span)


@pytest.mark.parametrize("muscle", MUSCLES)
def test_default_rule_keeps_the_volume(figures, muscle):
    assert SCENE.options.volume_rule == "volume"
    j = MUSCLES.index(muscle)
    r = figures["ratio"]["volume"][:, j]
    assert VOLUME_RANGE[0] <= r.min() and r.max() <= VOLUME_RANGE[1], (r.min(), r.max())


@pytest.mark.parametrize("muscle", MUSCLES)
def test_exact_rule_keeps_the_volume(figures, muscle):
    j = MUSCLES.index(muscle)
    r = figures["ratio"]["exact"][:, j]
    assert np.abs(r - 1.0).max() <= EXACT_TOL, (r.min(), r.max())


@pytest.mark.parametrize("muscle", MUSCLES)
def test_no_segment_collapses(figures, muscle):
    assert COLLAPSED == M.E_MIN
    j = MUSCLES.index(muscle)
    assert figures["emin"][:, j].min() >= COLLAPSED


# biceps_long's line folds back on itself from about 75 deg of flexion (bound at the
# groove point P3 and the scapular point P2 as OpenSim's path is, it turns by 100-176 deg
# over segments of 1-7 mm): the scene binds its mesh as rings (``binding: rings``), which
# pinch the tube through the fold; the two-plane binding turned it inside out in about a
# third of these postures (doc/arm_scene.md, "The biceps_long fold").
@pytest.mark.parametrize("muscle", MUSCLES)
def test_no_mesh_turns_inside_out(figures, muscle):
    j = MUSCLES.index(muscle)
    bad = np.flatnonzero(figures["inverted"][:, j] > 0)
    assert len(bad) == 0, f"{len(bad)} of {POSTURES} postures"


def test_inverted_triangles_sees_a_fold():
    """The check is not blind: a straight cylinder folded 170 deg at one node turns its
    inner side inside out; at rest and at a gentle bend nothing is inverted."""
    from muscle_ros import synthetic
    sc = Scene.from_yaml(synthetic.straight_muscle_yaml("cylinder", belly_radius=0.015))
    counts = {deg: _fold(sc, deg)[0] for deg in (0.0, 30.0, 170.0)}
    assert counts[0.0] == 0 and counts[30.0] == 0
    assert counts[170.0] > 0


def _fold(sc, deg):
    """A straight synthetic muscle's rest line folded by ``deg`` at its middle node (the
    nodes prescribed, the frames of that line), meshed at rest elongation: (inverted
    side triangles, vertices (V, 3), nodes (n, 3))."""
    from muscle_ros.model.frames import node_frames
    md = sc.model
    x = md.rest_nodes
    bones = sc.update({"hinge": np.radians(deg)}, meshes=False).bones
    R = (bones[1] @ np.linalg.inv(md.rest_bones[1]))[:3, :3]
    mid = len(x) // 2
    y = x.copy()
    y[mid + 1:] = y[mid] + (y[mid + 1:] - y[mid]) @ R.T
    f = node_frames(md.frames, y, bones)
    v = M.deform_meshes(md.meshes, y, f, np.ones(len(x) - 1), "volume")
    return int(M.inverted_triangles(md.meshes, y, f, v).sum()), v, y


def _folded_tendon(binding, deg):
    """:func:`_fold` of a straight all-tendon cylinder (radius 4 mm, segments of 5 mm, as
    biceps_long's at its groove) under ``binding``, and its mesh model."""
    from muscle_ros import synthetic
    sc = Scene.from_yaml(synthetic.straight_muscle_yaml("cylinder", length=0.04, rings=33,
                                                        all_tendon=True, binding=binding))
    return (*_fold(sc, deg), sc.model.meshes)


@pytest.mark.parametrize("deg", [30.0, 90.0, 120.0, 150.0, 170.0, 179.0, 180.0])
def test_a_ring_bound_tendon_folds_without_turning_inside_out(deg):
    """Where the planes binding turns a folded tendon inside out, the rings binding
    pinches it at the fold node: no inverted triangle, every vertex finite, and the
    tube at the fold no wider than the pinch allows (RING_PINCH of the gap to the next
    ring, along either segment)."""
    from muscle_ros.model import kernels
    if deg >= 120.0:
        assert _folded_tendon("planes", deg)[0] > 0
    bad, v, y, mm = _folded_tendon("rings", deg)
    assert bad == 0
    assert np.isfinite(v).all()
    mid = len(y) // 2
    ring = mm.vert_ring
    at_fold = np.flatnonzero((mm.rings.node == mid) & (mm.rings.kind == kernels.SHARP_RING))
    assert len(at_fold) == 1
    r = int(at_fold[0])
    reach = np.abs((v[ring == r] - y[mid]) @ ((y[mid] - y[mid - 1]) /
                                                np.linalg.norm(y[mid] - y[mid - 1]))).max()
    gap = min(np.linalg.norm(v[ring == r - 1].mean(axis=0) - y[mid]),
              np.linalg.norm(v[ring == r + 1].mean(axis=0) - y[mid]))
    assert reach <= kernels.RING_PINCH * gap * (1 + 1e-9) + 1e-12
