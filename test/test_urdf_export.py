"""``muscle-ros urdf``: a scene's skeleton as URDF, read back by muscle_ros.io.urdf with
the same forward kinematics; bone visuals for RViz's RobotModel. No ROS."""
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from muscle_ros.cli import main as cli
from muscle_ros.io.scene_file import load_scene_file, load_scene_text
from muscle_ros.io.urdf import skeleton_from_urdf
from muscle_ros.io.urdf_export import scene_urdf, skeleton_urdf
from muscle_ros.model.skeleton import Skeleton

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "config" / "arm.yaml"
ARM_URDF = REPO / "test" / "data" / "arm_3dof.urdf"


def same_forward_kinematics(a, b, rng, postures=200):
    """Largest difference of every bone's transform over random postures."""
    sa, sb = Skeleton(a), Skeleton(b)
    assert sa.input_joints == sb.input_joints
    worst = 0.0
    lo = np.where(np.isfinite(sa.input_lower), sa.input_lower, -3.0)
    hi = np.where(np.isfinite(sa.input_upper), sa.input_upper, 3.0)
    for _ in range(postures):
        q = rng.uniform(lo, hi)
        ta, tb = sa.forward(q), sb.forward(q)
        for name, i in sa.bone_index.items():
            worst = max(worst, float(np.abs(ta[i] - tb[sb.bone_index[name]]).max()))
    return worst


def test_bundled_skeleton_round_trips_with_the_same_kinematics(capsys):
    assert cli(["urdf"]) == 0
    text = capsys.readouterr().out
    spec = load_scene_file(BUNDLED)
    back = skeleton_from_urdf(text, "arm.urdf")
    # the scene frame 'world' is added as the root link, the root bone fixed to it
    assert back.bones[0] == "world" and set(back.bones) - {"world"} == set(spec.skeleton.bones)
    assert same_forward_kinematics(spec.skeleton, back, np.random.default_rng(0)) < 1e-12
    by = {j.name: j for j in back.joints}
    for j in spec.skeleton.joints:
        k = by[j.name]
        assert (k.type, k.parent, k.child) == (j.type, j.parent, j.child)
        if j.type != "fixed":
            assert np.abs(np.asarray(k.axis) - np.asarray(j.axis)).max() < 1e-15
            assert (k.lower, k.upper) == (j.lower, j.upper)


def test_a_urdf_with_rpy_mimic_prismatic_and_continuous_joints_round_trips():
    original = skeleton_from_urdf(ARM_URDF.read_text(), str(ARM_URDF))
    assert {j.type for j in original.joints} >= {"revolute", "continuous", "prismatic", "fixed"}
    assert any(j.mimic for j in original.joints)
    assert any(np.abs(j.rpy).max() > 0 for j in original.joints)
    back = skeleton_from_urdf(skeleton_urdf(original, "arm"), "back.urdf")
    assert back.bones == original.bones
    assert same_forward_kinematics(original, back, np.random.default_rng(1)) < 1e-12
    assert [(j.name, j.mimic, j.multiplier, j.offset) for j in back.joints] == \
        [(j.name, j.mimic, j.multiplier, j.offset) for j in original.joints]


def test_links_have_bone_visuals_and_urdf_limit_attributes():
    root = ET.fromstring(scene_urdf(BUNDLED))
    links = {l.get("name"): l for l in root.findall("link")}
    humerus = links["humerus"].find("visual")
    cyl = humerus.find("geometry/cylinder")
    # from the shoulder to the elbow joint's origin
    elbow = next(j for j in load_scene_file(BUNDLED).skeleton.joints if j.name == "elbow_flexion")
    assert float(cyl.get("length")) == pytest.approx(np.linalg.norm(elbow.xyz))
    assert links["hand"].find("visual/geometry/sphere") is not None
    for joint in root.findall("joint"):
        if joint.get("type") in ("revolute", "prismatic"):
            lim = joint.find("limit")
            assert float(lim.get("effort")) > 0 and float(lim.get("velocity")) > 0


def test_scene_frame_equal_to_the_root_bone_adds_no_link():
    text = """
        frame_id: torso
        skeleton:
          bones: [torso, arm]
          joints:
            - {name: j, type: revolute, parent: torso, child: arm, axis: [0, 1, 0]}
        muscles:
          - name: m
            nodes:
              - {position: [0, 0, 0], bone: torso}
              - {position: [0, 0, -0.1], bones: {torso: 1, arm: 1}}
              - {position: [0, 0, -0.2], bone: arm}
    """
    spec = load_scene_text(text)
    urdf = scene_urdf(spec)
    back = skeleton_from_urdf(urdf)
    assert back.bones == ["torso", "arm"]
    (j,) = back.joints
    assert j.type == "continuous"           # a revolute joint without limits
    assert "revolute without limits" in urdf


def test_urdf_of_a_bad_scene_is_an_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("skeleton: {bones: [a]}\nmuscles: []\n")
    assert cli(["urdf", str(bad)]) == 1
    assert "bad.yaml" in capsys.readouterr().err


def test_the_exported_urdf_as_robot_description_moves_the_muscles_the_same():
    """The worked example: the bundled scene on its own exported URDF (as the node takes
    it from robot_description) gives the muscle lengths of the scene itself."""
    from muscle_ros.ros.robot_description import with_skeleton
    from muscle_ros.scene import Scene
    pytest.importorskip("rclpy")
    spec = load_scene_file(BUNDLED)
    on_urdf = with_skeleton(spec, skeleton_from_urdf(scene_urdf(BUNDLED), "arm.urdf"))
    assert on_urdf.frame_id == "world"
    a, b = Scene(spec), Scene(on_urdf)
    pose = {"shoulder_flexion": 0.6, "shoulder_abduction": 0.4, "shoulder_rotation": -0.3,
            "elbow_flexion": 1.2, "forearm_pronation": 1.0}
    ra, rb = a.update(pose, 0.0, meshes=False), b.update(pose, 0.0, meshes=False)
    assert max(abs(x.length - y.length) for x, y in zip(ra, rb)) < 1e-12
