"""Rerun visualisation: drawing and blueprint, the live mirror and the ``view`` converter.

Owns: everything sent to Rerun. May import: ``thermal_attitude.model`` and ``thermal_attitude.io`` (to read
MCAP for ``view``); never the nodes.
"""
