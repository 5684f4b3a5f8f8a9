"""The 3-axis engine: a rigid hub with any number of named flexible appendages, heated by the sun's direction.

Owns: appendage geometry and coupling coefficients (:mod:`.geometry`), the assembled model and its outputs
(:mod:`.dynamics`), sun incidence and the thermal targets per bending direction (:mod:`.incidence`), the
compiled split step (:mod:`.kernel`) and its binding to a model (:mod:`.stepper`), the stepping plant
(:mod:`.plant`), the batch run (:mod:`.batch`) and the parameter schema with its appendage list
(:mod:`.config`).  The paper's planar model is its special case.

May import: numpy, scipy, numba (the compiled step), yaml, the thermal models
(:mod:`thermal_attitude.model.thermal`), the shared pieces (beam, flux, params) and the planar engine
(:mod:`thermal_attitude.model.planar`: its appendage and presets), of which this engine is the generalisation;
never :mod:`~thermal_attitude.model.linear`, rclpy, ROS messages, rerun, mcap, dask or matplotlib.  The planar
engine never imports this one.

The names below load their module on first use, so that reading a config (:mod:`.config`) does not import
numba.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "is_spacecraft": "config", "load_yaml": "config", "validate": "config",
    "SpacecraftModel": "dynamics",
    "SpacecraftPlant": "plant", "build_model": "stepper",
    "STATE_COLUMNS": "batch", "appendage_columns": "batch", "columns": "batch", "simulate": "batch",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
