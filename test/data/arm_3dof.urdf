<?xml version="1.0"?>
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
