"""Recording I/O: rosbag2-compatible MCAP files, written and read back.

Owns: the MCAP files the plant and batch runs write, and reading them back.

* ``mcap_writer``: :class:`~thermal_attitude.io.mcap_writer.McapLogger` on ``mcap.writer.Writer``, bounded
  chunks, signal close, ``log_simulation`` for batch runs;
* ``child_feed``: :class:`~thermal_attitude.io.child_feed.ChildFeed`, a child process fed through a pipe that
  never makes its feeder wait (the MCAP writer's and the Rerun mirror's transport);
* ``mcap_process``: :class:`~thermal_attitude.io.mcap_process.McapWriterProcess`, the plant's logger, whose
  records are written by a child process, ``mcap_child`` (``python -m thermal_attitude.io.mcap_child``);
* ``cdr``: the CDR encoder (zeroed padding, deterministic payloads) and vectorized rows;
* ``ros_types``: type names, ``ros2msg`` definitions, type hashes, message fields;
* ``rosbag2``: offered-QoS and BagMetadata YAML;
* ``telemetry``: the plant's telemetry messages for whole simulation runs;
* ``mcap_reader``: the recovering reader (mcap's SeekingReader and StreamReader);
* ``info``: the ``info`` subcommand.

May import: ``thermal_attitude.model``, ``thermal_attitude.topics`` (the topic tables; message classes only)
and ROS message packages; never rclpy, ``thermal_attitude.ros`` (the adapters), Rerun or the CLI.
"""
