"""One robot: sim_node <-> aicon_node (+ recorder), the graph `aicon-run` starts.

For a real ROS 2 Jazzy install (launch / launch_ros are not on PyPI):

    ros2 launch aicon_ros aicon_graph.launch.py scenario:=base model:=base mode:=lockstep

Unlike aicon-run this does not stop at episode_end, plot, or isolate discovery: set
ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_DOMAIN_ID yourself if you need that.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("aicon_ros")
    scenario = LaunchConfiguration("scenario")
    ns = LaunchConfiguration("namespace")
    args = [
        DeclareLaunchArgument("scenario", default_value="base",
                              description="scenario name in share/aicon_ros/config/scenarios"),
        DeclareLaunchArgument("model", default_value="base", description="aicon_node model"),
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep|realtime"),
        DeclareLaunchArgument("namespace", default_value="", description="graph namespace"),
        DeclareLaunchArgument("record", default_value="true", description="record a bag"),
        DeclareLaunchArgument("bag", default_value="bags/launch_run", description="bag dir"),
    ]
    scenario_file = PathJoinSubstitution([share, "config", "scenarios", [scenario, ".yaml"]])
    aicon = Node(
        package="aicon_ros", executable="aicon-node", name="aicon_node", namespace=ns,
        parameters=[os.path.join(share, "config", "aicon_node.yaml"),
                    {"model": LaunchConfiguration("model"), "use_sim_time": True}],
        output="screen")
    sim = Node(
        package="aicon_ros", executable="aicon-sim", name="sim_node", namespace=ns,
        parameters=[{"scenario": scenario_file, "mode": LaunchConfiguration("mode")}],
        output="screen")
    recorder = ExecuteProcess(
        cmd=["aicon-bag", "record", "-a", "-o", LaunchConfiguration("bag"),
             "--ros-args", "-p", "use_sim_time:=true"],
        condition=IfCondition(LaunchConfiguration("record")), output="screen")
    # aicon_node first: it compiles before subscribing, sim_node waits for its subscribers.
    return LaunchDescription(args + [aicon, recorder, sim])
