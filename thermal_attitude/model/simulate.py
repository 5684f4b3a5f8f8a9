"""Batch simulation: a whole flux (and torque) history through the exact propagator.

:func:`simulate` is the batch path of the same model the node steps; it holds
the flux at S(t_k) and the torque at u(t_k) over step k, exactly as
:class:`~thermal_attitude.model.plant.Plant` does when both are set before
the step.
"""

from __future__ import annotations

import numpy as np

from .coupled import SCALAR_OUTPUTS
from .presets import coupled_model, flux_history, thermal_model
from .propagate import CentralDifference, ExactPropagator

SHAPE_FRACTIONS = (0.25, 0.5, 0.75)
"""Stations x/L at which the deflected shape v(x, t) is reported (the tip is ``tip``)."""


def simulate(params: dict, duration: float | None = None, dt: float | None = None, flux=None, torque=None,
             method: str = "exact") -> dict[str, np.ndarray]:
    """Run a validated parameter set; returns one array per output, sampled at t_k = k dt.

    ``flux`` and ``torque`` are callables of t (arrays); by default the flux is
    the configured ``sun.*`` history and the torque is zero.  ``method`` is
    ``"exact"`` (matrix exponential) or ``"central_difference"`` (the paper's).
    """
    duration = params["sim.duration"] if duration is None else float(duration)
    dt = params["sim.dt"] if dt is None else float(dt)
    if not (np.isfinite(duration) and duration > 0 and np.isfinite(dt) and dt > 0):
        raise ValueError(f"duration and dt must be finite and > 0, got {duration}, {dt}")
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    K = int(round(duration / dt))
    t = np.arange(K + 1) * dt
    S = np.asarray((flux_history(params) if flux is None else flux)(t), dtype=float)
    u = np.zeros_like(t) if torque is None else np.asarray(torque(t), dtype=float)
    W = np.column_stack((_held_targets(thermal, S), u))
    if method == "exact":
        prop = ExactPropagator(model, dt)
        Z = prop.run(prop.initial_state(), W[:-1])
    elif method == "central_difference":
        Z = CentralDifference(model, dt).run(W[:-1])
    else:
        raise ValueError(f"method must be 'exact' or 'central_difference', got {method!r}")
    rows = np.vstack((model.output_map, _station_rows(model)))
    n = model.n_state
    values = rows[:, :n] @ Z.T + rows[:, n:] @ W.T
    names = SCALAR_OUTPUTS + tuple(f"v_{frac:g}L" for frac in SHAPE_FRACTIONS)
    return {"t": t, "S": S, "u": u, **dict(zip(names, values, strict=True))}


def _held_targets(thermal, S: np.ndarray) -> np.ndarray:
    """ΔT_target = ΔT_ss(S_k) for every sample, evaluated once per run of equal flux values."""
    starts = np.flatnonzero(np.concatenate(([True], S[1:] != S[:-1])))
    levels = np.array([thermal.dT_steady(S[i]) for i in starts])
    return np.repeat(levels, np.diff(np.append(starts, S.size)))


def _station_rows(model) -> np.ndarray:
    """Rows Y with v(x_i) = Y @ (z, w) at the SHAPE_FRACTIONS stations (Eq 17)."""
    V = model.shape_map(np.array(SHAPE_FRACTIONS) * model.app.L)
    return np.hstack((V, np.zeros((V.shape[0], 2))))
