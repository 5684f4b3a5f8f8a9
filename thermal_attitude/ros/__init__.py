"""rclpy adapters around the ROS-free core: message mapping, QoS, parameters and the nodes.

Owns: everything that speaks ROS 2 (topics, services, parameters, /clock, /diagnostics).
May import: ``thermal_attitude.model``, ``thermal_attitude.runtime``, ``thermal_attitude.io`` and
``thermal_attitude.viz`` (the plant's recorders); nothing imports the node modules but their entry points.
``messages`` imports message classes only (no rclpy), so I/O can share the topic table.
"""
