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


# biceps_long: from about 75 deg of flexion the humerus brings its groove point P3 within
# a few mm of its scapular point P2, and the line, bound at both as OpenSim's path is
# (it matches OpenSim's BIClong within 0.83 mm from 60 to 180 deg of elevation), turns
# back on itself there by 100-176 deg, over segments of 1-7 mm. The two-plane binding of
# the mesh cannot follow such a fold: a ring in a node's bisecting plane reaches about
# its radius back along a short segment, and the frame-carried axial offsets throw the
# ring centres sideways (doc/arm_scene.md, "The biceps_long fold").
_LINE_FOLDS = {"biceps_long"}


@pytest.mark.parametrize("muscle", [
    pytest.param(m, marks=pytest.mark.xfail(reason="the line folds back at its groove point", strict=False))
    if m in _LINE_FOLDS else m for m in MUSCLES])
def test_no_mesh_turns_inside_out(figures, muscle):
    j = MUSCLES.index(muscle)
    bad = np.flatnonzero(figures["inverted"][:, j] > 0)
    assert len(bad) == 0, f"{len(bad)} of {POSTURES} postures"


def test_inverted_triangles_sees_a_fold():
    """The check is not blind: a straight cylinder folded 170 deg at one node turns its
    inner side inside out; at rest and at a gentle bend nothing is inverted."""
    from muscle_ros import synthetic
    from muscle_ros.model.frames import node_frames
    sc = Scene.from_yaml(synthetic.straight_muscle_yaml("cylinder", belly_radius=0.015))
    md = sc.model
    mm = md.meshes
    x = md.rest_nodes
    e = np.ones(len(x) - 1)
    counts = {}
    for deg in (0.0, 30.0, 170.0):
        bones = sc.update({"hinge": np.radians(deg)}, meshes=False).bones
        R = (bones[1] @ np.linalg.inv(md.rest_bones[1]))[:3, :3]
        mid = len(x) // 2
        y = x.copy()
        y[mid + 1:] = y[mid] + (y[mid + 1:] - y[mid]) @ R.T
        f = node_frames(md.frames, y, bones)
        v = M.deform_meshes(mm, y, f, e, "volume")
        counts[deg] = int(M.inverted_triangles(mm, y, f, v).sum())
    assert counts[0.0] == 0 and counts[30.0] == 0
    assert counts[170.0] > 0
