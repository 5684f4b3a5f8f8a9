"""The stateful plant: one model, one exact propagator, the current inputs.

This is what the ROS node, the batch runner and the tests all step.  Inputs
are the sun flux S (W/m²) and the external torque u on the hub (N m); both are
held over each physics step.  Time advances in whole steps of ``dt``, so sim
time is exactly ``k dt``.
"""

from __future__ import annotations

import math

import numpy as np

from .coupled import SCALAR_OUTPUTS
from .presets import coupled_model, thermal_model
from .propagate import ExactPropagator


class Plant:
    """Coupled hub + appendage plant for a validated parameter set (see :mod:`thermal_attitude.model.params`)."""

    def __init__(self, params: dict, dt: float | None = None):
        self.params = dict(params)
        self.thermal = thermal_model(self.params)
        self.model = coupled_model(self.params, self.thermal)
        self.dt = float(self.params["sim.dt"] if dt is None else dt)
        self.propagator = ExactPropagator(self.model, self.dt)
        self.reset()

    def reset(self) -> None:
        """Back to rest, ΔT = 0, no flux, no torque, t = 0."""
        self.k = 0
        self.z = self.propagator.initial_state()
        self.S = 0.0
        self.u = 0.0
        self._w = np.zeros(2)

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.k * self.dt

    def set_flux(self, S: float) -> None:
        """Hold sun flux S (W/m², finite, ≥ 0) from the next step on."""
        target = self.thermal.dT_steady(S)  # validates S
        self.S = float(S)
        self._w[0] = target

    def set_torque(self, u: float) -> None:
        """Hold external hub torque u (N m, finite) from the next step on."""
        u = float(u)
        if not math.isfinite(u):
            raise ValueError(f"control torque must be finite, got {u!r}")
        self.u = u
        self._w[1] = u

    def step(self, n: int = 1) -> None:
        """Advance n physics steps with the held inputs."""
        for _ in range(n):
            self.z = self.propagator.step(self.z, self._w)
        self.k += n

    def outputs(self) -> dict[str, float]:
        """Scalar outputs at the current time (see :meth:`CoupledModel.outputs`), plus t and S."""
        y = self.model.output_map @ np.concatenate((self.z, self._w))
        out = dict(zip(SCALAR_OUTPUTS, y.tolist(), strict=True))
        out["t"] = self.t
        out["S"] = self.S
        out["u"] = self.u
        return out

    def shape(self, x) -> np.ndarray:
        """Deflected shape v(x) at the current time, m."""
        return self.model.shape(self.z, x)
