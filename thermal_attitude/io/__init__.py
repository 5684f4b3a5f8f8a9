"""Recording I/O: rosbag2-compatible MCAP writer, recovering reader and the ``info`` command.

Owns: the MCAP files the plant and batch runs write, and reading them back.
May import: ``thermal_attitude.model`` and ROS message classes (for CDR and schemas); never the nodes
(``thermal_attitude.ros`` node modules), Rerun or the CLI.
"""
