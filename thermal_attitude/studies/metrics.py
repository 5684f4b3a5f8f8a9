"""The one definition of the run metrics: every number ``make run``, ``sweep`` and ``paper`` report from a run.

A run is the output of :func:`thermal_attitude.model.planar.simulate.simulate`.  θ is the hub attitude and
θ_qs = g M_T(t)/I_sc its quasistatic part (Eq 15); the jitter is θ − θ_qs, the oscillation the appendage
superimposes on the pointing error.  Three measurements are made on a run, each defined once here:

* **Settled window.** The thermal transient is over at t = :data:`SETTLED_TAUS` τ: then θ_qs is within
  e^-10 of θ_ss, and the slow, non-oscillatory lag of θ behind θ_qs (of order θ_ss/(ωτ)², decaying with
  e^(−t/τ)) within e^-10 of its start.  Upward zero crossings of the jitter are counted from there over
  :data:`MEASURE_CYCLES` periods of the system fundamental f_system (:func:`settled_crossings`).  A fixed
  number of cycles keeps a lightly damped high-frequency point (the 1 m panel: 12 Hz) from being counted
  after its oscillation has decayed to round-off, where crossings are noise.
* **Frequency** (``f_measured_Hz``, ``f_tip_Hz``): the number of whole periods between the first and the
  last settled upward crossing over their time span (:func:`measured_frequency`).  Zero crossings of
  A(t) sin(ωt) are exact for any envelope A(t), so a decaying oscillation is measured without bias.
* **Measured pointing error** (``theta_ss_run_deg``): the time average of θ over the same whole periods
  (trapezoidal rule between the first and the last settled crossing), to compare with Eq 16.
* **Peak to peak** (``jitter_pp_deg``, ``tip_pp_m``): max − min over the whole run of the oscillation
  about the quasistatic response, θ − θ_qs or tip − v_qs(L, t) (:func:`peak_to_peak`).  No start-up
  interval is excluded: the largest swing is the first one.  Over the whole run the figure also holds the
  slow lag of θ behind θ_qs, so it is slightly above the largest swing within any one system period
  (boom: 0.02399° against 0.02358°, +1.7 %; panel: 0.1534° against 0.1526°, +0.5 %).

Measured values are NaN when the run holds fewer than two settled upward crossings.

A 3-axis run (:func:`thermal_attitude.model.spacecraft.simulate`) has its own metrics,
:data:`SPACECRAFT_METRICS` (:func:`spacecraft_metrics`): peak torque per body axis, the pointing error
as the rotation angle from the initial attitude (peak, and its mean once settled), and the peak tip
deflection per appendage.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.planar.coupled import CoupledModel, appendage_inertia, dynamic_amplification
from ..model.planar.presets import coupled_model, thermal_model
from ..model.planar.simulate import simulate

SETTLED_TAUS = 10.0
"""Crossings are counted, and θ averaged, from t = SETTLED_TAUS τ on (see the module docstring)."""

MEASURE_CYCLES = 20
"""Periods of f_system over which the settled crossings are counted."""

METRICS = {
    "dt_s": "output and physics step of the run, s",
    "f_system_Hz": "fundamental frequency of the coupled hub + appendage system (eigenvalues of M, K), Hz",
    "f_fixed_Hz": "fixed-base (cantilever) fundamental frequency, Hz",
    "f_measured_Hz": "frequency from upward crossings of theta - theta_qs, 20 periods after 10 tau, Hz",
    "B": "Boley parameter sqrt(tau f_fixed) (Eq 21)",
    "tau_s": "thermal time constant tau, s",
    "I_ratio": "inertia ratio I_hub / (I_boom + I_tip) (Fig 6)",
    "I_sc": "composite moment of inertia (Eq 9), kg m^2",
    "theta_ss_deg": "steady quasistatic attitude angle (Eq 16) at flux S0, deg",
    "theta_ss_run_deg": "mean of theta over the whole jitter periods of that window, deg",
    "theta_peak_deg": "max |theta| over the run, deg",
    "jitter_pp_deg": "peak-to-peak (max - min over the run) of theta - theta_qs, deg",
    "T_TID_peak_Nm": "max |T_TID| over the output samples (finite part, Eq 10), N m",
    "tip_qs_m": "steady quasistatic tip displacement (Eq 14 at M_Tss), m",
    "tip_pp_m": "peak-to-peak (max - min over the run) of tip - tip_qs(t), m",
    "theta_peak_over_qs": "theta_peak / |theta_ss|",
    "tip_peak_over_qs": "max |tip| / |tip_qs|",
    "amplification_eq22": "Boley's dynamic amplification 1 + 1/sqrt(1 + B^2) (Eq 22) at this B",
}
"""Every metric :func:`run_metrics` returns, with its definition."""


def upward_crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times where ``y`` crosses zero going up, linearly interpolated between samples.

    Parameters
    ----------
    t, y : numpy.ndarray
        Sample times (s) and values, of equal length.

    Returns
    -------
    numpy.ndarray
        Crossing times, s, in increasing order.
    """
    neg = y < 0.0
    k = np.flatnonzero(neg[:-1] & ~neg[1:])
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def settled_crossings(t: np.ndarray, y: np.ndarray, tau: float, f_system: float) -> np.ndarray:
    """Upward zero crossings of ``y`` in the settled window (s).

    Parameters
    ----------
    t, y : numpy.ndarray
        Sample times (s) and values.
    tau : float
        Thermal time constant τ, s: the window starts after :data:`SETTLED_TAUS` τ.
    f_system : float
        Expected frequency, Hz: the window lasts :data:`MEASURE_CYCLES` / f_system.

    Returns
    -------
    numpy.ndarray
        Crossing times, s.
    """
    start = SETTLED_TAUS * tau
    window = (t > start) & (t <= start + MEASURE_CYCLES / f_system)
    return upward_crossings(t[window], y[window])


