"""The 3-axis engine: a rigid hub with any number of named flexible appendages, heated by the sun's direction.

Owns: appendage geometry and coupling coefficients (:mod:`.geometry`), the assembled model and its outputs
(:mod:`.dynamics`), sun incidence and the thermal targets per bending direction (:mod:`.incidence`), the
compiled split step (:mod:`.kernel`), the stepping plant (:mod:`.plant`), the batch run (:mod:`.simulate`) and
the parameter schema with its appendage list (:mod:`.config`).  The paper's planar model is its special case.

May import: numpy, scipy, numba (the compiled step), yaml, and the planar core (beam, coupled, thermal,
presets, params, flux); never rclpy, ROS messages, rerun, mcap, dask or matplotlib.
"""

from .config import is_spacecraft, load_yaml, validate
from .dynamics import SpacecraftModel
from .plant import SpacecraftPlant, build_model
from .simulate import STATE_COLUMNS, appendage_columns, columns, simulate

__all__ = ["STATE_COLUMNS", "SpacecraftModel", "SpacecraftPlant", "appendage_columns", "build_model", "columns",
           "is_spacecraft", "load_yaml", "simulate", "validate"]
