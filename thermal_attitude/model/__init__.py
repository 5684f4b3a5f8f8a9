"""The ROS-free numerical core: numpy, scipy and PyYAML only, SI units.

Owns: the physics (thermal models, cantilever modes, the coupled Eq 18–20 model, propagators, sun/flux
geometry, presets, the parameter schema and config loader). May import: numpy, scipy, yaml and itself;
never rclpy, ROS messages, rerun, mcap, dask or matplotlib. Everything else imports it, never the reverse.
"""
