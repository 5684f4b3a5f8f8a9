"""Studies over the core: parameter sweeps, the paper reproduction and the shared run metrics.

Owns: batch studies and the one definition of θ_ss, jitter and frequency from a run.
May import: ``thermal_attitude.model``; never ROS, MCAP or Rerun.
"""
