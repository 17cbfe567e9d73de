"""aicon_ros: AICON (adaptive compositions of regularities) on ROS 2 Jazzy with a JAX core."""

__version__ = "0.1.0"
