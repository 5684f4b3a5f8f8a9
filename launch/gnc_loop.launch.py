"""A closed GNC loop: plant, sun_source and pd_controller, the plant's /clock driving the other two.

``ros2 launch thermal_attitude gnc_loop.launch.py [fast:=true] [namespace:=/sc1] [params_file:=...]``

Arguments:
  params_file  plant parameter file (default: the installed config/boom.yaml, keyed '/**/plant:')
  namespace    namespace of all three nodes and their topics (default: none); /clock stays global
  fast         true: unlimited pacing with lockstep (the plant waits for each control torque); false: real time
The plant always publishes /clock and the other two run with use_sim_time, so the loop keeps sim time in
either mode.
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "thermal_attitude"


def generate_launch_description() -> LaunchDescription:
    fast = LaunchConfiguration("fast")
    namespace = LaunchConfiguration("namespace")
    sim_time = {"use_sim_time": True}
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=PathJoinSubstitution(
            [FindPackageShare(PACKAGE), "config", "boom.yaml"]), description="plant parameter file"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the loop"),
        DeclareLaunchArgument("fast", default_value="false", choices=["true", "false"],
                              description="true: unlimited pacing in lockstep; false: real time"),
        Node(
            package=PACKAGE, executable="plant", name="plant", namespace=namespace, output="screen",
            parameters=[LaunchConfiguration("params_file"), {
                "node.real_time_factor": PythonExpression(["0.0 if '", fast, "' == 'true' else 1.0"]),
                "node.lockstep": PythonExpression(["'", fast, "' == 'true'"]),
                "node.publish_clock": "always",
                "sun.mode": "dark",  # the sun comes from sun_source, not the file's schedule
            }],
        ),
        Node(package=PACKAGE, executable="sun_source", name="sun_source", namespace=namespace, output="screen",
             parameters=[sim_time]),
        Node(package=PACKAGE, executable="pd_controller", name="pd_controller", namespace=namespace,
             output="screen", parameters=[sim_time]),
    ])
