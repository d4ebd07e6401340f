"""BVH clips (muscle_ros.io.bvh), the chain decompositions (io.joint_angles) and joint
maps (io.joint_map): conventions checked against bvhio, exactness, continuity, gimbal
lock, and every bad input as a clear error naming the file and the place. No ROS."""
import math
import textwrap

import numpy as np
import pytest

from mocap_helpers import (BUNDLED, COLLAR_MAP, MIXAMO_MAP, SAMPLE_CLIP, smooth_arm_angles,
                           write_arm_clip)
from muscle_ros.io import joint_angles as ja
from muscle_ros.io.bvh import BvhError, read_bvh
from muscle_ros.io.joint_map import JointMapError, load_joint_map, map_clip
from muscle_ros.io.mocap import clip_joint_states
from muscle_ros.io.scene_file import load_scene_file
from muscle_ros.model.transforms import axis_angle_matrix

needs_sample = pytest.mark.skipif(not SAMPLE_CLIP.is_file(),
                                  reason=f"sample clip not found at {SAMPLE_CLIP}")

def quat_matrix(q) -> np.ndarray:
    """Rotation matrix of a quaternion with attributes w, x, y, z."""
    w, x, y, z = float(q.w), float(q.x), float(q.y), float(q.z)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def shoulder_axes():
    spec = load_scene_file(BUNDLED).skeleton
    by = {j.name: j for j in spec.joints}
    axes = [np.asarray(by[n].axis) for n in ("shoulder_flexion", "shoulder_abduction",
                                              "shoulder_rotation")]
    lim = [(by[n].lower, by[n].upper) for n in ("shoulder_flexion", "shoulder_abduction",
                                                 "shoulder_rotation")]
    return np.array(axes), lim


# ----------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------
@needs_sample
def test_sample_clip_rotations_match_bvhio():
    """Our float64 channel reading gives the rotations bvhio's own (float32) reader gives."""
    import bvhio
    clip = read_bvh(SAMPLE_CLIP)
    assert clip.n_frames == 69 and clip.frame_time == pytest.approx(0.0333333)
    ref = {j[0].Name: j[0] for j in bvhio.readAsBvh(str(SAMPLE_CLIP)).Root.layout()}
    for name in ("mixamorig:RightShoulder", "mixamorig:RightArm", "mixamorig:RightForeArm"):
        ours = clip.local_rotations(clip.index[name])
        theirs = np.array([quat_matrix(k.Rotation) for k in ref[name].Keyframes])
        assert np.abs(ours - theirs).max() < 1e-6, name


def test_relative_rotation_is_the_chain_product(tmp_path):
    rng = np.random.default_rng(3)
    path = write_arm_clip(tmp_path / "c.bvh", smooth_arm_angles(20), 20, rng=rng)
    clip = read_bvh(path)
    i = clip.index
    a, b, c = (i["mixamorig:Spine2"], i["mixamorig:RightShoulder"], i["mixamorig:RightArm"])
    rel = clip.relative_rotations(c, a)
    assert np.abs(rel - clip.local_rotations(b) @ clip.local_rotations(c)).max() < 1e-15
    with pytest.raises(ValueError, match="not an ancestor"):
        clip.relative_rotations(a, c)


def _clip_text(frames=("0 0 0 10 20 30 1 2 3",), channels="Zrotation Xrotation Yrotation",
               count=None):
    body = "\n".join(frames)
    return textwrap.dedent(f"""\
        HIERARCHY
        ROOT Hips
        {{
          OFFSET 0 0 0
          CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
          JOINT Arm
          {{
            OFFSET -10 0 0
            CHANNELS {len(channels.split())} {channels}
            End Site
            {{
              OFFSET -5 0 0
            }}
          }}
        }}
        MOTION
        Frames: {len(frames) if count is None else count}
        Frame Time: 0.04
        """) + body + "\n"


