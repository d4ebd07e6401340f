"""Tests of muscle_ros.io.urdf (URDF -> SkeletonSpec) and of URDF skeletons in scene files.

No ROS needed. ARM_URDF below is a right human arm (3-DOF shoulder, elbow, pronation,
a fixed hand mount, coupled fingers, a prismatic/continuous test rig); the same text is
test/data/arm_3dof.urdf, which other test modules read (test/ is not a package), and
test_arm_data_file_is_the_arm_urdf_constant keeps the two identical.
"""
import math
import pathlib
import textwrap

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from muscle_ros.io.urdf import UrdfError, skeleton_from_urdf
from muscle_ros.model.errors import SceneError
from muscle_ros.io.scene_file import load_scene_file, load_scene_text
from muscle_ros.model.spec import JointSpec, SkeletonSpec

DATA = pathlib.Path(__file__).resolve().parent / "data"
ARM_FILE = DATA / "arm_3dof.urdf"

# Identical to test/data/arm_3dof.urdf (the chain is documented in its header comment).
ARM_URDF = """<?xml version="1.0"?>
<!--
  arm_3dof.urdf: a right human arm for the muscle_ros tests (test/test_urdf.py keeps
  an identical copy as ARM_URDF; forward-kinematics tests use the chain below).

  Kinematic chain, parent -> child, joint type, origin (xyz in m, rpy in rad, of the
  child frame in the parent frame at q = 0), axis (in the child frame, as written;
  the parser normalises it), limits (rad, or m for prismatic):

  torso (root)
    shoulder_flexion    revolute   torso -> shoulder_flexion_link
                        xyz 0.02 -0.18 0.45   rpy 0 0 -0.2      axis 0 1 0      [-1.05, 3.14]
    shoulder_abduction  revolute   shoulder_flexion_link -> shoulder_abduction_link
                        xyz 0 0 0             rpy 0 0 0         axis 1 0 0      [-0.35, 2.8]
    shoulder_rotation   revolute   shoulder_abduction_link -> upper_arm   (no origin: zero)
                        xyz 0 0 0             rpy 0 0 0         axis 0 0 1      [-1.2, 1.4]
    elbow               revolute   upper_arm -> forearm   (rpy: carrying angle)
                        xyz 0 0.005 -0.302    rpy 0.21 0 0      axis 0 1 0      [0, 2.6]
    forearm_pronation   revolute   forearm -> wrist_link   (oblique, unnormalised axis)
                        xyz 0.012 0 -0.255    rpy 0 0 0         axis 0.1 0 -1   [-1.4, 1.6]
    hand_mount          fixed      wrist_link -> hand
                        xyz 0 0 -0.045        rpy 1.5707963267948966 0 0.3
    index_finger        revolute   hand -> index_link
                        xyz 0 0.025 -0.08     rpy 0 0 0         axis 0 1 0      [0, 1.6]
    middle_finger       revolute   hand -> middle_link,  mimic index_finger (x0.9, +0.05)
                        xyz 0 0 -0.085        rpy 0 0 0         axis 0 1 0      [0, 1.6]
    slider              prismatic  torso -> slider_link   (a test link, not anatomy)
                        xyz 0.1 0.05 0.2      rpy 0 -0.3 0      axis 0 0 1      [-0.05, 0.05]
    slider_spin         continuous slider_link -> spinner_link
                        xyz 0 0 0.03          rpy 0 0 0         axis 0 0 1      (no limits)

  shoulder_flexion_link and shoulder_abduction_link are zero-length links: the three
  shoulder joints share one centre and together make a 3-DOF ball joint.
  Links in document order: torso, shoulder_flexion_link, shoulder_abduction_link,
  upper_arm, forearm, wrist_link, hand, index_link, middle_link, slider_link, spinner_link.
  The visual, collision, inertial, material, transmission and gazebo elements are
  there to be ignored (the meshes do not exist).
-->
<robot name="human_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">

  <material name="skin">
    <color rgba="0.9 0.75 0.65 1.0"/>
  </material>

  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="1.0" ixy="0" ixz="0" iyy="1.0" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry>
        <box size="0.3 0.4 0.5"/>
      </geometry>
      <material name="skin"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry>
        <box size="0.3 0.4 0.5"/>
      </geometry>
    </collision>
  </link>

  <!-- 3-DOF shoulder: three revolute joints about y, x, z through one point -->
  <joint name="shoulder_flexion" type="revolute">
    <parent link="torso"/>
    <child link="shoulder_flexion_link"/>
    <origin xyz="0.02 -0.18 0.45" rpy="0 0 -0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.05" upper="3.14" effort="80" velocity="3"/>
    <dynamics damping="0.5" friction="0.1"/>
  </joint>

  <link name="shoulder_flexion_link"/>

  <joint name="shoulder_abduction" type="revolute">
    <parent link="shoulder_flexion_link"/>
    <child link="shoulder_abduction_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="2.8" effort="80" velocity="3"/>
  </joint>

  <link name="shoulder_abduction_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <joint name="shoulder_rotation" type="revolute">
    <parent link="shoulder_abduction_link"/>
    <child link="upper_arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.4" effort="40" velocity="3"/>
    <safety_controller soft_lower_limit="-1.1" soft_upper_limit="1.3" k_position="10" k_velocity="1"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://muscle_ros/meshes/humerus.stl" scale="0.001 0.001 0.001"/>
      </geometry>
      <material name="skin"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.30"/>
      </geometry>
    </collision>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0.005 -0.302" rpy="0.21 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.6" effort="60" velocity="4"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://muscle_ros/meshes/radius_ulna.dae"/>
      </geometry>
    </visual>
    <collision>
      <geometry>
        <capsule radius="0.035" length="0.25"/>
      </geometry>
    </collision>
  </link>

  <joint name="forearm_pronation" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_link"/>
    <origin xyz="0.012 0 -0.255"/>
    <axis xyz="0.1 0 -1"/>
    <limit lower="-1.4" upper="1.6" effort="10" velocity="5"/>
  </joint>

  <link name="wrist_link"/>

  <joint name="hand_mount" type="fixed">
    <parent link="wrist_link"/>
    <child link="hand"/>
    <origin xyz="0 0 -0.045" rpy="1.5707963267948966 0 0.3"/>
  </joint>

  <link name="hand">
    <inertial>
      <mass value="0.4"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0002"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://muscle_ros/meshes/hand.obj"/>
      </geometry>
    </visual>
  </link>

  <joint name="index_finger" type="revolute">
    <parent link="hand"/>
    <child link="index_link"/>
    <origin xyz="0 0.025 -0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.6" effort="2" velocity="6"/>
  </joint>

  <link name="index_link"/>

  <!-- coupled fingers: middle_finger = 0.9 * index_finger + 0.05 -->
  <joint name="middle_finger" type="revolute">
    <parent link="hand"/>
    <child link="middle_link"/>
    <origin xyz="0 0 -0.085" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.6" effort="2" velocity="6"/>
    <mimic joint="index_finger" multiplier="0.9" offset="0.05"/>
  </joint>

  <link name="middle_link"/>

  <!-- a test rig on the torso: the joints come before their links on purpose -->
  <joint name="slider" type="prismatic">
    <parent link="torso"/>
    <child link="slider_link"/>
    <origin xyz="0.1 0.05 0.2" rpy="0 -0.3 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.05" upper="0.05" effort="100" velocity="0.2"/>
  </joint>

  <joint name="slider_spin" type="continuous">
    <parent link="slider_link"/>
    <child link="spinner_link"/>
    <origin xyz="0 0 0.03"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="10"/>
  </joint>

  <link name="slider_link">
    <visual>
      <geometry>
        <sphere radius="0.01"/>
      </geometry>
    </visual>
  </link>

  <link name="spinner_link"/>

  <transmission name="elbow_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="elbow_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>

  <gazebo reference="upper_arm">
    <material>Gazebo/Grey</material>
  </gazebo>
  <gazebo>
    <plugin name="joint_state" filename="libgazebo_ros_joint_state_publisher.so">
      <joint_name>elbow</joint_name>
    </plugin>
  </gazebo>

</robot>
"""


