"""The ROS-free plant runtime: pacing against the wall clock, the input inbox and lockstep.

Owns: when the model steps and which inputs apply at which step. May import: ``thermal_attitude.model``;
never rclpy, MCAP or Rerun (the node in ``thermal_attitude.ros`` is a thin adapter over it).
"""
