"""BVH clips written by the tests: scene joint angles -> the segment rotations a motion
capture system would record -> a BVH file.

The rotations come from the scene's forward kinematics (``Skeleton.forward``), not from
the converter's chain formulas, so a round trip through the converter checks them.
The hierarchy is written by bvhio (``writeJoint``); the motion lines are written here
with 17 significant digits, because bvhio's own motion writer goes through
single-precision quaternions (about 3e-7 rad).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "config" / "arm.yaml"
MIXAMO_MAP = REPO / "config" / "maps" / "arm_mixamo.yaml"
COLLAR_MAP = REPO / "config" / "maps" / "arm_collar.yaml"
#: The Mixamo-layout sample clip (MIT, from bvhtoolbox), next to the repository.
SAMPLE_CLIP = REPO.parent / "shared" / "data" / "mocap" / "test_freebvh.bvh"

ROT = ["Zrotation", "Xrotation", "Yrotation"]
#: BVH world -> scene (x forward = BVH +Z, y left = BVH +X, z up = BVH +Y), as the maps say.
C = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
T_POSE = {"shoulder_abduction": math.pi / 2, "forearm_pronation": math.pi / 2}


def euler_zxy(r: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations -> (F, 3) degrees (z, x, y) with R = Rz Rx Ry. The clips the
    tests write are only as exact as this, so it checks that the angles give ``r`` back
    (they do not at the sequence's own lock, x = +-90 deg, which no test clip reaches)."""
    b = np.arcsin(np.clip(r[:, 2, 1], -1.0, 1.0))
    c = np.arctan2(-r[:, 2, 0], r[:, 2, 2])
    a = np.arctan2(-r[:, 0, 1], r[:, 1, 1])
    back = _rz(a) @ _rx(b) @ _ry(c)
    assert np.abs(back - r).max() < 1e-9, "a test clip rotation at the Euler sequence's lock"
    return np.degrees(np.stack([a, b, c], axis=1))


def _rz(t):
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(-1, 3, 3)


def _rx(t):
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(-1, 3, 3)


def _ry(t):
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(-1, 3, 3)


def random_rotations(rng, n: int, scale: float = 0.6) -> np.ndarray:
    from muscle_ros.model.transforms import axis_angle_matrix
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis_angle_matrix(axis, rng.uniform(-scale, scale, n))


def arm_segment_rotations(angles: dict, n: int, scene=BUNDLED, rest=T_POSE):
    """BVH relative rotations (F, 3, 3) of the upper arm (to the thorax) and of the forearm
    (to the upper arm) for scene joint angles ``angles`` {joint: (F,) rad}, with the BVH
    rest pose at the scene posture ``rest``."""
    from muscle_ros.io.scene_file import load_scene_file
    from muscle_ros.model.skeleton import Skeleton
    sk = Skeleton(load_scene_file(scene).skeleton)

    def world(values):
        q = np.zeros(len(sk.input_joints))
        for k, v in values.items():
            q[sk.input_index[k]] = v
        t = sk.forward(q)
        return {b: t[i, :3, :3] for b, i in sk.bone_index.items()}

    w0 = world(rest)
    k_arm = w0["scapula"].T @ C                 # BVH thorax coordinates -> scene scapula
    k_fore = w0["humerus"].T @ C                # BVH upper arm coordinates -> scene humerus
    x_arm0 = w0["scapula"].T @ w0["humerus"]
    x_fore0 = w0["humerus"].T @ w0["radius"]
    arm, fore = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    for f in range(n):
        w = world({k: v[f] for k, v in angles.items()})
        arm[f] = k_arm.T @ (w["scapula"].T @ w["humerus"]) @ x_arm0.T @ k_arm
        fore[f] = k_fore.T @ (w["humerus"].T @ w["radius"]) @ x_fore0.T @ k_fore
    return arm, fore


