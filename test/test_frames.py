"""Tests of muscle_ros.model.frames: local frames along the action lines (paper 3.2).

Scenes are built with Scene.from_yaml (an elbow whose line bends through
blended nodes, a forearm that twists about the line's axis) or directly from
arrays (a line model namespace and one identity bone). Figures that the tests
measure (helix accuracy, worst frame step in the sweeps) are printed; run with
``-s`` to see them. No ROS needed.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from muscle_ros import Scene
from muscle_ros.model.frames import (
    END_FREE, FOLD_EPS, FrameState, compile_frames, frame_angle, min_rotation, node_frames,
    rotate_min, transport, wrap_angle)

# ----------------------------------------------------------------------------
# Scenes
# ----------------------------------------------------------------------------
ELBOW = """
skeleton:
  bones: [humerus, forearm]
  joints:
    - {name: elbow, type: revolute, parent: humerus, child: forearm,
       origin: {xyz: [0, 0, -0.3]}, axis: [0, 1, 0]}
muscles:
  - name: flexor
    nodes:
      - {position: [0.03, 0, -0.05], bone: humerus}
      - {position: [0.03, 0, -0.15], bone: humerus, dynamic: false}
      - {position: [0.03, 0, -0.25], bones: {humerus: 0.75, forearm: 0.25}, dynamic: false}
      - {position: [0.03, 0, -0.30], bones: {humerus: 0.5, forearm: 0.5}, dynamic: false}
      - {position: [0.03, 0, -0.35], bones: {humerus: 0.25, forearm: 0.75}, dynamic: false}
      - {position: [0.03, 0, -0.45], bone: forearm, dynamic: false}
      - {position: [0.03, 0, -0.55], bone: forearm}
  - name: extensor
    nodes:
      - {position: [-0.03, 0.01, -0.10], bone: humerus}
      - {position: [-0.03, 0.01, -0.20], bone: humerus}
      - {position: [-0.04, 0.01, -0.31], bones: {humerus: 0.5, forearm: 0.5}}
      - {position: [-0.03, 0.01, -0.40], bone: forearm}
"""

TWIST = """
skeleton:
  bones: [upper, lower]
  joints:
    - {name: twist, type: continuous, parent: upper, child: lower,
       origin: {xyz: [0, 0, -0.3]}, axis: [0, 0, 1]}
muscles:
  - name: pronator
    nodes:
      - {position: [0, 0, -0.05], bone: upper}
      - {position: [0, 0, -0.15], bone: upper, dynamic: false}
      - {position: [0, 0, -0.25], bone: upper, dynamic: false}
      - {position: [0, 0, -0.35], bone: lower, dynamic: false}
      - {position: [0, 0, -0.45], bone: lower, dynamic: false}
      - {position: [0, 0, -0.55], bone: lower}
