<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>muscle_ros</name>
  <version>0.1.0</version>
  <description>Real-time muscle deformation: action-line relaxation and mesh deformation driven by sensor_msgs/JointState, published as visualization_msgs/Marker triangle lists with per-muscle elongation diagnostics.</description>
  <maintainer email="maintainers@muscle-ros.org">muscle_ros maintainers</maintainer>
  <license file="LICENSE">Apache-2.0</license>
  <!-- The project has no public web site, repository or issue tracker yet, so the
       only <url> is the README shipped with the package (installed next to this
       file under share/muscle_ros). Add repository and bugtracker URLs here once
       they exist. -->
  <url type="website">README.md</url>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-trimesh-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip's mcap-ros2-support, which brings the mcap writer (mcap) with it;
       rosdep has no key for mcap alone -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- pip's rosbags: reading and writing rosbag2 bags (replay, process) -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- rosgraph_msgs/Clock: the /clock that muscle-ros replay publishes -->
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- BVH motion capture (muscle-ros bvh2bag, play-bvh) also needs the pip package
       bvhio (pinned in requirements.txt); rosdep has no key for it, so it cannot be
       declared here: `pip install bvhio==1.5.4`. The node does not need it. -->
  <!-- launch/muscle_node.launch.py -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
