"""The ROS 2 layer: runtime, QoS, parameters, conversions, diagnostics, inputs and the nodes.

Only this package and :mod:`bip_ros.graph` import rclpy."""
