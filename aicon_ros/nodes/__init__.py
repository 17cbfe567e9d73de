"""ROS 2 nodes of aicon_ros: ``aicon_node`` (the AICON controller, class ``AiconNode``) and its
ROS-free helpers.

``runtime`` (model params on the host, prior, compiled tick, JAX set-up), ``inputs``
(measurement assembly, stamp and value rules, timeout), ``diagnostics`` (status levels for
/diagnostics) and ``params`` (declared parameters, validation) import no rclpy, so they are
unit-testable without DDS.
"""
