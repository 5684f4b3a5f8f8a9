"""Rerun visualisation of the plant.

Modules: ``drawing`` (the spacecraft drawing's geometry, numpy only), ``blueprint`` (entities, styles, layout),
``record`` (columns sent with ``send_columns``, read-back of .rrd files), ``servers`` (viewer processes, ports),
``mirror`` (the live :class:`~thermal_attitude.viz.mirror.RerunMirror`), ``mirror_process`` and ``mirror_child``
(the plant's mirror in a child process, fed packed rows), ``view`` (the ``view`` converter),
``layouts`` (what the mirror sends for each engine) and, for the 3-axis spacecraft, ``spacecraft3d`` (geometry),
``blueprint3d`` and ``record3d``.

Owns: everything sent to Rerun. May import: ``thermal_attitude.model`` and ``thermal_attitude.io`` (to read
MCAP for ``view``); never ``thermal_attitude.ros`` (the adapters) or the CLI.
"""
