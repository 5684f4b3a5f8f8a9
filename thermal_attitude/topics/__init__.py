"""The plant's topic tables, below both the ROS adapters and the recordings.

Owns: for each engine, the topic names, message types and QoS kinds, outputs → messages and input messages →
checked values: :mod:`.planar` (the paper's planar plant) and :mod:`.spacecraft` (the 3-axis plant, built on the
planar table).  The node (:mod:`thermal_attitude.ros`), the MCAP writers (:mod:`thermal_attitude.io`) and the
Rerun mirror use the same conversion.

May import: ROS message classes (``std_msgs``, ``geometry_msgs``, ``sensor_msgs``), numpy, the core
(:mod:`thermal_attitude.model`, for the checked values' types) and itself; never rclpy, nor any other package here
(import-linter holds it).
"""
