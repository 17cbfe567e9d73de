"""Two robots in one graph, each sim_node <-> aicon_node pair under its own namespace.

For a real ROS 2 Jazzy install:

    ros2 launch aicon_ros two_robots.launch.py scenario:=base

Topics are relative (docs/design.md), so /robot1/cmd_vel and /robot2/cmd_vel never mix;
/diagnostics is shared (statuses are named after each node).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("aicon_ros")
    scenario = LaunchConfiguration("scenario")
    scenario_file = PathJoinSubstitution([share, "config", "scenarios", [scenario, ".yaml"]])
    nodes = []
    for ns, model in (("robot1", "model1"), ("robot2", "model2")):
        nodes.append(Node(
            package="aicon_ros", executable="aicon-node", name="aicon_node", namespace=ns,
            parameters=[os.path.join(share, "config", "aicon_node.yaml"),
                        {"model": LaunchConfiguration(model), "use_sim_time": False}],
            output="screen"))
        nodes.append(Node(
            package="aicon_ros", executable="aicon-sim", name="sim_node", namespace=ns,
            parameters=[{"scenario": scenario_file, "mode": "realtime"}], output="screen"))
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="base"),
        DeclareLaunchArgument("model1", default_value="base"),
        DeclareLaunchArgument("model2", default_value="no_r3"),
    ] + nodes)
