"""Frames and meshes are a function of the posture: whatever came before, the same
action line at the same posture gives the same frames, vertices and volumes.

The action lines themselves are compared elsewhere; here the history's nodes are
given to a fresh scene (or the frame functions are called on them directly), so
that only what the frames and meshes carry is tested.
"""
from __future__ import annotations

import math

import numpy as np

from muscle_ros import Scene
from muscle_ros.bench.volumes import random_postures
from muscle_ros.io.bundled import bundled_scene_path
from muscle_ros.model import mesh as M
from muscle_ros.model.frames import frame_angle, posture_frames, reference_twist

import test_frames

# test_frames' twisting pair of bones, its muscle given a mesh
TWIST = test_frames.TWIST + "    mesh: {profile: cylinder, belly_radius: 0.01, rings: 24, sides: 12}\n"


def fresh_meshes(scene, nodes, bones, q, elongation):
    """Frames, vertices and volume ratios of a fresh evaluation of these nodes."""
    model = scene.model
    f = posture_frames(model.frames, nodes, bones, q)
    v = M.deform_meshes(model.meshes, nodes, f, elongation, scene.options.volume_rule)
    return f, v, M.volumes(model.meshes, v) / model.meshes.rest_volume


def test_long_history_gives_the_frames_of_a_fresh_scene():
    """103 random postures within the limits, then one more: the result's frames,
    vertices and volumes are those of a fresh scene given the same nodes (the
    carried twist made triceps_long 0.348 of its volume here, against 0.834)."""
    hist = Scene.from_file(bundled_scene_path())
    Q = random_postures(hist, 104, seed=103)
    for q in Q:
        r = hist.update(dict(zip(hist.joint_names, q)))
    fresh = Scene.from_file(bundled_scene_path())
    fresh.update(dict(zip(fresh.joint_names, Q[-1])))          # same posture, from rest
    assert np.array_equal(fresh.data.q, hist.data.q)
    a = r.arrays
    f, v, ratio = fresh_meshes(fresh, a.nodes, a.bones, fresh.data.q, a.elongation)
    np.testing.assert_array_equal(f, a.frames)
    np.testing.assert_array_equal(v, a.vertices)
    hist_ratio = a.volumes / hist.model.meshes.rest_volume
    assert np.abs(ratio - hist_ratio).max() <= 1e-3
    np.testing.assert_array_equal(ratio, hist_ratio)


def test_frames_of_every_step_are_a_function_of_the_step():
    """Along a run, every result's frames equal the frame function of its own nodes,
    bones and joints: nothing is carried from one update to the next."""
    scene = Scene.from_file(bundled_scene_path())
    for q in random_postures(scene, 30, seed=7):
        r = scene.update(dict(zip(scene.joint_names, q)))
        a = r.arrays
        f = posture_frames(scene.model.frames, a.nodes, a.bones, scene.data.q)
        np.testing.assert_array_equal(f, a.frames)


def test_reference_twist_depends_on_the_joints_only():
    scene = Scene.from_file(bundled_scene_path())
    fm = scene.model.frames
    Q = random_postures(scene, 20, seed=5)
    first = [reference_twist(fm, q) for q in Q]
    again = [reference_twist(fm, q) for q in Q[::-1]][::-1]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(reference_twist(fm, scene.model.skeleton.rest), fm.rest_twist,
                               atol=1e-12)


def test_twist_followed_through_a_full_turn_without_state():
    """The forearm turns a full turn about the line: the stateless frames used to flip
    where the twist passed 180 degrees from rest; with the reference twist they
    turn smoothly, and the mesh keeps its volume."""
    scene = Scene.from_yaml(TWIST)
    step = math.radians(2.0)
    prev, worst = None, 0.0
    for q in np.arange(0.0, 2 * math.pi + 1e-9, step):
        r = scene.update({"twist": float(q)})
        f = r.arrays.frames
        if prev is not None:
            worst = max(worst, float(frame_angle(prev, f).max()))
        prev = f
        ratio = r["pronator"].volume / r["pronator"].rest_volume
        # (the linear blend of frames lost 9 % at 43 deg of twist per segment)
        assert abs(ratio - 1.0) < 2e-2, (math.degrees(q), ratio)
    assert worst <= 1.01 * step
    # a full turn of the joint is a full turn of the muscle's twist, not none
    _, tw = posture_frames(scene.model.frames, r.arrays.nodes, r.arrays.bones, scene.data.q,
                           return_twist=True)
    assert abs(abs(tw[0] - scene.model.frames.rest_twist[0]) - 2 * math.pi) < 1e-6


def test_reference_twist_is_continuous_along_a_smooth_motion():
    """Small steps of every joint of the bundled arm move the reference twist by small
    amounts (never by a turn)."""
    scene = Scene.from_file(bundled_scene_path())
    fm = scene.model.frames
    sk = scene.model.skeleton
    lo, hi = sk.input_lower, sk.input_upper
    t = np.linspace(0.0, 1.0, 400)[:, None]
    path = lo + (hi - lo) * (0.5 + 0.5 * np.sin(2 * np.pi * t * np.array([1, 2, 3, 1, 2])[None]
                                                 + np.arange(5)[None]))
    refs = np.array([reference_twist(fm, q) for q in path])
    assert np.abs(np.diff(refs, axis=0)).max() < math.radians(30.0)
