"""A planar run built in one pass, and the finite-difference drive that the batch run and the live plant share.

:func:`assemble` reads a validated parameter set once and gives everything a run steps: the thermal model
(:func:`~.presets.thermal_model`), the coupled model (Eq 18–20, :func:`~.presets.coupled_model`), the exact
propagator at the physics step and, for a finite-difference thermal model, its thermal step and initial
temperatures (:func:`~.presets.fd_start`) with the output column of the target's slope.  The batch run
(:func:`~.simulate.simulate`) and the stepping :class:`~.plant.Plant` both stand on it; it imports neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..thermal.fd import FDThermal
from .coupled import SCALAR_OUTPUTS, CoupledModel
from .presets import coupled_model, fd_start, thermal_model
from .propagate import ExactPropagator


@dataclass(frozen=True)
class Assembly:
    """The parts of a planar run, built by :func:`assemble`.

    ``propagator`` is None when not asked for; ``fd_steps``, ``T0`` and ``ramp_column`` are None for a lag
    thermal model (or without the propagator).
    """

    thermal: object
    model: CoupledModel
    dt: float
    propagator: ExactPropagator | None
    fd_steps: int | None = None
    T0: np.ndarray | None = None
    ramp_column: np.ndarray | None = None

    @property
    def fd(self) -> bool:
        """True for a finite-difference thermal model."""
        return isinstance(self.thermal, FDThermal)


def assemble(params: dict, dt: float, exact: bool = True) -> Assembly:
    """The thermal model, the coupled model and (``exact``) the exact propagator and FD drive of a run.

    Parameters
    ----------
    params : dict
        A validated planar parameter set (:func:`thermal_attitude.model.params.validate`).
    dt : float
        Physics step, s.
    exact : bool
        Build the exact propagator and, for a finite-difference thermal model, its thermal step m, initial
        temperatures and :func:`ramp_output_column` (False: the thermal and coupled models only, for the
        central-difference run).

    Returns
    -------
    Assembly
    """
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    if not exact:
        return Assembly(thermal, model, dt, None)
    propagator = ExactPropagator(model, dt)
    if not isinstance(thermal, FDThermal):
        return Assembly(thermal, model, dt, propagator)
    m, T0 = fd_start(params, thermal, dt)
    return Assembly(thermal, model, dt, propagator, m, T0, ramp_output_column(model))


def ramp_output_column(model: CoupledModel) -> np.ndarray:
    """Change of the :data:`~thermal_attitude.model.planar.coupled.SCALAR_OUTPUTS` per unit slope of the target.

    :attr:`CoupledModel.output_map` assumes a target held constant, M̈_T = −Ṁ_T/τ; a target rising at
    ẇ adds c_M ẇ/τ to M̈_T, which enters T_TID (Eq 10) through Ẍ = M⁻¹(G M̈_T + …) and nothing else.

    Parameters
    ----------
    model : CoupledModel
        The coupled model.

    Returns
    -------
    numpy.ndarray
        (len(SCALAR_OUTPUTS),) output change per K/s of target slope; non-zero at T_TID only.
    """
    col = np.zeros(len(SCALAR_OUTPUTS))
    col[SCALAR_OUTPUTS.index("T_TID")] = model.I_sc * (model.M_inv @ model.G)[0] * model.c_M / model.tau
    return col


def lag_target(dT_j, slope, tau: float, offset):
    """The lag target that makes ΔT follow ΔT_j + slope (t − t_j), at ``offset`` = t − t_j, K.

    Parameters
    ----------
    dT_j, slope : float or numpy.ndarray
        ΔT at the thermal step's start (K) and its slope over the step (K/s).
    tau : float
        The coupled model's lag time constant, s.
    offset : float or numpy.ndarray
        Time since the thermal step's start, s.

    Returns
    -------
    float or numpy.ndarray
        ΔT_j + slope (τ + offset), K: τ dΔT/dt = target − ΔT then holds with ΔT linear.
    """
    return dT_j + slope * (tau + offset)