@pytest.mark.parametrize("text, line, message", [
    (_clip_text(frames=("0 0 0 10 20 30 1 2",)), 19, "frame 0: 8 numbers, the hierarchy's "
     "channels need 9 (missing or extra channel values)"),
    (_clip_text(frames=("0 0 0 10 20 30 1 2 3", "0 0 0 10 nan 30 1 2 3")), 20,
     "frame 1: joint 'Hips' channel Xrotation (column 5): 'nan' is not a finite number"),
    (_clip_text(frames=("0 0 0 10 20 30 1 inf 3",)), 19,
     "frame 0: joint 'Arm' channel Xrotation (column 8): 'inf' is not a finite number"),
    (_clip_text(frames=("0 0 0 10 20 30 1 x 3",)), 19,
     "joint 'Arm' channel Xrotation (column 8): 'x' is not a number"),
    (_clip_text(count=3), None, "truncated: 'Frames: 3' announced, 1 frame line(s) found"),
    (_clip_text(frames=("0 0 0 10 20 30 1 2 3", "0 0 0 10 20 30 1 2 3")).replace(
        "Frames: 2", "Frames: 1"), 20, "'Frames: 1' announced but the file has 2"),
    (_clip_text(channels="Zrotation Xrotation Wrotation"), None,
     "joint 'Arm': unknown channel 'Wrotation'"),
    (_clip_text().replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), 9,
     "hierarchy: Channel count mismatch"),
    (_clip_text().split("MOTION")[0], None, "no 'MOTION' line"),
    (_clip_text().replace("Frame Time: 0.04", "Frame Time: -1"), 18,
     "'Frame Time: -1': expected a positive number"),
    (_clip_text().replace("HIERARCHY", "HIERARCHX"), 1, "expected 'HIERARCHY'"),
    ("", None, "expected 'HIERARCHY'"),
])
def test_bad_clips_name_the_file_and_the_line(tmp_path, text, line, message):
    path = tmp_path / "bad.bvh"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(BvhError) as err:
        read_bvh(path)
    assert message in str(err.value)
    assert str(err.value).startswith(str(path) + (f":{line}:" if line else ":"))


def test_a_clip_cut_inside_the_hierarchy_is_an_error_not_a_hang(tmp_path):
    """bvhio's line reader loops forever at the end of a file; we check first."""
    path = tmp_path / "cut.bvh"
    path.write_text(_clip_text()[:120], encoding="utf-8")
    with pytest.raises(BvhError, match="no 'MOTION' line"):
        read_bvh(path)


def test_a_well_formed_small_clip_reads(tmp_path):
    path = tmp_path / "ok.bvh"
    path.write_text(_clip_text(channels="Zrotation Xrotation"), encoding="utf-8")
    text = path.read_text().replace("1 2 3", "1 2")
    path.write_text(text)
    clip = read_bvh(path)
    assert clip.names == ["Hips", "Arm"] and clip.channels[1] == ["Zrotation", "Xrotation"]
    r = clip.local_rotations(1)[0]
    expect = axis_angle_matrix([0, 0, 1], math.radians(1)) @ \
        axis_angle_matrix([1, 0, 0], math.radians(2))
    assert np.abs(r - expect).max() < 1e-15


# ----------------------------------------------------------------------------
# Decompositions
# ----------------------------------------------------------------------------
def test_three_axis_decomposition_is_exact_and_continuous_on_the_shoulder():
    axes, lim = shoulder_axes()
    n = 400
    ang = smooth_arm_angles(n)
    truth = np.stack([ang["shoulder_flexion"], ang["shoulder_abduction"],
                      ang["shoulder_rotation"]], axis=1)
    out, near, locked = ja.three_axis_angles(ja.chain_rotation(axes, truth), axes, lim)
    assert np.abs(out - truth).max() < 1e-12
    assert not near.any() and not locked.any()


def test_three_axis_angles_unwrap_past_pi():
    """A continuous joint turning more than a full turn stays continuous."""
    axes = np.eye(3)[[2, 1, 0]]                       # z, y, x
    n = 300
    truth = np.stack([np.linspace(0, 9.0, n), 0.3 * np.sin(np.linspace(0, 6, n)),
                      np.linspace(0.5, -7.0, n)], axis=1)
    out, _, _ = ja.three_axis_angles(ja.chain_rotation(axes, truth), axes)
    assert np.abs(out - truth).max() < 1e-10
    assert np.abs(np.diff(out, axis=0)).max() < 0.1


def test_gimbal_lock_is_detected_and_the_convention_holds():
    axes = np.eye(3)[[2, 1, 0]]                       # z-y-x: locked at y = +-90 deg
    n = 101
    a2 = np.linspace(math.pi / 2 - 0.2, math.pi / 2 + 0.2, n)
    a2[50] = math.pi / 2                              # exactly locked in frame 50
    truth = np.stack([np.full(n, 0.4), a2, np.full(n, -0.3)], axis=1)
    rot = ja.chain_rotation(axes, truth)
    out, near, locked = ja.three_axis_angles(rot, axes, warn_deg=2.0)
    # the reported frames are those within 2 deg of the lock
    expect = np.abs(a2 - math.pi / 2) < math.radians(2.0) + 1e-12
    assert np.array_equal(near, expect)
    assert np.flatnonzero(locked).tolist() == [50]
    # every frame still reproduces its rotation, the locked one by the convention:
    # the first angle keeps the previous frame's value
    assert np.abs(ja.chain_rotation(axes, out) - rot).max() < 1e-9
    assert out[50, 0] == out[49, 0]
    # away from the lock the angles are the true ones
    far = ~near
    assert np.abs(out[far] - truth[far]).max() < 1e-9


