"""Batch simulation: a whole flux (and torque) history through the exact propagator.

:func:`simulate` is the batch path of the same model the node steps; it holds
the flux at S(t_k) and the torque at u(t_k) over step k, exactly as
:class:`~thermal_attitude.model.planar.plant.Plant` does when both are set before
the step.

With a finite-difference thermal model (``honeycomb_panel_fd``,
``boom_tube_fd``) the coupling is one way: ΔT(t) is solved first for the
whole flux history, in thermal steps of m physics steps while the flux holds
(:func:`~thermal_attitude.model.planar.presets.fd_start` gives m) and of one after it
changed, a change between boundaries ending the step
(:class:`~thermal_attitude.model.thermal.fd.ThermalSchedule`); then ΔT, linear
over each thermal step, drives the structure through the exact
first-order-hold propagator.  The lag state of the coupled model is made
to follow it exactly: over thermal step j the held target is
ΔT_j + s_j (τ + t − t_j), with s_j the step's slope, so τ dΔT/dt = target − ΔT
holds with ΔT linear.  M_T = c_M ΔT is then piecewise linear, Ṁ_T piecewise
constant and M̈_T zero between the t_j (its impulses there are carried by the
continuous momentum P).
"""

from __future__ import annotations

import numpy as np

from ..thermal.fd import FDThermal, ThermalSchedule
from .assembly import assemble, lag_target
from .coupled import SCALAR_OUTPUTS
from .presets import flux_history
from .propagate import CentralDifference, ExactPropagator

SHAPE_FRACTIONS = (0.25, 0.5, 0.75)
"""Stations x/L at which the deflected shape v(x, t) is reported (the tip is ``tip``)."""


def simulate(params: dict, duration: float | None = None, dt: float | None = None, flux=None, torque=None,
             method: str = "exact") -> dict[str, np.ndarray]:
    """Run a validated parameter set; returns one array per output, sampled at t_k = k dt.

    Parameters
    ----------
    params : dict
        A validated parameter set (:func:`thermal_attitude.model.params.validate`).
    duration, dt : float, optional
        Run length and physics step, s; ``sim.duration`` and ``sim.dt`` by default.
    flux, torque : callable, optional
        S(t) (W/m²) and u(t) (N m) of an array of times; by default the configured ``sun.*`` history
        and zero torque.
    method : str
        ``"exact"`` (matrix exponential) or ``"central_difference"`` (the paper's; lag models only).

    Returns
    -------
    dict[str, numpy.ndarray]
        ``t``, ``S``, ``u``, the :data:`~thermal_attitude.model.planar.coupled.SCALAR_OUTPUTS` and the deflection
        at the :data:`SHAPE_FRACTIONS` stations (``v_0.25L`` …), each of length K + 1.
    """
    duration = params["sim.duration"] if duration is None else float(duration)
    dt = params["sim.dt"] if dt is None else float(dt)
    if not (np.isfinite(duration) and duration > 0 and np.isfinite(dt) and dt > 0):
        raise ValueError(f"duration and dt must be finite and > 0, got {duration}, {dt}")
    parts = assemble(params, dt, exact=method == "exact")
    thermal, model = parts.thermal, parts.model
    K = int(round(duration / dt))
    t = np.arange(K + 1) * dt
    S = np.asarray((flux_history(params) if flux is None else flux)(t), dtype=float)
    u = np.zeros_like(t) if torque is None else np.asarray(torque(t), dtype=float)
    W_dot = None
    if isinstance(thermal, FDThermal):
        if method != "exact":
            raise ValueError(f"the finite-difference thermal models need method 'exact', got {method!r}")
        Z, W, W_dot = _fd_run(thermal, parts.propagator, S, u, parts.fd_steps, parts.T0)
    else:
        W = np.column_stack((_held_targets(thermal, S), u))
        if method == "exact":
            prop = parts.propagator
            Z = prop.run(prop.initial_state(), W[:-1])
        elif method == "central_difference":
            Z = CentralDifference(model, dt).run(W[:-1])
        else:
            raise ValueError(f"method must be 'exact' or 'central_difference', got {method!r}")
    rows = np.vstack((model.output_map, _station_rows(model)))
    n = model.n_state
    values = rows[:, :n] @ Z.T + rows[:, n:] @ W.T
    if W_dot is not None:  # only T_TID sees the target's slope
        col = parts.ramp_column
        for i in np.flatnonzero(col):
            values[i] += col[i] * W_dot
    names = SCALAR_OUTPUTS + tuple(f"v_{frac:g}L" for frac in SHAPE_FRACTIONS)
    return {"t": t, "S": S, "u": u, **dict(zip(names, values, strict=True))}