def _robot(body: str, name: str = "r") -> str:
    """A URDF document with ``body`` inside ``<robot name=...>``, one element per line."""
    return f'<robot name="{name}">\n{textwrap.dedent(body).strip()}\n</robot>\n'


def _arm() -> SkeletonSpec:
    return skeleton_from_urdf(ARM_FILE.read_text(encoding="utf-8"), source="arm_3dof.urdf")


# ----------------------------------------------------------------------------
# (1) A small document, every attribute
# ----------------------------------------------------------------------------
def test_two_links_every_attribute_round_trips():
    spec = skeleton_from_urdf(_robot("""
        <link name="base"/>
        <link name="arm"/>
        <joint name="hinge" type="revolute">
          <parent link="base"/>
          <child link="arm"/>
          <origin xyz="0.1 -0.2  3e-1" rpy="  0.4	-0.5
                   0.6 "/>
          <axis xyz="0 3 -4"/>
          <limit lower="-1.5" upper="+2.5E0" effort="10" velocity="2"/>
        </joint>
    """, name="pair"))
    assert isinstance(spec, SkeletonSpec)
    assert spec.bones == ["base", "arm"]
    assert spec.rest == {}
    assert spec.source == "urdf"
    (j,) = spec.joints
    assert isinstance(j, JointSpec)
    assert (j.name, j.type, j.parent, j.child) == ("hinge", "revolute", "base", "arm")
    np.testing.assert_array_equal(j.xyz, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(j.rpy, [0.4, -0.5, 0.6])
    np.testing.assert_allclose(j.axis, [0.0, 0.6, -0.8], rtol=0, atol=1e-15)
    assert math.isclose(np.linalg.norm(j.axis), 1.0, rel_tol=1e-15)
    assert (j.lower, j.upper) == (-1.5, 2.5)
    assert (j.mimic, j.multiplier, j.offset) == (None, 1.0, 0.0)
    for arr in (j.xyz, j.rpy, j.axis):
        assert arr.shape == (3,) and arr.dtype == float


def test_mimic_attributes_and_their_defaults():
    spec = skeleton_from_urdf(_robot("""
        <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
        <joint name="lead" type="continuous"><parent link="a"/><child link="b"/></joint>
        <joint name="follow" type="continuous"><parent link="b"/><child link="c"/>
          <mimic joint="lead" multiplier="-2.5" offset="0.125"/></joint>
        <joint name="plain" type="prismatic"><parent link="a"/><child link="d"/>
          <limit lower="0" upper="0.1" effort="1" velocity="1"/>
          <mimic joint="lead"/></joint>
    """))
    lead, follow, plain = spec.joints
    assert lead.mimic is None
    assert (follow.mimic, follow.multiplier, follow.offset) == ("lead", -2.5, 0.125)
    assert (plain.mimic, plain.multiplier, plain.offset) == ("lead", 1.0, 0.0)


def test_defaults_origin_axis_and_limits():
    spec = skeleton_from_urdf(_robot("""
        <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
        <joint name="rev" type="revolute"><parent link="a"/><child link="b"/>
          <limit effort="1" velocity="1"/></joint>
        <joint name="cont" type="continuous"><parent link="a"/><child link="c"/>
          <origin xyz="1 2 3"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
        <joint name="pris" type="prismatic"><parent link="a"/><child link="d"/>
          <origin rpy="0 0 1.5"/><limit upper="0.2" effort="1" velocity="1"/></joint>
        <joint name="fix" type="fixed"><parent link="a"/><child link="e"/>
          <axis xyz="0 0 0"/></joint>
    """))
    rev, cont, pris, fix = spec.joints
    for j in spec.joints:
        assert j.mimic is None and j.multiplier == 1.0 and j.offset == 0.0
    # no <origin>: zero; no <axis>: 1 0 0
    np.testing.assert_array_equal(rev.xyz, [0, 0, 0])
    np.testing.assert_array_equal(rev.rpy, [0, 0, 0])
    np.testing.assert_array_equal(rev.axis, [1, 0, 0])
    # URDF: lower and upper default to 0 for revolute and prismatic
    assert (rev.lower, rev.upper) == (0.0, 0.0)
    assert (pris.lower, pris.upper) == (0.0, 0.2)
    # an <origin> with only one of its attributes
    np.testing.assert_array_equal(cont.xyz, [1, 2, 3])
    np.testing.assert_array_equal(cont.rpy, [0, 0, 0])
    np.testing.assert_array_equal(pris.xyz, [0, 0, 0])
    np.testing.assert_array_equal(pris.rpy, [0, 0, 1.5])
    # continuous: no limits even if <limit> gives some; fixed: no limits, axis ignored
    assert (cont.lower, cont.upper) == (-math.inf, math.inf)
    assert (fix.lower, fix.upper) == (-math.inf, math.inf)
    np.testing.assert_array_equal(fix.axis, [1, 0, 0])


def test_single_link_without_joints_is_a_skeleton():
    spec = skeleton_from_urdf('<?xml version="1.0" encoding="UTF-8"?>\n<robot name="x">'
                              '<link name="only"/></robot>', source="x.urdf")
    assert spec.bones == ["only"] and spec.joints == [] and spec.source == "x.urdf"


def test_bytes_with_an_encoding_declaration():
    text = ('<?xml version="1.0" encoding="ISO-8859-1"?>'
            '<robot name="é"><link name="bône"/></robot>')
    assert skeleton_from_urdf(text.encode("iso-8859-1")).bones == ["bône"]


# ----------------------------------------------------------------------------
# (2) A real-world-style human arm
# ----------------------------------------------------------------------------
ARM_BONES = ["torso", "shoulder_flexion_link", "shoulder_abduction_link", "upper_arm", "forearm",
             "wrist_link", "hand", "index_link", "middle_link", "slider_link", "spinner_link"]

# name: (type, parent, child, xyz, rpy, axis as written, lower, upper)
ARM_JOINTS = {
    "shoulder_flexion": ("revolute", "torso", "shoulder_flexion_link",
                         [0.02, -0.18, 0.45], [0, 0, -0.2], [0, 1, 0], -1.05, 3.14),
    "shoulder_abduction": ("revolute", "shoulder_flexion_link", "shoulder_abduction_link",
                           [0, 0, 0], [0, 0, 0], [1, 0, 0], -0.35, 2.8),
    "shoulder_rotation": ("revolute", "shoulder_abduction_link", "upper_arm",
                          [0, 0, 0], [0, 0, 0], [0, 0, 1], -1.2, 1.4),
    "elbow": ("revolute", "upper_arm", "forearm",
              [0, 0.005, -0.302], [0.21, 0, 0], [0, 1, 0], 0.0, 2.6),
    "forearm_pronation": ("revolute", "forearm", "wrist_link",
                          [0.012, 0, -0.255], [0, 0, 0], [0.1, 0, -1], -1.4, 1.6),
    "hand_mount": ("fixed", "wrist_link", "hand",
                   [0, 0, -0.045], [math.pi / 2, 0, 0.3], [1, 0, 0], -math.inf, math.inf),
    "index_finger": ("revolute", "hand", "index_link",
                     [0, 0.025, -0.08], [0, 0, 0], [0, 1, 0], 0.0, 1.6),
    "middle_finger": ("revolute", "hand", "middle_link",
                      [0, 0, -0.085], [0, 0, 0], [0, 1, 0], 0.0, 1.6),
    "slider": ("prismatic", "torso", "slider_link",
               [0.1, 0.05, 0.2], [0, -0.3, 0], [0, 0, 1], -0.05, 0.05),
    "slider_spin": ("continuous", "slider_link", "spinner_link",
                    [0, 0, 0.03], [0, 0, 0], [0, 0, 1], -math.inf, math.inf),
}


def test_arm_data_file_is_the_arm_urdf_constant():
    assert ARM_FILE.read_text(encoding="utf-8") == ARM_URDF


def test_arm_bones_and_joints():
    spec = _arm()
    assert spec.source == "arm_3dof.urdf"
    assert spec.bones == ARM_BONES                       # document order
    assert [j.name for j in spec.joints] == list(ARM_JOINTS)   # <transmission><joint> ignored
    assert spec.rest == {}
    for j in spec.joints:
        jtype, parent, child, xyz, rpy, axis, lower, upper = ARM_JOINTS[j.name]
        assert (j.type, j.parent, j.child) == (jtype, parent, child), j.name
        np.testing.assert_allclose(j.xyz, xyz, rtol=0, atol=1e-15, err_msg=j.name)
        np.testing.assert_allclose(j.rpy, rpy, rtol=0, atol=1e-15, err_msg=j.name)
        axis = np.array(axis, float)
        np.testing.assert_allclose(j.axis, axis / np.linalg.norm(axis), rtol=0, atol=1e-15,
                                   err_msg=j.name)
        assert math.isclose(np.linalg.norm(j.axis), 1.0, rel_tol=1e-14), j.name
        assert (j.lower, j.upper) == (lower, upper), j.name


def test_arm_structure():
    spec = _arm()
    by_child = {j.child: j for j in spec.joints}
    assert set(by_child) == set(ARM_BONES) - {"torso"}    # torso is the one root
    # the shoulder is one centre: three joints, two zero-length links between them
    chain, bone = [], "upper_arm"
    while bone in by_child:
        chain.append(by_child[bone].name)
        bone = by_child[bone].parent
    assert chain[::-1] == ["shoulder_flexion", "shoulder_abduction", "shoulder_rotation"]
    for bone in ("shoulder_abduction_link", "upper_arm"):
        np.testing.assert_array_equal(by_child[bone].xyz, [0, 0, 0])
    axes = {j.name: j.axis for j in spec.joints}
    np.testing.assert_array_equal(axes["shoulder_flexion"], [0, 1, 0])     # about y
    np.testing.assert_array_equal(axes["shoulder_abduction"], [1, 0, 0])   # about x
    np.testing.assert_array_equal(axes["shoulder_rotation"], [0, 0, 1])    # about z
    # the pronation axis is written unnormalised
    np.testing.assert_allclose(axes["forearm_pronation"], np.array([0.1, 0, -1]) / math.sqrt(1.01))
    middle = next(j for j in spec.joints if j.name == "middle_finger")
    assert (middle.mimic, middle.multiplier, middle.offset) == ("index_finger", 0.9, 0.05)
    assert [j.name for j in spec.joints if j.mimic] == ["middle_finger"]


# ----------------------------------------------------------------------------
# (3) Every error names its element
# ----------------------------------------------------------------------------
ONE_JOINT = """
    <link name="base"/>
    <link name="arm"/>
    <joint name="j" type="revolute">
      <parent link="base"/>
      <child link="arm"/>
      {extra}
    </joint>
"""
LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def _joint(extra=LIMIT, **subst):
    body = ONE_JOINT.replace("{extra}", extra)
    for old, new in subst.items():
        body = body.replace(old.replace("_", " "), new)
    return _robot(body)


ERRORS = [
    # id, document, expected fragments of the message, expected line (None: no line)
    ("malformed_xml", '<robot name="r">\n<link name="a">\n</robot>',
     ["malformed XML", "mismatched tag"], 3),
    ("not_xml", "robot: yes", ["malformed XML", "syntax error"], 1),
    ("empty", "   \n", ["empty document", "<robot>"], None),
    ("not_str", None, ["expected URDF text", "NoneType"], None),
    ("not_robot_root", '<sdf version="1.9"><model name="m"/></sdf>',
     ["expected a <robot> root element, found <sdf>"], 1),
    ("robot_without_name", '<robot>\n<link name="a"/>\n</robot>',
     ["<robot>: missing attribute 'name'"], 1),
    ("robot_empty_name", '<robot name=" "><link name="a"/></robot>',
     ["<robot>: attribute 'name' is empty"], 1),
    ("no_links", '<robot name="r"></robot>', ["<robot name='r'> has no <link> elements"], 1),
    ("link_without_name", _robot('<link name="a"/>\n<link/>'),
     ["<link> #2: missing attribute 'name'"], 3),
    ("joint_without_name", _joint(extra=LIMIT, **{'joint_name="j"': "joint"}),
     ["<joint> #1: missing attribute 'name'"], 4),
    ("unknown_parent_link", _joint(**{'parent_link="base"': 'parent link="bsae"'}),
     ["joint 'j': <parent link='bsae'> names an unknown link", "did you mean 'base'?"], 5),
    ("unknown_child_link", _joint(**{'child_link="arm"': 'child link="hand"'}),
     ["joint 'j': <child link='hand'> names an unknown link"], 6),
    ("missing_child", _joint(**{'<child_link="arm"/>': ""}),
     ["joint 'j': missing <child link='...'> element"], 4),
    ("parent_without_link", _joint(**{'<parent_link="base"/>': "<parent/>"}),
     ["joint 'j': <parent> missing attribute 'link'"], 5),
    ("duplicate_link", _robot('<link name="a"/>\n<link name="b"/>\n<link name="a"/>'),
     ["duplicate link 'a' (first defined at line 2)"], 4),
    ("duplicate_joint", _robot("""
        <link name="a"/><link name="b"/><link name="c"/>
        <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="j" type="fixed"><parent link="a"/><child link="c"/></joint>
     """), ["duplicate joint 'j' (first defined at line 3)"], 4),
    ("floating_joint", _joint(**{'type="revolute"': 'type="floating"'}),
     ["joint 'j': joint type 'floating' is not supported", "revolute, continuous"], 4),
    ("planar_joint", _joint(**{'type="revolute"': 'type="planar"'}),
     ["joint 'j': joint type 'planar' is not supported"], 4),
    ("unknown_joint_type", _joint(**{'type="revolute"': 'type="revolut"'}),
     ["joint 'j': unknown joint type 'revolut'", "did you mean 'revolute'?"], 4),
    ("joint_without_type", _joint(**{'type="revolute"': ""}),
     ["joint 'j': missing attribute 'type'"], 4),
    ("axis_two_numbers", _joint(LIMIT + '<axis xyz="1 0"/>'),
     ["joint 'j': <axis xyz='1 0'> expected 3 numbers, found 2"], 7),
    ("origin_not_a_number", _joint(LIMIT + '\n<origin xyz="0 0 a"/>'),
     ["joint 'j': <origin xyz='0 0 a'> expected 3 numbers, found 'a', which is not a number"], 8),
    ("origin_four_numbers", _joint(LIMIT + '<origin rpy="0 0 0 1"/>'),
     ["joint 'j': <origin rpy='0 0 0 1'> expected 3 numbers, found 4"], 7),
    ("origin_nan", _joint(LIMIT + '<origin xyz="0 nan 0"/>'),
     ["joint 'j': <origin xyz='0 nan 0'>", "'nan', which is not a number"], 7),
    ("xacro_expression", _joint(LIMIT + '<origin rpy="0 0 ${pi/2}"/>'),
     ["joint 'j': <origin rpy='0 0 ${pi/2}'>", "unexpanded xacro"], 7),
    ("xacro_element", _robot('<link name="a"/>\n<xacro:property name="l" value="0.3"/>'),
     ["<xacro:property> is a xacro macro element", "run `xacro"], 3),
    ("limit_not_a_number", _joint('<limit lower="low" upper="1"/>'),
     ["joint 'j': <limit lower='low'> expected a number, found 'low'"], 7),
    ("limit_lower_above_upper", _joint('<limit lower="1" upper="-1"/>'),
     ["joint 'j': <limit lower='1' upper='-1'> expected lower <= upper"], 7),
    ("revolute_without_limit", _joint(""),
     ["joint 'j': a revolute joint needs a <limit", "continuous"], 4),
    ("two_origins", _joint(LIMIT + '\n<origin xyz="0 0 1"/>\n<origin xyz="0 0 2"/>'),
     ["joint 'j': more than one <origin> element (lines 8, 9)"], 9),
    ("zero_axis", _joint(LIMIT + '<axis xyz="0 0 0.0"/>'),
     ["joint 'j': <axis xyz='0 0 0.0'> is a zero vector"], 7),
    ("mimic_unknown_joint", _joint(LIMIT + '<mimic joint="k"/>'),
     ["joint 'j': <mimic joint='k'> names an unknown joint"], 7),
    ("mimic_itself", _joint(LIMIT + '<mimic joint="j"/>'),
     ["joint 'j': <mimic joint='j'> a joint cannot mimic itself"], 7),
    ("mimic_without_joint", _joint(LIMIT + '<mimic multiplier="2"/>'),
     ["joint 'j': <mimic> missing attribute 'joint'"], 7),
    ("mimic_bad_multiplier", _joint(LIMIT + '<mimic joint="j" multiplier="x2"/>'),
     ["joint 'j': <mimic multiplier='x2'> expected a number"], 7),
    ("parent_is_child", _joint(**{'child_link="arm"': 'child link="base"'}),
     ["joint 'j': link 'base' is both its parent and its child"], 4),
    ("child_of_two_joints", _robot("""
        <link name="a"/><link name="b"/><link name="c"/>
        <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint>
        <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
     """), ["joint 'j2': link 'c' is already the child of joint 'j1' (line 3)"], 4),
    ("two_roots", _robot("""
        <link name="torso"/><link name="arm"/><link name="stray"/>
        <joint name="j" type="fixed"><parent link="torso"/><child link="arm"/></joint>
     """, name="two"),
     ["<robot name='two'> has 2 root links ('torso', 'stray'); expected exactly one"], 1),
    ("cycle", _robot("""
        <link name="root"/><link name="a"/><link name="b"/><link name="c"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="bc" type="fixed"><parent link="b"/><child link="c"/></joint>
        <joint name="ca" type="fixed"><parent link="c"/><child link="a"/></joint>
     """), ["joints 'ab', 'bc', 'ca' form a cycle: 'a' -(ab)-> 'b' -(bc)-> 'c' -(ca)-> 'a'"], 3),
    ("cycle_without_root", _robot("""
        <link name="a"/><link name="b"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>
     """), ["joints 'ab', 'ba' form a cycle"], None),
    ("doctype", '<?xml version="1.0"?>\n<!DOCTYPE robot>\n<robot name="r"><link name="a"/></robot>',
     ["<!DOCTYPE robot> is not allowed"], 2),
    ("entity", '<!DOCTYPE robot [\n<!ENTITY a "aaaaaaaaaa">\n<!ENTITY b "&a;&a;&a;&a;&a;">\n]>\n'
               '<robot name="&b;"><link name="&b;"/></robot>',
     ["<!DOCTYPE robot> is not allowed", "<!ENTITY>"], 1),
    ("undefined_entity", '<robot name="&x;"><link name="a"/></robot>',
     ["malformed XML", "undefined entity"], 1),
]


@pytest.mark.parametrize("text, fragments, line", [e[1:] for e in ERRORS],
                         ids=[e[0] for e in ERRORS])
def test_errors_name_the_element(text, fragments, line):
    with pytest.raises(UrdfError) as info:
        skeleton_from_urdf(text)
    err = info.value
    assert isinstance(err, ValueError)
    message = str(err)
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    if line is not None:
        assert err.line == line, message
        assert message.startswith(f"line {line}")
    assert err.detail in message


def test_error_message_carries_the_source_file_and_line():
    with pytest.raises(UrdfError) as info:
        skeleton_from_urdf(_joint(LIMIT + '<axis xyz="1 0"/>'), source="arm.urdf")
    assert str(info.value) == "arm.urdf:7: joint 'j': <axis xyz='1 0'> expected 3 numbers, found 2"
    assert (info.value.source, info.value.line) == ("arm.urdf", 7)
    with pytest.raises(UrdfError) as info:
        skeleton_from_urdf('<robot name="r">\n  <link name="a">\n</robot>', source="bad.urdf")
    assert str(info.value).startswith("bad.urdf:3:3: malformed XML: mismatched tag")


def test_entities_are_never_expanded():
    laughs = ('<!DOCTYPE r [<!ENTITY a "' + "a" * 1000 + '">'
              + "".join(f'<!ENTITY {c} "' + f"&{p};" * 10 + '">'
                        for p, c in zip("abcdefgh", "bcdefghi"))
              + ']><robot name="&i;"><link name="l"/></robot>')
    with pytest.raises(UrdfError, match="DOCTYPE"):
        skeleton_from_urdf(laughs)


# ----------------------------------------------------------------------------
# Property: any tree, in any document order, comes back exactly
# ----------------------------------------------------------------------------
finite = st.floats(min_value=-10, max_value=10, allow_nan=False, allow_infinity=False)


@st.composite
def trees(draw):
    n = draw(st.integers(1, 10))
    parents = [None] + [draw(st.integers(0, i - 1)) for i in range(1, n)]
    joints = []
    for i in range(1, n):
        axis = draw(st.lists(finite, min_size=3, max_size=3).filter(
            lambda v: np.linalg.norm(v) > 1e-6))
        joints.append(dict(name=f"j{i}", parent=f"l{parents[i]}", child=f"l{i}",
                           type=draw(st.sampled_from(["revolute", "continuous", "prismatic",
                                                      "fixed"])),
                           xyz=draw(st.lists(finite, min_size=3, max_size=3)),
                           rpy=draw(st.lists(finite, min_size=3, max_size=3)), axis=axis))
    links = draw(st.permutations([f"l{i}" for i in range(n)]))
    joints = draw(st.permutations(joints))
    return links, joints


@settings(max_examples=60, deadline=None)
@given(trees())
def test_any_tree_round_trips(tree):
    links, joints = tree
    vec = lambda v: " ".join(repr(float(x)) for x in v)  # noqa: E731
    body = [f'<link name="{b}"/>' for b in links]
    body += [f'<joint name="{j["name"]}" type="{j["type"]}"><parent link="{j["parent"]}"/>'
             f'<child link="{j["child"]}"/><origin xyz="{vec(j["xyz"])}" rpy="{vec(j["rpy"])}"/>'
             f'<axis xyz="{vec(j["axis"])}"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'
             "</joint>" for j in joints]
    spec = skeleton_from_urdf(_robot("\n".join(body)))
    assert spec.bones == links
    assert [j.name for j in spec.joints] == [j["name"] for j in joints]
    for got, want in zip(spec.joints, joints):
        assert (got.type, got.parent, got.child) == (want["type"], want["parent"], want["child"])
        np.testing.assert_array_equal(got.xyz, want["xyz"])
        np.testing.assert_array_equal(got.rpy, want["rpy"])
        if want["type"] == "fixed":
            np.testing.assert_array_equal(got.axis, [1, 0, 0])
        else:
            a = np.array(want["axis"])
            np.testing.assert_allclose(got.axis, a / np.linalg.norm(a), rtol=1e-12, atol=1e-15)
        limited = want["type"] in ("revolute", "prismatic")
        assert (got.lower, got.upper) == ((-1.0, 1.0) if limited else (-math.inf, math.inf))


# ----------------------------------------------------------------------------
# (4) URDF skeletons in scene files
# ----------------------------------------------------------------------------
MUSCLE_YAML = """\
muscles:
  - name: deltoid
    nodes:
      - {position: [0, 0, 0], bone: torso}
      - {position: [0, 0, 0.1], bone: upper_arm}
"""


def _inline_scene(urdf: str, extra: str = "") -> str:
    return "skeleton:\n" + extra + "  urdf: |\n" + textwrap.indent(urdf, "    ") + MUSCLE_YAML


def _check_arm_scene(scene, source):
    assert scene.skeleton.bones == ARM_BONES
    assert [j.name for j in scene.skeleton.joints] == list(ARM_JOINTS)
    assert scene.skeleton.source == source
    elbow = next(j for j in scene.skeleton.joints if j.name == "elbow")
    assert (elbow.parent, elbow.child, elbow.lower, elbow.upper) == ("upper_arm", "forearm", 0, 2.6)
    (muscle,) = scene.muscles
    assert muscle.name == "deltoid"
    assert [n.bones for n in muscle.nodes] == [{"torso": 1.0}, {"upper_arm": 1.0}]


def test_scene_with_inline_urdf():
    scene = load_scene_text(_inline_scene(ARM_URDF, "  rest: {elbow: 0.5}\n"))
    _check_arm_scene(scene, "urdf")
    assert scene.skeleton.rest == {"elbow": 0.5}


def test_scene_with_urdf_as_a_yaml_string():
    doc = {"skeleton": {"urdf": ARM_URDF}, **yaml.safe_load(MUSCLE_YAML)}
    _check_arm_scene(load_scene_text(yaml.safe_dump(doc)), "urdf")


def test_scene_with_urdf_file(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_text(ARM_URDF, encoding="utf-8")
    text = "skeleton:\n  urdf_file: robots/arm.urdf\n" + MUSCLE_YAML
    _check_arm_scene(load_scene_text(text, base_dir=str(tmp_path)), "robots/arm.urdf")
    (tmp_path / "scene.yaml").write_text(text, encoding="utf-8")
    _check_arm_scene(load_scene_file(tmp_path / "scene.yaml"), "robots/arm.urdf")


def test_scene_muscle_on_a_bone_the_urdf_lacks():
    text = _inline_scene(ARM_URDF).replace("bone: upper_arm", "bone: upperarm")
    with pytest.raises(SceneError) as info:
        load_scene_text(text)
    (problem,) = info.value.problems
    assert problem.path == "muscles[0].nodes[1].bone"
    assert "did you mean 'upper_arm'?" in problem.message


def _skeleton_problem(err: SceneError):
    """The one skeleton problem, reported first (muscles on its bones may follow)."""
    skeleton = [p for p in err.problems if p.path.startswith("skeleton")]
    assert len(skeleton) == 1, str(err)
    assert err.problems[0] is skeleton[0], str(err)
    return skeleton[0]


def test_scene_urdf_error_is_a_scene_error_at_skeleton_urdf():
    broken = ARM_URDF.replace('<axis xyz="0.1 0 -1"/>', '<axis xyz="0.1 0"/>')
    line = broken.splitlines().index('    <axis xyz="0.1 0"/>') + 1
    with pytest.raises(SceneError) as info:
        load_scene_text(_inline_scene(broken))
    problem = _skeleton_problem(info.value)
    assert problem.path == "skeleton.urdf"
    assert problem.message == (f"invalid URDF: line {line}: joint 'forearm_pronation': "
                               "<axis xyz='0.1 0'> expected 3 numbers, found 2")
    assert "skeleton.urdf: invalid URDF" in str(info.value)


def test_scene_urdf_file_error_names_the_file_and_line(tmp_path):
    (tmp_path / "bad.urdf").write_text(ARM_URDF.replace('type="fixed"', 'type="floating"'),
                                       encoding="utf-8")
    with pytest.raises(SceneError) as info:
        load_scene_text("skeleton:\n  urdf_file: bad.urdf\n" + MUSCLE_YAML, base_dir=str(tmp_path))
    problem = _skeleton_problem(info.value)
    assert problem.path == "skeleton.urdf_file"
    assert problem.message.startswith("invalid URDF: bad.urdf:")
    assert "joint 'hand_mount': joint type 'floating' is not supported" in problem.message


# ----------------------------------------------------------------------------
# Numbers the core cannot use, and a long chain (the tree check is linear)
# ----------------------------------------------------------------------------
def _two_links(joint_body: str) -> str:
    return _robot('<link name="a"/><link name="b"/>'
                  f'<joint name="j" type="continuous"><parent link="a"/><child link="b"/>'
                  f'{joint_body}</joint>')


@pytest.mark.parametrize("body, fragment", [
    ('<origin xyz="1e400 0 0"/>', "expected finite numbers, found one beyond the range of a double"),
    ('<origin xyz="' + "9" * 400 + ' 0 0"/>', "expected finite numbers"),
    ('<origin xyz="1e15 0 0"/>', "expected numbers within ±1000 m"),
    ('<origin rpy="0 0 1e300"/>', "expected numbers within ±1000 rad"),
    ('<axis xyz="-1e-320 0 0"/>', "is a zero vector (length 9.99989e-321 < 1e-09)"),
    ('<axis xyz="1e-10 0 0"/>', "is a zero vector (length 1e-10 < 1e-09)"),
], ids=["inf", "400-digits", "far", "rpy", "subnormal-axis", "tiny-axis"])
def test_numbers_the_core_cannot_use_are_refused(body, fragment):
    with pytest.raises(UrdfError) as info:
        skeleton_from_urdf(_two_links(body))
    assert fragment in str(info.value), str(info.value)
    assert "joint 'j'" in str(info.value)


def test_a_limit_beyond_a_double_is_refused():
    text = _robot('<link name="a"/><link name="b"/><joint name="j" type="revolute">'
                  '<parent link="a"/><child link="b"/><limit lower="-1e999" upper="1"/></joint>')
    with pytest.raises(UrdfError, match="expected a finite number"):
        skeleton_from_urdf(text)


def test_a_long_chain_written_leaf_first_reads():
    """Links written from the leaf to the root: the first walk to the root crosses the
    whole chain (it keeps a set of the links on its way; this test checks the result,
    not the cost)."""
    n = 20_000
    links = "".join(f'<link name="l{i}"/>' for i in reversed(range(n)))
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i - 1}"/>'
                     f'<child link="l{i}"/></joint>' for i in range(1, n))
    spec = skeleton_from_urdf(_robot(links + joints))
    assert len(spec.bones) == n and len(spec.joints) == n - 1
    assert spec.bones[0] == f"l{n - 1}" and spec.joints[-1].child == f"l{n - 1}"
