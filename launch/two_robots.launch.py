"""Two robots in one graph, each sim_node <-> aicon_node pair under its own namespace.

For a real ROS 2 Jazzy install:

    ros2 launch aicon_ros two_robots.launch.py scenario:=base

Topics are relative (docs/design.md), so /robot1/cmd_vel and /robot2/cmd_vel never mix;
/diagnostics is shared (statuses are named after each node).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from aicon_ros.config import find_config


def generate_launch_description():
    node_params = str(find_config("params", "aicon_node"))
    scenario = LaunchConfiguration("scenario")
    nodes = []
    for ns, model in (("robot1", "model1"), ("robot2", "model2")):
        nodes.append(Node(
            package="aicon_ros", executable="aicon-node", name="aicon_node", namespace=ns,
            parameters=[node_params,
                        {"model": LaunchConfiguration(model), "use_sim_time": False}],
            output="screen"))
        nodes.append(Node(
            package="aicon_ros", executable="aicon-sim", name="sim_node", namespace=ns,
            parameters=[{"scenario": scenario, "mode": "realtime"}], output="screen"))
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="base"),
        DeclareLaunchArgument("model1", default_value="base"),
        DeclareLaunchArgument("model2", default_value="no_r3"),
    ] + nodes)
