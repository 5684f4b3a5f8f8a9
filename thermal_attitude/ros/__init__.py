"""rclpy adapters around the ROS-free core: QoS, parameters and the nodes.

Owns: everything that speaks ROS 2 (topics, services, parameters, /clock, /diagnostics).
May import: ``thermal_attitude.model``, ``thermal_attitude.topics`` (the topic tables, shared with I/O),
``thermal_attitude.runtime``, ``thermal_attitude.io`` and ``thermal_attitude.viz`` (the plant's recorders);
nothing imports the node modules but their entry points, and neither io nor viz imports this package.
"""