def test_two_axis_projection_is_exact_for_rotations_the_chain_makes():
    spec = load_scene_file(BUNDLED).skeleton
    by = {j.name: j for j in spec.joints}
    axes = np.array([by["elbow_flexion"].axis, by["forearm_pronation"].axis])
    n = 300
    ang = smooth_arm_angles(n)
    truth = np.stack([ang["elbow_flexion"], ang["forearm_pronation"]], axis=1)
    out, near, bad = ja.two_axis_angles(ja.chain_rotation(axes, truth), axes,
                                        [(0, 2.2689), (0, 3.1416)])
    assert np.abs(out - truth).max() < 1e-12 and not near.any() and not bad.any()
    # a carrying-angle deviation the chain cannot make: the long axis still follows the
    # elbow's projection, and the result is the nearest the chain gets
    tilt = axis_angle_matrix(axes[0] @ np.eye(3) * 0 + np.cross(axes[0], axes[1]) /
                             np.linalg.norm(np.cross(axes[0], axes[1])), 0.05)
    out2, _, _ = ja.two_axis_angles(ja.chain_rotation(axes, truth) @ tilt, axes)
    assert np.abs(out2 - truth).max() < 0.1


def test_twist_angle_of_a_half_turn():
    axis = np.array([0.0, 0.6, 0.8])
    for angle in (math.pi - 1e-9, -math.pi + 1e-9, math.pi):
        r = axis_angle_matrix(axis, angle)[None]
        assert abs(math.remainder(ja.twist_angles(r, axis)[0] - angle, 2 * math.pi)) < 1e-7


# ----------------------------------------------------------------------------
# Maps
# ----------------------------------------------------------------------------
def test_round_trip_angles_to_bvh_to_angles(tmp_path):
    """Scene angles -> a BVH (segments moved as the scene's kinematics says, the root,
    spine and collar moving too) -> the map -> the same angles, far from gimbal lock."""
    n = 240
    ang = smooth_arm_angles(n, phase=0.3)
    for layout, map_path in (("mixamo", MIXAMO_MAP), ("collar", COLLAR_MAP)):
        path = write_arm_clip(tmp_path / f"{layout}.bvh", ang, n, layout=layout,
                              rng=np.random.default_rng(7))
        out = clip_joint_states(path, map_path)
        assert out.names == ["shoulder_flexion", "shoulder_abduction", "shoulder_rotation",
                             "elbow_flexion", "forearm_pronation"]
        err = max(np.abs(out.positions[:, out.names.index(k)] - v).max()
                  for k, v in ang.items())
        assert err < 1e-6, (layout, err)
        assert out.warnings == []


def test_bvhio_written_clip_round_trips_to_its_precision(tmp_path):
    """A clip written entirely by bvhio (single-precision quaternions inside) reads back
    the same rotations to bvhio's precision: our channel convention is its convention."""
    import bvhio
    from bvhio import Pose
    quat = type(Pose().Rotation)               # bvhio's quaternion type (PyGLM's)
    rng = np.random.default_rng(5)
    n = 30
    rot = ["Zrotation", "Xrotation", "Yrotation"]
    root = bvhio.BvhJoint("Hips", (0, 90, 0))
    root.Channels = ["Xposition", "Yposition", "Zposition"] + rot
    arm = bvhio.BvhJoint("RightArm", (-15, 0, 0))
    arm.Channels = rot
    arm.EndSite = bvhio.BvhJoint("end", (-25, 0, 0)).Offset
    root.Children = [arm]
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    truth = axis_angle_matrix(axis, rng.uniform(-2.5, 2.5, n))
    q = ja.quaternions(truth)
    root.Keyframes = [Pose(root.Offset, quat()) for _ in range(n)]
    arm.Keyframes = [Pose(arm.Offset, quat(*map(float, qq))) for qq in q]
    path = tmp_path / "bvhio.bvh"
    bvhio.writeBvh(str(path), bvhio.BvhContainer(root, n, 1 / 30))
    clip = read_bvh(path)
    assert np.abs(clip.local_rotations(1) - truth).max() < 2e-6


