"""AICON on a robot: aicon-vision + aicon_node on the robot's own topics (no simulator).

For a real ROS 2 Jazzy install (launch / launch_ros are not on PyPI):

    ros2 launch aicon_ros robot.launch.py odom:=/odom camera_info:=/camera/camera_info \
        detection:=/detector/target_roi cmd_vel:=/cmd_vel half_fov:=1.047 d_desired:=2.0

The robot publishes nav_msgs/Odometry (twist in its body frame, the child frame) and a
detector publishes the target's box (sensor_msgs/RegionOfInterest) per image of a camera
(sensor_msgs/CameraInfo) looking along the body x axis. aicon-vision turns the boxes into
visual measurements; aicon_node (model e4_fov: the camera's restricted field of view) closes the
loop on cmd_vel (TwistStamped, frame base_link; stamped:=false for a Twist base), on the
visual trigger: the two inputs come at their own rates, so each camera frame's measurements run
a tick with the odometry sampled at the frame's stamp. Topic contract: README, "Using it on
your robot".
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from aicon_ros.config import find_config


def generate_launch_description():
    cfg = LaunchConfiguration
    args = [
        DeclareLaunchArgument("odom", default_value="/odom", description="nav_msgs/Odometry"),
        DeclareLaunchArgument("camera_info", default_value="/camera/camera_info",
                              description="sensor_msgs/CameraInfo of the detector's camera"),
        DeclareLaunchArgument("detection", default_value="/camera/detection",
                              description="sensor_msgs/RegionOfInterest: the target's box"),
        DeclareLaunchArgument("cmd_vel", default_value="/cmd_vel", description="command out"),
        DeclareLaunchArgument("model", default_value="e4_fov", description="aicon_node model"),
        DeclareLaunchArgument("half_fov", default_value="1.0472",
                              description="rad, half the camera's horizontal opening"),
        DeclareLaunchArgument("d_desired", default_value="2.0", description="m, d*"),
        DeclareLaunchArgument("stamped", default_value="true",
                              description="cmd_vel as TwistStamped (true) or Twist (false)"),
    ]
    vision = Node(
        package="aicon_ros", executable="aicon-vision", name="aicon_vision",
        parameters=[str(find_config("params", "aicon_vision"))],
        remappings=[("camera/camera_info", cfg("camera_info")),
                    ("camera/detection", cfg("detection"))],
        output="screen")
    aicon = Node(
        package="aicon_ros", executable="aicon-node", name="aicon_node",
        parameters=[str(find_config("params", "aicon_node")),
                    {"model": cfg("model"), "velocity_input": "odometry", "trigger": "visual",
                     "stamped": cfg("stamped"), "model_params.half_fov": cfg("half_fov"),
                     "model_params.d_desired": cfg("d_desired")}],
        remappings=[("velocity", cfg("odom")), ("cmd_vel", cfg("cmd_vel"))],
        output="screen")
    return LaunchDescription(args + [vision, aicon])