"""


def scene_frames(text, method="reflection"):
    scene = Scene.from_yaml(text)
    fm = compile_frames(scene.model.lines, scene.model.rest_nodes, scene.model.rest_bones, method)
    return scene, fm


def pose(scene, fm, joints, **kw):
    """(nodes, bones, frames) after an update."""
    scene.update(joints)
    bones = scene.model.skeleton.forward(scene.data.q)
    x = scene.data.x.copy()
    return x, bones, node_frames(fm, x, bones, **kw)


def line_model(num, bones=None, weights=None):
    """A LineModel stand-in: muscles of ``num`` nodes, each node bound to ``bones``."""
    num = np.asarray(num)
    n = int(num.sum())
    return SimpleNamespace(adr=np.concatenate([[0], np.cumsum(num)[:-1]]), num=num,
                           pair_node=np.arange(n),
                           pair_bone=np.zeros(n, int) if bones is None else np.asarray(bones),
                           pair_weight=np.ones(n) if weights is None else weights,
                           seg_tendon=np.zeros(n - 1, bool),
                           muscle_names=[f"m{i}" for i in range(len(num))])


IDENTITY = np.eye(4)[None]


def check_orthonormal(frames, tol=1e-12):
    assert np.isfinite(frames).all()
    gram = np.einsum("nki,nkj->nij", frames, frames)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=tol)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=tol)


def expected_z(x, adr, num):
    """Z by the definition, muscle by muscle."""
    out = []
    for a, n in zip(adr, num):
        p = x[a:a + n]
        u = np.diff(p, axis=0)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        z = np.empty_like(p)
        z[0], z[-1] = u[0], u[-1]
        z[1:-1] = u[:-1] + u[1:]
        out.append(z / np.linalg.norm(z, axis=1, keepdims=True))
    return np.concatenate(out)


# ----------------------------------------------------------------------------
# Rotation helpers
# ----------------------------------------------------------------------------
def test_min_rotation_maps_a_to_b_and_is_minimal():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(200, 3))
    b = rng.normal(size=(200, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    R = min_rotation(a, b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, a), b, atol=1e-12)
    check_orthonormal(R)
    # minimal: the rotation angle is the angle between a and b, the axis a x b is fixed
    np.testing.assert_allclose(frame_angle(np.eye(3), R), np.arccos(np.sum(a * b, 1)), atol=1e-7)
    axis = np.cross(a, b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, axis), axis, atol=1e-12)
    v = rng.normal(size=(200, 3))
    np.testing.assert_allclose(rotate_min(v, a, b), np.einsum("nij,nj->ni", R, v), atol=1e-12)


def test_antiparallel_rotation_is_defined():
    a = np.array([[0.0, 0, 1], [1.0, 0, 0], [0.6, 0.8, 0.0]])
    R = min_rotation(a, -a)
    check_orthonormal(R)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, a), -a, atol=1e-12)
    # a vector perpendicular to a is kept (rotation by pi about itself)
    v = np.array([[1.0, 0, 0], [0, 0, 1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(rotate_min(v, a, -a), v, atol=1e-12)
    # nearly antiparallel: still a rotation taking a to b
    b = np.array([1e-9, 0, -1.0])
    b /= np.linalg.norm(b)
    out = rotate_min(np.array([0.0, 0, 1]), np.array([0.0, 0, 1]), b)
    np.testing.assert_allclose(out, b, atol=1e-6)


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle([0.0, math.pi, -math.pi, 3 * math.pi / 2, 7.0]),
                               [0.0, math.pi, math.pi, -math.pi / 2, 7.0 - 2 * math.pi])


# ----------------------------------------------------------------------------
# Definitions
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["reflection", "rotation"])
def test_frames_orthonormal_right_handed_and_z_as_defined(method):
    scene, fm = scene_frames(ELBOW, method)
    check_orthonormal(fm.rest_frames)
    for q in (0.0, 0.4, 1.2, 2.3):
        x, _, f = pose(scene, fm, {"elbow": q})
        check_orthonormal(f)
        np.testing.assert_allclose(f[:, :, 2], expected_z(x, fm.adr, fm.num), atol=1e-12)


def test_rest_end_frame_is_bone_frame_rotated_minimally():
    """The chosen signed bone axis is the one closest to Z, and the stored frame is the
    bone frame rotated about (axis x Z) by the angle between them."""
    rot = np.array([0.3, -0.2, 0.5])          # rest orientation of the one bone
    from muscle_ros.model.transforms import axis_angle_matrix
    T = np.eye(4)[None].copy()
    T[0, :3, :3] = axis_angle_matrix(rot / np.linalg.norm(rot), np.linalg.norm(rot))
    x = np.array([[0, 0, 0], [0.1, 0.02, 0.01], [0.2, 0.0, 0.03]])
    fm = compile_frames(line_model([3]), x, T)
    Rb = T[0, :3, :3]
    for e, node in enumerate(fm.end_node):
        z = fm.rest_frames[node, :, 2]
        cos = Rb.T @ z
        k = int(np.argmax(np.abs(cos)))
        assert abs(fm.end_axis[e]) == k + 1
        assert np.sign(fm.end_axis[e]) == np.sign(cos[k])
        axis = np.sign(cos[k]) * Rb[:, k]
        rotated = min_rotation(axis, z) @ Rb
        # the node frame is that rotated bone frame with its axes renamed (Z = chosen axis)
        np.testing.assert_allclose(fm.rest_frames[node, :, 0], rotated[:, (k + 1) % 3],
                                   atol=1e-12)


def test_end_frames_follow_their_bones():
    """With the end segments rigid on their bones, the end frames are carried exactly."""
    scene, fm = scene_frames(ELBOW)
    rest = fm.rest_frames
    first, last = fm.first[0], fm.last[0]
    for q in (0.3, 1.0, 2.0, 2.6):
        _, bones, f = pose(scene, fm, {"elbow": q})
        R = bones[:, :3, :3]
        np.testing.assert_allclose(f[first], R[0] @ rest[first], atol=1e-12)
        np.testing.assert_allclose(f[last], R[1] @ rest[last], atol=1e-12)


def test_rigid_motion_moves_frames_rigidly():
    scene, fm = scene_frames(ELBOW)
    x, bones, f = pose(scene, fm, {"elbow": 1.1})
    from muscle_ros.model.transforms import axis_angle_matrix
    G = axis_angle_matrix(np.array([0.48, 0.6, 0.64]), 2.2)
    t = np.array([0.3, -1.0, 2.0])
    g_bones = bones.copy()
    g_bones[:, :3, :3] = G @ bones[:, :3, :3]
    g_bones[:, :3, 3] = bones[:, :3, 3] @ G.T + t
    f2 = node_frames(fm, x @ G.T + t, g_bones)
    np.testing.assert_allclose(f2, G @ f, atol=1e-12)


# ----------------------------------------------------------------------------
# Vectorised scan vs the sequential two-way propagation of the paper
# ----------------------------------------------------------------------------
def reference_frames(fm, x, bones, method):
    """Paper 3.2 node by node: end X carried and turned, X propagated forwards and
    backwards with the sequential ``transport``, signed angle blended by arc length."""
    R = bones[:, :3, :3]
    out = np.empty((len(x), 3, 3))
    z_all = expected_z(x, fm.adr, fm.num)
    for m, (a, n) in enumerate(zip(fm.adr, fm.num)):
        p, z = x[a:a + n], z_all[a:a + n]
        ends = []
        for e in (m, m + len(fm.adr)):
            fc = R[fm.end_bone[e]] @ fm.end_local[e]
            ze = z_all[fm.end_node[e]]
            xe = rotate_min(fc[:, 0], fc[:, 2], ze)
            ends.append(xe / np.linalg.norm(xe))
        fwd = transport(p, z, ends[0], method)
        bwd = transport(p[::-1], z[::-1], ends[1], method)[::-1]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        for i in range(n):
            phi = math.atan2(np.cross(fwd[i], bwd[i]) @ z[i], fwd[i] @ bwd[i])
            phi = fm.rest_twist[m] + wrap_angle(phi - fm.rest_twist[m])
            ang = phi * s[i] / s[-1]
            xi = math.cos(ang) * fwd[i] + math.sin(ang) * np.cross(z[i], fwd[i])
            xi /= np.linalg.norm(xi)
            out[a + i] = np.stack([xi, np.cross(z[i], xi), z[i]], axis=1)
    return out


@pytest.mark.parametrize("method", ["reflection", "rotation"])
def test_vectorised_frames_match_sequential_two_way_reference(method):
    rng = np.random.default_rng(7)
    num = [2, 5, 9, 3, 17]
    x = []
    for n in num:                                # smooth random space curves
        t = np.linspace(0, 1, n)
        c = rng.normal(size=(4, 3)) * [0.1, 0.1, 0.3]
        x.append(np.stack([c[0] + c[1] * t[:, None] + c[2] * np.sin(3 * t[:, None])
                           + c[3] * t[:, None] ** 2]).reshape(n, 3))
    x = np.concatenate(x)
    lm = line_model(num, bones=rng.integers(0, 3, sum(num)))
    from muscle_ros.model.transforms import axis_angle_matrix
    bones = np.tile(np.eye(4), (3, 1, 1))
    ax = rng.normal(size=(3, 3))
    bones[:, :3, :3] = axis_angle_matrix(ax / np.linalg.norm(ax, axis=1, keepdims=True),
                                         rng.uniform(0, 3, 3))
    fm = compile_frames(lm, x, bones, method)
    # a moved posture: every bone turned, every node displaced smoothly
    moved = bones.copy()
    moved[:, :3, :3] = axis_angle_matrix(np.array([[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0]]),
                                         np.array([0.7, -1.9, 2.8])) @ bones[:, :3, :3]
    y = x + 0.02 * np.sin(np.arange(len(x)))[:, None] * [1, -1, 0.5]
    for pose_bones, pts in ((bones, x), (moved, y)):
        f = node_frames(fm, pts, pose_bones)
        np.testing.assert_allclose(f, reference_frames(fm, pts, pose_bones, method), atol=1e-10)


# ----------------------------------------------------------------------------
# Continuity under smooth motions
# ----------------------------------------------------------------------------
def sweep(scene, fm, joint, values, **kw):
    worst, prev = 0.0, None
    for q in values:
        _, _, f = pose(scene, fm, {joint: q}, **kw)
        check_orthonormal(f, 1e-10)
        if prev is not None:
            worst = max(worst, float(frame_angle(prev, f).max()))
        prev = f
    return worst


def test_no_flip_under_forearm_twist_sweep():
    scene, fm = scene_frames(TWIST)
    step = math.radians(1.0)
    for end in (170.0, -170.0):
        values = np.radians(np.arange(0.0, end + np.sign(end), np.sign(end)))
        worst = sweep(scene, fm, "twist", values)
        print(f"\ntwist sweep 0 -> {end:+.0f} deg, 1 deg steps: worst frame step "
              f"{math.degrees(worst):.3f} deg")
        assert worst <= 1.01 * step          # the last node turns with the bone, others less
        scene.reset()


def test_twist_near_180_turns_in_between_progressively():
    scene, fm = scene_frames(TWIST)
    theta = math.radians(175.0)
    x, _, f = pose(scene, fm, {"twist": theta})
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    s /= s[-1]
    rest = fm.rest_frames
    # the line stays on the twist axis: node i's frame is its rest frame turned about Z,
    # by the arc-length share of the whole twist
    turn = np.array([math.atan2(np.cross(rest[i, :, 0], f[i, :, 0]) @ f[i, :, 2],
                                rest[i, :, 0] @ f[i, :, 0]) for i in range(len(x))])
    assert abs(turn[-1]) == pytest.approx(theta, abs=1e-9)
    np.testing.assert_allclose(turn, turn[-1] * s, atol=1e-9)
    np.testing.assert_allclose(f[:, :, 2], rest[:, :, 2], atol=1e-12)
    # a naive blend of the end X vectors would nearly cancel in the middle
    naive = 0.5 * (f[0, :, 0] + f[-1, :, 0])
    assert np.linalg.norm(naive) < 0.05
    mid = len(x) // 2
    turned = frame_angle(rest[mid], f[mid])
    assert turned == pytest.approx(theta * s[mid], abs=1e-9)


def test_twist_through_180_with_reference_does_not_flip():
    """Past +-180 deg from rest the principal twist flips; the previous twist as
    reference follows it."""
    scene, fm = scene_frames(TWIST)
    values = np.radians(np.arange(0.0, 271.0, 2.0))
    worst_free = sweep(scene, fm, "twist", values)
    scene.reset()
    ref, prev, worst = None, None, 0.0
    for q in values:
        scene.update({"twist": q})
        bones = scene.model.skeleton.forward(scene.data.q)
        f, ref = node_frames(fm, scene.data.x, bones, twist_ref=ref, return_twist=True)
        if prev is not None:
            worst = max(worst, float(frame_angle(prev, f).max()))
        prev = f
    assert worst_free > math.radians(90)          # the stateless rule flips at 180 deg
    assert worst <= math.radians(2.0) * 1.01
    assert abs(ref[0]) == pytest.approx(math.radians(270.0), abs=1e-9)   # about Z = -z


def test_twist_through_180_with_state():
    scene, fm = scene_frames(TWIST)
    state, prev, worst = FrameState(), None, 0.0
    for q in np.radians(np.arange(0.0, 361.0, 3.0)):
        scene.update({"twist": q})
        f = node_frames(fm, scene.data.x, scene.model.skeleton.forward(scene.data.q),
                        state=state)
        if prev is not None:
            worst = max(worst, float(frame_angle(prev, f).max()))
        prev = f
    assert worst <= math.radians(3.0) * 1.01
    assert abs(state.twist[0]) == pytest.approx(2 * math.pi, abs=1e-9)   # a full turn


def test_end_segment_turning_half_a_turn_in_its_bone():
    """The line swings about its first node, whose bone stays put, by 0 -> 200 deg: the
    stateless end frame flips where the segment passes 180 deg in its bone; with a
    FrameState it does not, and swinging back restores the stateless frames exactly."""
    x = straight(4)
    fm = compile_frames(line_model([4], bones=[0, 1, 1, 1]), x, hinge(0.0, x[0]))

    def at(angle, state):
        bones = hinge(angle, x[0])
        y = x.copy()
        y[1:] = x[1:] @ bones[1, :3, :3].T + bones[1, :3, 3]
        return node_frames(fm, y, bones, state=state)

    angles = np.radians(np.concatenate([np.arange(0.0, 200.5, 0.5), np.arange(200.0, -0.5, -0.5)]))
    step = math.radians(0.5)
    for state in (None, FrameState()):
        prev, worst = None, 0.0
        for a in angles:
            f = at(a, state)
            check_orthonormal(f, 1e-10)
            if prev is not None:
                worst = max(worst, float(frame_angle(prev, f).max()))
            prev = f
        if state is None:
            assert worst > math.radians(90)            # the paper's end frame flips
        else:
            assert worst <= 3.0 * step
            np.testing.assert_allclose(f, at(0.0, None), atol=1e-12)   # no drift
    # within END_FREE the tracked and stateless frames are identical
    state = FrameState()
    for a in np.radians(np.linspace(0.0, END_FREE - 1.0, 30)):
        np.testing.assert_allclose(at(a, state), at(a, None), atol=1e-12)


def test_no_flip_under_elbow_sweep():
    step = math.radians(1.0)
    for method in ("reflection", "rotation"):
        scene, fm = scene_frames(ELBOW, method)
        worst = sweep(scene, fm, "elbow", np.radians(np.arange(0.0, 150.5, 1.0)))
        print(f"\nelbow sweep 0-150 deg ({method}), 1 deg steps: worst frame step "
              f"{math.degrees(worst):.3f} deg")
        assert worst <= 3.0 * step


# ----------------------------------------------------------------------------
# Degenerate cases
# ----------------------------------------------------------------------------
def straight(n, length=0.3):
    x = np.zeros((n, 3))
    x[:, 2] = np.linspace(0.0, length, n)
    return x


@pytest.mark.parametrize("method", ["reflection", "rotation"])
def test_coincident_nodes_finite_and_continuous(method):
    x = straight(6)
    fm = compile_frames(line_model([6]), x, IDENTITY, method)
    prev = None
    worst = 0.0
    # node 3 slides onto node 2 (collinear), then both turn away together
    for t in np.linspace(0.0, 1.0, 51):
        y = x.copy()
        y[3] = x[3] + t * (x[2] - x[3])
        f = node_frames(fm, y, IDENTITY)
        check_orthonormal(f)
        if prev is not None:
            worst = max(worst, float(frame_angle(prev, f).max()))
        prev = f
    assert worst < 1e-9                         # straight all along: nothing turns
    y = x.copy()
    y[3] = y[2]
    y[4:] += [0.05, 0.0, 0.0]                   # a kink right after the coincident pair
    f = node_frames(fm, y, IDENTITY)
    check_orthonormal(f)
    # the zero-length segment took the incoming direction: node 2's Z is the tangent +z
    np.testing.assert_allclose(f[2, :, 2], [0, 0, 1], atol=1e-12)
    # every node coincident: still finite (rest directions carried by the bone)
    f = node_frames(fm, np.zeros((6, 3)), IDENTITY)
    check_orthonormal(f)
    np.testing.assert_allclose(f[:, :, 2], np.tile([0, 0, 1.0], (6, 1)), atol=1e-12)


def hinge(angle, pivot):
    """Bone 0 fixed, bone 1 turned by ``angle`` about +y through ``pivot``."""
    from muscle_ros.model.transforms import axis_angle_matrix
    bones = np.tile(np.eye(4), (2, 1, 1))
    R = axis_angle_matrix(np.array([0.0, 1.0, 0.0]), angle)
    bones[1, :3, :3] = R
    bones[1, :3, 3] = pivot - R @ pivot
    return bones


@pytest.mark.parametrize("method", ["reflection", "rotation"])
def test_fold_finite_and_continuous(method):
    """A hinge at node 2 folds the line back on itself (turn angle up to exactly 180 deg)
    in the plane of that node's rest X: frames stay finite, orthonormal and continuous,
    and the fold node's Z is perpendicular to the incoming segment."""
    x = straight(5)
    fm = compile_frames(line_model([5], bones=[0, 0, 0, 1, 1]), x, hinge(0.0, x[2]), method)
    assert np.allclose(fm.rest_frames[2, :, 0], [1, 0, 0])
    prev, worst = None, 0.0
    angles = np.radians(np.linspace(170.0, 180.0, 101))
    for a in angles:
        bones = hinge(a, x[2])
        y = x.copy()
        y[3:] = x[3:] @ bones[1, :3, :3].T + bones[1, :3, 3]
        f = node_frames(fm, y, bones)
        check_orthonormal(f, 1e-10)
        if prev is not None:
            worst = max(worst, float(frame_angle(prev, f).max()))
        prev = f
    step = angles[1] - angles[0]
    print(f"\nfold 170->180 deg ({method}): worst frame step {math.degrees(worst):.4f} deg "
          f"for {math.degrees(step):.2f} deg steps")
    assert worst <= 2.0 * step
    # at exactly 180 deg the sum of unit directions vanishes: the fallback is in use
    bones = hinge(math.pi, x[2])
    y = x.copy()
    y[3:] = x[3:] @ bones[1, :3, :3].T + bones[1, :3, 3]
    y[3:, 0] = 0.0                                   # exactly on the line, no round-off
    u_in = np.array([0, 0, 1.0])
    assert np.linalg.norm(u_in + (y[3] - y[2]) / np.linalg.norm(y[3] - y[2])) < FOLD_EPS
    f = node_frames(fm, y, bones)
    check_orthonormal(f)
    assert abs(f[2, :, 2] @ u_in) < 1e-12
    np.testing.assert_allclose(f[2, :, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(f, prev, atol=1e-6)   # the limit of the sweep


def test_end_z_antiparallel_to_carried_z():
    """The whole line turns half a turn relative to the end node's bone: the end frame's
    minimal rotation is the antiparallel case, which keeps the carried X."""
    x = straight(3)
    fm = compile_frames(line_model([3], bones=[0, 1, 1]), x, np.tile(np.eye(4), (2, 1, 1)))
    bones = np.tile(np.eye(4), (2, 1, 1))
    y = x.copy()
    y[:, 2] *= -1.0                               # the line now points along -z
    f = node_frames(fm, y, bones)
    check_orthonormal(f)
    np.testing.assert_allclose(f[0, :, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(f[0, :, 0], fm.rest_frames[0, :, 0], atol=1e-12)


# ----------------------------------------------------------------------------
# Accuracy of the propagation: helix against its exact rotation-minimising frame
# ----------------------------------------------------------------------------
def helix(samples_per_turn, turns=1, a=1.0, b=0.5):
    """Points, unit tangents and the exact rotation-minimising X (Bishop) of a helix.
    The RMF turns against the Frenet frame at minus the torsion: theta = -tau s."""
    t = np.linspace(0.0, 2 * math.pi * turns, samples_per_turn * turns + 1)
    c = math.hypot(a, b)
    p = np.stack([a * np.cos(t), a * np.sin(t), b * t], axis=1)
    T = np.stack([-a * np.sin(t), a * np.cos(t), np.full_like(t, b)], axis=1) / c
    N = np.stack([-np.cos(t), -np.sin(t), np.zeros_like(t)], axis=1)
    B = np.cross(T, N)
    th = -b * t / c
    return p, T, np.cos(th)[:, None] * N + np.sin(th)[:, None] * B


def test_propagation_accuracy_on_helix():
    worst = {}
    for k in (8, 16, 32):
        p, T, rmf = helix(k)
        for method in ("projection", "rotation", "reflection"):
            X = transport(p, T, rmf[0], method)
            worst[method, k] = math.degrees(np.arccos(np.clip(np.sum(X * rmf, 1), -1, 1)).max())
        # what the muscle does: the bisector Z of the polyline (scene code), transported
        lm = line_model([len(p)])
        fm = compile_frames(lm, p, IDENTITY)
        f = node_frames(fm, p, IDENTITY)
        z = f[:, :, 2]
        r = rmf - np.sum(rmf * z, 1)[:, None] * z
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        x0 = f[0, :, 0]
        # compare up to the constant offset of the first frame
        off = math.atan2(np.cross(r[0], x0) @ z[0], r[0] @ x0)
        xr = np.cos(off) * r + np.sin(off) * np.cross(z, r)
        worst["bisector Z, reflection", k] = math.degrees(
            np.arccos(np.clip(np.sum(transport(p, z, x0, "reflection") * xr, 1), -1, 1)).max())
    print("\nworst angle to the exact RMF over one helix turn (deg), 8 / 16 / 32 per turn:")
    for method in ("projection", "rotation", "reflection", "bisector Z, reflection"):
        print(f"  {method:34s}" + " ".join(f"{worst[method, k]:10.6f}" for k in (8, 16, 32)))
    assert worst["reflection", 8] < 0.02
    assert worst["reflection", 16] < 0.002
    assert worst["reflection", 32] < 1e-4
    assert worst["rotation", 8] < 8.0 and worst["rotation", 32] < 0.5
    assert worst["projection", 8] > worst["rotation", 8] > worst["reflection", 8]
    for k in (16, 32):                       # second-order convergence of the rotation
        assert worst["rotation", k] < 0.3 * worst["rotation", k // 2]