def write_arm_clip(path, angles: dict, n: int, frame_time: float = 1 / 60, rng=None,
                   layout: str = "mixamo", collar=None, extra=None):
    """Write a BVH clip whose arm makes the scene angles ``angles``.

    layout 'mixamo': Hips -> Spine -> Spine2 -> mixamorig:RightShoulder -> RightArm ->
    RightForeArm -> RightHand (names prefixed 'mixamorig:'); 'collar': Hips -> Chest ->
    RightCollar -> RightShoulder -> RightElbow -> RightWrist. The root, spine and collar
    move too (random smooth rotations from ``rng``), which the relative rotations cancel.
    ``extra``: {column: value} overrides written into frame 0 (for bad-input tests).
    """
    import bvhio
    from bvhio.lib.Parser import writeJoint

    rng = rng or np.random.default_rng(0)
    arm, fore = arm_segment_rotations(angles, n)
    if layout == "mixamo":
        names = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine2",
                 "mixamorig:RightShoulder", "mixamorig:RightArm", "mixamorig:RightForeArm",
                 "mixamorig:RightHand"]
    else:
        names = ["Hips", "Abdomen", "Chest", "RightCollar", "RightShoulder", "RightElbow",
                 "RightWrist"]
    offsets = [(0, 95, 0), (0, 10, -1), (0, 25, 0), (-6, 9, 0.7), (-12.6, -0.3, -2.6),
               (-27.4, -1.0, -1.4), (-27.6, -0.7, 1.5)]
    joints = []
    for i, (name, off) in enumerate(zip(names, offsets)):
        j = bvhio.BvhJoint(name, off)
        j.Channels = (["Xposition", "Yposition", "Zposition"] if i == 0 else []) + ROT
        if joints:
            joints[-1].Children.append(j)
        joints.append(j)
    joints[-1].EndSite = bvhio.BvhJoint("end", (-8, 0, 0)).Offset
    # every joint's local rotation, frames (F, 3, 3)
    smooth = np.linspace(0, 1, n)
    local = []
    for i in range(len(names)):
        if i == 4:                                     # upper arm: relative to the thorax
            chest_to_collar = local[3] if collar is None else collar
            local.append(np.swapaxes(chest_to_collar, 1, 2) @ arm)
        elif i == 5:
            local.append(fore)
        else:
            r0, r1 = random_rotations(rng, 1)[0], random_rotations(rng, 1)[0]
            from muscle_ros.model.transforms import axis_angle_matrix
            # a smooth turn from r0 to r1
            w = r0.T @ r1
            ang = math.acos(max(-1.0, min(1.0, (np.trace(w) - 1) / 2)))
            ax = np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
            ax = ax / (np.linalg.norm(ax) or 1.0)
            local.append(r0 @ axis_angle_matrix(np.broadcast_to(ax, (n, 3)), ang * smooth))
    cols = [np.array([[1.0, 2.0, 3.0]] * n)]
    for r in local:
        cols.append(euler_zxy(r))
    motion = np.concatenate(cols, axis=1)
    lines = [" ".join(repr(float(v)) for v in row) for row in motion]
    if extra:
        row = lines[0].split()
        for col, value in extra.items():
            row[col] = value
        lines[0] = " ".join(row)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("HIERARCHY\n")
        writeJoint(fh, joints[0], 0, True, 12)
        fh.write(f"MOTION\nFrames: {n}\nFrame Time: {frame_time!r}\n")
        fh.write("\n".join(lines) + "\n")
    return Path(path)


def smooth_arm_angles(n: int, phase: float = 0.0) -> dict:
    """Scene angles (rad) over ``n`` frames, inside the joint limits and at least 20 deg
    from the shoulder's gimbal lock (abduction +-90 deg)."""
    t = np.linspace(0.0, 1.0, n) * 2 * math.pi + phase
    return {
        "shoulder_flexion": 0.9 + 1.4 * np.sin(t),
        "shoulder_abduction": 0.45 + 0.7 * np.sin(2 * t + 0.5),
        "shoulder_rotation": -0.2 + 1.0 * np.sin(3 * t + 1.0),
        "elbow_flexion": 1.1 + 1.0 * np.sin(t + 2.0),
        "forearm_pronation": 1.5 + 1.4 * np.cos(2 * t),
    }
