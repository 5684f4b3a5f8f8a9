"""The ROS-free numerical core: numpy, scipy, numba and PyYAML only, SI units.

Two engines stand on one family of thermal models and a few shared pieces:

* :mod:`.planar`: the paper's planar engine (the coupled Eq 18–20 model, its propagators, the stepping plant,
  the batch run and the paper's presets), the exact reference case;
* :mod:`.spacecraft`: the 3-axis engine, which reduces to the planar one (it is built on the planar appendage
  and presets, never the reverse);
* :mod:`.thermal`: the thermal models of the appendage section (first-order lag and finite differences);
* shared pieces: :mod:`.beam` (cantilever modes and their modal matrices under a damping reading, for both
  engines), :mod:`.flux` (sun and orbit geometry), :mod:`.params` (the parameter schema);
* above both engines: :mod:`.linear` (the state-space export of either), :mod:`.modes` (the modes report of
  either) and :mod:`.loader` (the one config loader, which reads either schema, and the generated files).

Owns: the physics. May import: numpy, scipy, numba, yaml and itself; never rclpy, ROS messages, rerun, mcap,
dask or matplotlib. Everything else imports it, never the reverse (import-linter contracts in pyproject.toml
hold the order linear, modes, loader > spacecraft > planar > thermal, flux, beam, params).
"""
