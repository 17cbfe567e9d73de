"""ROS 2 nodes of aicon_ros: ``aicon_node`` (the AICON controller) and its ROS-free helpers.

``inputs`` (measurement assembly, stamp and value rules, timeout), ``diagnostics`` (status
levels for /diagnostics) and ``params`` (declared parameters, validation) import no rclpy at
module level, so they are unit-testable without DDS.
"""