def measured_frequency(t: np.ndarray, y: np.ndarray, tau: float, f_system: float) -> float:
    """Frequency of ``y``, an oscillation about zero, from its settled upward crossings, Hz (NaN if < 2)."""
    tc = settled_crossings(t, y, tau, f_system)
    if tc.size < 2:
        return math.nan
    return float((tc.size - 1) / (tc[-1] - tc[0]))


def mean_over_periods(t: np.ndarray, x: np.ndarray, y: np.ndarray, tau: float, f_system: float) -> float:
    """Mean of ``x`` over the whole periods of ``y`` between its first and last settled crossing (NaN if < 2)."""
    tc = settled_crossings(t, y, tau, f_system)
    if tc.size < 2:
        return math.nan
    window = (t >= tc[0]) & (t <= tc[-1])
    return float(np.trapezoid(x[window], t[window]) / (t[window][-1] - t[window][0]))


def peak_to_peak(x: np.ndarray) -> float:
    """max − min of ``x`` over the run."""
    return float(np.ptp(x))


def run_metrics(params: dict, model: CoupledModel, thermal, out: dict[str, np.ndarray]) -> dict[str, float]:
    """Every :data:`METRICS` value of one run.

    Parameters
    ----------
    params : dict
        The validated parameter set of the run (``thermal.S0`` sets θ_ss and tip_qs).
    model : CoupledModel
        Its coupled model.
    thermal
        Its thermal model (``c_M``, ``dT_steady``).
    out : dict of numpy.ndarray
        The run, as :func:`thermal_attitude.model.planar.simulate.simulate` returns it, on a uniform time grid.

    Returns
    -------
    dict of float
        One value per :data:`METRICS` key, in that order.
    """
    t = out["t"]
    M_Tss = thermal.c_M * thermal.dT_steady(params["thermal.S0"])
    theta_ss, tip_qs = float(model.theta_ss(M_Tss)), float(model.tip_qs(M_Tss))
    jitter = out["theta"] - out["theta_qs"]
    I_boom, I_tip = appendage_inertia(model.hub, model.app)
    theta_peak = float(np.max(np.abs(out["theta"])))
    return {
        "dt_s": float(t[1] - t[0]),
        "f_system_Hz": float(model.f_system),
        "f_fixed_Hz": float(model.f_fixed_base),
        "f_measured_Hz": measured_frequency(t, jitter, model.tau, model.f_system),
        "B": float(model.boley),
        "tau_s": float(model.tau),
        "I_ratio": float(model.hub.I_hub / (I_boom + I_tip)),
        "I_sc": float(model.I_sc),
        "theta_ss_deg": math.degrees(theta_ss),
        "theta_ss_run_deg": math.degrees(mean_over_periods(t, out["theta"], jitter, model.tau, model.f_system)),
        "theta_peak_deg": math.degrees(theta_peak),
        "jitter_pp_deg": math.degrees(peak_to_peak(jitter)),
        "T_TID_peak_Nm": float(np.max(np.abs(out["T_TID"]))),
        "tip_qs_m": tip_qs,
        "tip_pp_m": peak_to_peak(tip_oscillation(model, out)),
        "theta_peak_over_qs": theta_peak / abs(theta_ss),
        "tip_peak_over_qs": float(np.max(np.abs(out["tip"]))) / abs(tip_qs),
        "amplification_eq22": float(dynamic_amplification(model.boley)),
    }


