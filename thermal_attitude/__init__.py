"""thermal_attitude: thermally induced attitude dynamics of a spacecraft with a flexible appendage."""

__version__ = "0.1.0"
