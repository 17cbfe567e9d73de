"""Simulated testbed world (pure JAX, ``sim_node.world``), scenario files (``sim_node.scenario``)
and the ROS 2 node around them (``sim_node.node``, the only module that imports rclpy)."""
