"""One robot: sim_node <-> aicon_node (+ recorder), the graph `aicon-run` starts.

For a real ROS 2 Jazzy install (launch / launch_ros are not on PyPI):

    ros2 launch aicon_ros aicon_graph.launch.py scenario:=base model:=base mode:=lockstep
    ros2 launch aicon_ros aicon_graph.launch.py controller:=fixed_strategy   # a baseline

Unlike aicon-run this does not stop at episode_end, plot, or isolate discovery: set
ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_DOMAIN_ID yourself if you need that.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from aicon_ros.config import find_config


def generate_launch_description():
    node_params = str(find_config("params", "aicon_node"))
    scenario = LaunchConfiguration("scenario")
    ns = LaunchConfiguration("namespace")
    args = [
        DeclareLaunchArgument("scenario", default_value="base",
                              description="scenario name or path (aicon_ros.config.find_config)"),
        DeclareLaunchArgument("model", default_value="base", description="aicon_node model"),
        DeclareLaunchArgument("controller", default_value="aicon",
                              description="aicon or a baseline: parallax_only, fixed_strategy, "
                              "ppo, recurrent_ppo (these fix their model: leave model at base)"),
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep|realtime"),
        DeclareLaunchArgument("namespace", default_value="", description="graph namespace"),
        DeclareLaunchArgument("record", default_value="true", description="record a bag"),
        DeclareLaunchArgument("bag", default_value="bags/launch_run", description="bag dir"),
    ]
    aicon = Node(
        package="aicon_ros", executable="aicon-node", name="aicon_node", namespace=ns,
        parameters=[node_params,
                    {"model": LaunchConfiguration("model"),
                     "controller": LaunchConfiguration("controller"), "use_sim_time": True}],
        output="screen")
    sim = Node(
        package="aicon_ros", executable="aicon-sim", name="sim_node", namespace=ns,
        parameters=[{"scenario": scenario, "mode": LaunchConfiguration("mode")}],
        output="screen")
    recorder = ExecuteProcess(
        cmd=["aicon-bag", "record", "-a", "-o", LaunchConfiguration("bag"),
             "--ros-args", "-p", "use_sim_time:=true"],
        condition=IfCondition(LaunchConfiguration("record")), output="screen")
    # aicon_node first: it compiles before subscribing, sim_node waits for its subscribers.
    return LaunchDescription(args + [aicon, recorder, sim])
