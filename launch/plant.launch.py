"""The thermal_attitude plant alone: ``ros2 launch thermal_attitude plant.launch.py [fast:=true] [namespace:=/sc1]``.

Arguments:
  params_file  parameter file (default: the installed config/boom.yaml; its '/**/plant:' key applies in any namespace)
  namespace    namespace of the plant and its topics (default: none)
  fast         true: unlimited pacing (as fast as the machine allows); false: real time. The plant publishes
               /clock either way, so nodes with use_sim_time follow it.
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "thermal_attitude"


def generate_launch_description() -> LaunchDescription:
    fast = LaunchConfiguration("fast")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=PathJoinSubstitution(
            [FindPackageShare(PACKAGE), "config", "boom.yaml"]), description="plant parameter file"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the plant"),
        DeclareLaunchArgument("fast", default_value="false", choices=["true", "false"],
                              description="true: unlimited pacing; false: real time"),
        Node(
            package=PACKAGE, executable="plant", name="plant", namespace=LaunchConfiguration("namespace"),
            output="screen",
            parameters=[LaunchConfiguration("params_file"), {
                "node.real_time_factor": PythonExpression(["0.0 if '", fast, "' == 'true' else 1.0"]),
                "node.publish_clock": "always",
            }],
        ),
    ])
