"""muscle_node with its parameter file; optionally robot_state_publisher and RViz.

    ros2 launch muscle_ros muscle_node.launch.py
    ros2 launch muscle_ros muscle_node.launch.py scene_file:=/path/to/scene.yaml
    ros2 launch muscle_ros muscle_node.launch.py rviz:=true
    ros2 launch muscle_ros muscle_node.launch.py robot_state_publisher:=true \\
        urdf_file:=/path/to/arm.urdf rviz:=true
    ros2 launch muscle_ros muscle_node.launch.py use_sim_time:=true   # with ros2 bag play --clock

Arguments:

* ``scene_file``: the scene YAML; empty (the default) runs the bundled arm scene.
* ``params_file``: the node's parameter file (default: the installed
  ``config/muscle_node.yaml``); ``scene_file`` and ``use_sim_time`` given here win
  over the file's values.
* ``use_sim_time``: take time from ``/clock`` (every node of this launch).
* ``robot_state_publisher`` + ``urdf_file``: start robot_state_publisher with the
  URDF file's text as ``robot_description``, so RViz's RobotModel display shows
  the bones under the muscles (it also needs ``/joint_states``).
* ``rviz`` + ``rviz_config``: start RViz with the shipped ``rviz/muscle_ros.rviz``
  (Fixed Frame ``world``, the bundled scene's frame).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def _robot_state_publisher(context):
    """robot_state_publisher with the URDF file's content as robot_description
    (read here, so no shell command and no xacro are needed for a plain URDF)."""
    wanted = LaunchConfiguration("robot_state_publisher").perform(context).strip().lower()
    if wanted not in ("true", "1", "false", "0"):
        raise RuntimeError(f"robot_state_publisher must be true or false, got {wanted!r}")
    if wanted in ("false", "0"):
        return []
    urdf_file = LaunchConfiguration("urdf_file").perform(context)
    if not urdf_file:
        raise RuntimeError("robot_state_publisher:=true needs urdf_file:=/path/to/robot.urdf")
    with open(urdf_file, encoding="utf-8") as fh:
        robot_description = fh.read()
    return [Node(
        package="robot_state_publisher",
        executable="robot_state_publisher",
        name="robot_state_publisher",
        output="screen",
        parameters=[{
            "robot_description": robot_description,
            "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool),
        }],
    )]


def generate_launch_description():
    share = FindPackageShare("muscle_ros")
    return LaunchDescription([
        DeclareLaunchArgument(
            "scene_file", default_value="",
            description="Scene YAML file; empty: the bundled arm scene"),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([share, "config", "muscle_node.yaml"]),
            description="Parameter file of muscle_node"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false",
            description="Use /clock (ros2 bag play --clock) instead of the wall clock"),
        DeclareLaunchArgument(
            "robot_state_publisher", default_value="false",
            description="Also start robot_state_publisher with urdf_file as robot_description"),
        DeclareLaunchArgument(
            "urdf_file", default_value="",
            description="URDF file for robot_state_publisher"),
        DeclareLaunchArgument(
            "rviz", default_value="false",
            description="Also start RViz with rviz_config"),
        DeclareLaunchArgument(
            "rviz_config",
            default_value=PathJoinSubstitution([share, "rviz", "muscle_ros.rviz"]),
            description="RViz configuration file"),
        Node(
            package="muscle_ros",
            executable="muscle_node",
            name="muscle_node",
            output="screen",
            parameters=[
                LaunchConfiguration("params_file"),
                {
                    "scene_file": ParameterValue(LaunchConfiguration("scene_file"),
                                                 value_type=str),
                    "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"),
                                                   value_type=bool),
                },
            ],
        ),
        OpaqueFunction(function=_robot_state_publisher),
        Node(
            package="rviz2",
            executable="rviz2",
            name="rviz2",
            output="screen",
            arguments=["-d", LaunchConfiguration("rviz_config")],
            parameters=[{
                "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"),
                                               value_type=bool),
            }],
            condition=IfCondition(LaunchConfiguration("rviz")),
        ),
    ])