def _fd_run(thermal: FDThermal, prop: ExactPropagator, S: np.ndarray, u: np.ndarray, m: int,
            T0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States (K+1, n) and the inputs w, ẇ of every sample (K+1, 2), (K+1,) for an FD thermal model."""
    K, dt, tau = S.size - 1, prop.dt, prop.model.tau
    starts, dT, slope = _thermal_steps(ThermalSchedule(thermal, m, dt, T0), S)
    k = np.arange(K + 1)
    j = np.searchsorted(starts, k, side="right") - 1  # a sample on a boundary takes the step that starts there
    W = np.column_stack((lag_target(dT[j], slope[j], tau, (k - starts[j]) * dt), u))
    W_dot = slope[j]
    thermal_knot = np.zeros(K + 1, dtype=bool)
    thermal_knot[starts] = True
    knots = np.flatnonzero(thermal_knot[:-1] | np.concatenate(([True], u[1:-1] != u[:-2])))
    z0 = prop.initial_state()
    z0[-1] = dT[0]
    Z = prop.run_ramps(z0, knots, W[knots], np.column_stack((W_dot[knots], np.zeros(knots.size))), K)
    return Z, W, W_dot


def _thermal_steps(schedule: ThermalSchedule, S: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start steps, ΔT at the starts and slopes of the thermal steps over samples 0 … K, as the Plant takes them."""
    if not np.all(np.isfinite(S)) or np.any(S < 0.0):
        raise ValueError("sun flux S must be finite and >= 0 W/m^2")
    K = S.size - 1
    changes = (np.flatnonzero(S[1:] != S[:-1]) + 1).tolist()  # steps c with S_c ≠ S_{c−1}
    changes.append(K + 1)  # a sentinel past the end
    starts, dT, slope = [], [], []
    k, i = 0, 0
    segment = schedule.start(0, float(S[0]), False)
    while True:
        starts.append(k)
        dT.append(segment[0])
        slope.append(segment[1])
        while changes[i] <= k:
            i += 1
        end = k + segment[2]
        if changes[i] < end and changes[i] <= K:  # the flux changes inside the step: it ends there
            k = changes[i]
            segment = schedule.cut(k, float(S[k]))
        elif end > K:
            break
        else:
            k = end
            segment = schedule.start(k, float(S[k]), bool(S[k] != S[k - 1]))
    return np.array(starts), np.array(dT), np.array(slope)


def _held_targets(thermal, S: np.ndarray) -> np.ndarray:
    """ΔT_target = ΔT_ss(S_k) for every sample, evaluated once per run of equal flux values."""
    starts = np.flatnonzero(np.concatenate(([True], S[1:] != S[:-1])))
    levels = np.array([thermal.dT_steady(S[i]) for i in starts])
    return np.repeat(levels, np.diff(np.append(starts, S.size)))


def _station_rows(model) -> np.ndarray:
    """Rows Y with v(x_i) = Y @ (z, w) at the SHAPE_FRACTIONS stations (Eq 17)."""
    V = model.shape_map(np.array(SHAPE_FRACTIONS) * model.app.L)
    return np.hstack((V, np.zeros((V.shape[0], 2))))