@needs_sample
def test_the_sample_clip_maps_to_a_plausible_relaxed_arm():
    """The Mixamo sample (a figure standing, arms down): shoulder near the body,
    forearm in the neutral (thumb-forward) position, elbow slightly bent."""
    out = clip_joint_states(SAMPLE_CLIP, MIXAMO_MAP)
    deg = dict(zip(out.names, np.degrees(out.positions).T))
    assert np.isfinite(out.positions).all() and out.positions.shape == (69, 5)
    assert np.abs(deg["shoulder_abduction"]).max() < 25
    assert np.abs(deg["forearm_pronation"] - 90).max() < 10
    assert 5 < deg["elbow_flexion"].min() and deg["elbow_flexion"].max() < 40
    assert out.warnings == []
    # continuous: no frame-to-frame jump larger than 5 deg in a clip at 30 Hz
    assert np.abs(np.diff(np.degrees(out.positions), axis=0)).max() < 5


def _shoulder_lock_distance(abduction):
    """Degrees between the bundled shoulder's flexion axis and its rotation axis carried
    by ``abduction`` (rad): 0 would be the gimbal lock."""
    joints = {j.name: j for j in load_scene_file(BUNDLED).skeleton.joints}
    n1, n2, n3 = (joints[k].axis / np.linalg.norm(joints[k].axis) for k in
                  ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation"))
    return np.array([math.degrees(math.acos(min(1.0, abs(float(
        (axis_angle_matrix(n2, a) @ n3) @ n1))))) for a in np.atleast_1d(abduction)])


def test_passing_near_the_shoulder_gimbal_lock_is_reported_with_frames(tmp_path):
    """The scene's shoulder comes nearest its gimbal lock (flexion and rotation axes
    lined up) at 92.6 deg abduction, 3.1 deg from it (both axes are tilted, arm26's
    flexion axis and MoBL's humeral axis); the T-pose (90 deg) is 4.0 deg from it. A
    clip raising the arm through there is reported with its frames (those within 5 deg
    of the lock), and still converted exactly."""
    n = 56
    ang = {k: np.zeros(n) for k in smooth_arm_angles(1)}
    ang["shoulder_abduction"] = np.linspace(1.2, 1.75, n)
    ang["shoulder_flexion"] = np.full(n, 0.3)
    ang["shoulder_rotation"] = np.full(n, 0.2)
    ang["forearm_pronation"] = np.full(n, 1.0)
    ang["elbow_flexion"] = np.full(n, 0.5)
    path = write_arm_clip(tmp_path / "t.bvh", ang, n)
    out = clip_joint_states(path, MIXAMO_MAP)
    (label,) = out.near_lock
    assert "shoulder_flexion, shoulder_abduction, shoulder_rotation" in label
    frames = out.near_lock[label]
    distance = _shoulder_lock_distance(ang["shoulder_abduction"])
    assert 3.0 < distance.min() < 3.2
    expect = np.flatnonzero(distance < 5.0)
    assert len(expect) > 10
    assert abs(len(frames) - len(expect)) <= 1 and set(frames) >= set(expect[1:-1])
    (warning,) = [w for w in out.warnings if "gimbal lock" in w]
    assert f"frames {frames[0]}-{frames[-1]}" in warning and "convention" in warning
    assert not out.locked                          # never exactly locked: still exact
    err = max(np.abs(out.positions[:, out.names.index(k)] - v).max() for k, v in ang.items())
    assert err < 1e-9


def _write_map(tmp_path, text):
    p = tmp_path / "map.yaml"
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


GOOD_MAP = """\
    axes: {x: +Z, y: +X, z: +Y}
    rest: {shoulder_abduction: 1.5708, forearm_pronation: 1.5708}
    groups:
      - joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation]
        segment: RightArm
        relative_to_parent_of: RightShoulder
      - joints: [elbow_flexion, forearm_pronation]
        segment: RightForeArm
        relative_to: RightArm
    """


@pytest.mark.parametrize("change, place, message", [
    (("shoulder_rotation]", "shoulder_rotaton]"), "groups[0].joints[2]",
     "'shoulder_rotaton' is no joint of the scene; did you mean 'shoulder_rotation'?"),
    (("segment: RightForeArm", "segment: RightForArm"), "groups[1].segment",
     "'RightForArm' is no joint of the BVH clip"),
    (("relative_to: RightArm", "relative_to: LeftArm"), "groups[1].relative_to",
     "'LeftArm' is no joint of the BVH clip"),
    (("forearm_pronation: 1.5708}", "forearm_pronaton: 1.5708}"), "rest.forearm_pronaton",
     "is not a joint the scene drives"),
    (("relative_to: RightArm", "relative_to: RightHand"), "groups[1]", "is not an ancestor"),
    (("[elbow_flexion, forearm_pronation]", "[forearm_pronation, elbow_flexion]"),
     "groups[1].joints[1]", "does not follow 'forearm_pronation'"),
    (("[elbow_flexion, forearm_pronation]", "[elbow_flexion, shoulder_flexion]"),
     "groups[1].joints[1]", "'shoulder_flexion' is in groups[0] already"),
    (("y: +X", "y: +Z"), "axes", "not a right-handed rotation"),
    (("y: +X", "y: +Q"), "axes.y", "'+Q' is not a BVH axis"),
    (("segment: RightArm\n", "segmnt: RightArm\n"), "groups[0].segmnt", "unknown key"),
])
def test_bad_maps_name_the_file_and_the_place(tmp_path, change, place, message):
    path = write_arm_clip(tmp_path / "c.bvh", smooth_arm_angles(5), 5)
    bad = textwrap.dedent(GOOD_MAP).replace(*change)
    assert bad != textwrap.dedent(GOOD_MAP)
    map_path = tmp_path / "map.yaml"
    map_path.write_text(bad, encoding="utf-8")
    with pytest.raises(JointMapError) as err:
        map_clip(read_bvh(path), load_joint_map(map_path), load_scene_file(BUNDLED))
    assert str(err.value).startswith(f"{map_path}: {place}: ")
    assert message in str(err.value)


def test_the_good_map_text_works(tmp_path):
    path = write_arm_clip(tmp_path / "c.bvh", smooth_arm_angles(5), 5)
    out = map_clip(read_bvh(path), load_joint_map(_write_map(tmp_path, GOOD_MAP)),
                   load_scene_file(BUNDLED))
    assert out.positions.shape == (5, 5)


def test_a_map_for_the_wrong_rest_pose_warns(tmp_path):
    path = write_arm_clip(tmp_path / "c.bvh", smooth_arm_angles(5), 5)
    text = textwrap.dedent(GOOD_MAP).replace("shoulder_abduction: 1.5708",
                                             "shoulder_abduction: 0.0")
    out = map_clip(read_bvh(path), load_joint_map(_write_map(tmp_path, text)),
                   load_scene_file(BUNDLED))
    assert any("is 'rest' right for this clip" in w for w in out.warnings)


def test_map_yaml_syntax_error_names_the_line(tmp_path):
    with pytest.raises(JointMapError, match=r"map.yaml: line 2: not valid YAML"):
        load_joint_map(_write_map(tmp_path, "axes: {x: +Z\ngroups: [\n"))


def test_a_chain_with_a_fixed_joint_between_its_joints(tmp_path):
    """A URDF-style chain: elbow -> fixed mount turned 90 deg -> pronation. The angles
    still come back exactly (the fixed joint turns the later axis)."""
    import yaml
    from muscle_ros.io.scene_file import load_scene_text
    doc = yaml.safe_load(BUNDLED.read_text())
    joints = doc["skeleton"]["joints"]
    doc["skeleton"]["bones"].append("mount")
    k = next(i for i, j in enumerate(joints) if j["name"] == "forearm_pronation")
    pron = joints[k]
    pron["parent"] = "mount"
    joints.insert(k, {"name": "mount_joint", "type": "fixed", "parent": "ulna",
                      "child": "mount", "origin": {"xyz": pron["origin"]["xyz"],
                                                   "rpy": [0.0, 0.0, 1.5707963267948966]}})
    # the same axis in the world at rest, written in the turned mount frame
    ax = np.asarray(pron["axis"])
    pron["axis"] = [float(ax[1]), float(-ax[0]), float(ax[2])]
    pron["origin"] = {"xyz": [0.0, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]}
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(doc, sort_keys=False))
    spec = load_scene_text(scene.read_text(), str(BUNDLED.parent))
    n = 40
    ang = smooth_arm_angles(n)
    clip = write_arm_clip(tmp_path / "c.bvh", ang, n)        # written with the bundled scene
    out = map_clip(read_bvh(clip), load_joint_map(MIXAMO_MAP), spec)
    err = max(np.abs(out.positions[:, out.names.index(k)] - v).max() for k, v in ang.items())
    assert err < 1e-9