def tip_oscillation(model: CoupledModel, out: dict[str, np.ndarray]) -> np.ndarray:
    """tip − v_qs(L, t) (Eq 14 with the run's M_T(t)), m."""
    return out["tip"] - model.tip_qs(out["M_T"])


def point_metrics(params: dict, duration: float, dt: float) -> dict[str, float]:
    """:func:`run_metrics` of one ``simulate(params, duration, dt)`` run."""
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    return run_metrics(params, model, thermal, simulate(params, duration=duration, dt=dt))


# --- the 3-axis spacecraft -------------------------------------------------------

SPACECRAFT_METRICS = {
    "dt_s": "output and physics step of the run, s",
    "tau_max_s": "largest thermal time constant tau over the appendages' bending directions, s",
    "Tx_peak_Nm": "max |T_x| over the output samples (T = J_sc w_dot + w x J_sc w - u, in B), N m",
    "Ty_peak_Nm": "max |T_y| over the output samples, N m",
    "Tz_peak_Nm": "max |T_z| over the output samples, N m",
    "pointing_peak_deg": "max over the run of the rotation angle from the initial attitude, deg",
    "pointing_settled_deg": "mean of that angle from t = 10 tau_max to the end (NaN if under two samples), deg",
    "<name>.tip_peak_m": "per appendage: max over the run of |tip deflection| (3-vector, B), m",
}
"""The 3-axis run metrics (:func:`spacecraft_metrics`); ``<name>`` is each appendage's name."""


def pointing_error(q: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, π]) of each attitude q (K, 4, scalar first) from q0: 2 atan2(|v|, |w|) of q0* ⊗ q."""
    w0, v0 = q0[0], q0[1:]
    w, v = q[:, 0], q[:, 1:]
    scalar = w0 * w + v @ v0
    vector = w0 * v - np.outer(w, v0) - np.cross(v0, v)
    return 2.0 * np.arctan2(np.linalg.norm(vector, axis=1), np.abs(scalar))


def spacecraft_metrics(tau: np.ndarray, names, out: dict[str, np.ndarray]) -> dict[str, float]:
    """Every :data:`SPACECRAFT_METRICS` value of one 3-axis run.

    Parameters
    ----------
    tau : numpy.ndarray
        The thermal time constants τ per bending direction (``SpacecraftModel.tau``), s.
    names : sequence of str
        The appendages, in order.
    out : dict of numpy.ndarray
        The run, as :func:`thermal_attitude.model.spacecraft.simulate` returns it, on a uniform time grid.

    Returns
    -------
    dict of float
        The fixed keys, then ``<name>.tip_peak_m`` per appendage.  The pointing error is the angle of the
        rotation from the attitude at t = 0; its settled mean is the trapezoidal time average over
        t ≥ :data:`SETTLED_TAUS` τ_max (the thermal transient of a sunrise at t = 0 is over by then).
    """
    t = out["t"]
    q = np.column_stack([out[c] for c in ("qw", "qx", "qy", "qz")])
    phi = np.degrees(pointing_error(q, q[0]))
    tau_max = float(np.max(tau))
    window = t >= SETTLED_TAUS * tau_max
    settled = float(np.trapezoid(phi[window], t[window]) / (t[window][-1] - t[window][0])) \
        if np.count_nonzero(window) >= 2 else math.nan
    result = {"dt_s": float(t[1] - t[0]), "tau_max_s": tau_max,
              **{f"T{a}_peak_Nm": float(np.max(np.abs(out[f"T{a}"]))) for a in "xyz"},
              "pointing_peak_deg": float(np.max(phi)), "pointing_settled_deg": settled}
    for name in names:
        tip = np.column_stack([out[f"{name}.tip_{a}"] for a in "xyz"])
        result[f"{name}.tip_peak_m"] = float(np.max(np.linalg.norm(tip, axis=1)))
    return result

