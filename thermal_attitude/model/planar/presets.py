"""The paper's appendages (Table 1 and the Applications section) and builders.

``BOOM`` and ``SOLAR_PANEL`` are parameter sets in the names of
:mod:`thermal_attitude.model.params`; ``config/boom.yaml`` and
``config/solar_panel.yaml`` hold the same values.  Both use the paper's hub,
I_hub = 1250 kg m² and R_sc = 1.0 m.
"""

from __future__ import annotations

import numpy as np

from ..flux import FluxSchedule, OrbitSun
from ..thermal.fd import FDThermal
from ..thermal.fd_boom import N_CELLS_DEFAULT, BoomTubeFD
from ..thermal.fd_panel import N_CORE_DEFAULT, HoneycombPanelFD
from ..thermal.lag import BoomTubeThermal, GenericThermal, HoneycombPanelThermal
from .coupled import Appendage, CoupledModel, Hub

BOOM = {
    "hub.I_hub": 1250.0,
    "hub.R_sc": 1.0,
    "appendage.L": 7.5,
    "appendage.rhoA": 0.087,
    "appendage.EI": 84.0,
    "appendage.m_tip": 1.5,
    "appendage.zeta": 0.001,
    "appendage.damping": "modal",
    "appendage.N_modes": 5,
    "thermal.model": "boom_tube",
    "thermal.tau_model": "eq2",
    "thermal.alpha_cte": 1.69e-5,
    "thermal.absorptivity": 0.30,
    "thermal.emissivity": 0.13,
    "thermal.rho": 8026.0,
    "thermal.k": 16.6,
    "thermal.c": 502.0,
    "thermal.R_tube": 9.53e-3,
    "thermal.h_wall": 2.03e-4,
}
"""Stainless-steel Bi-STEM boom, 7.5 m, R = 9.53 mm, h = 0.203 mm, 1.5 kg tip mass."""

SOLAR_PANEL = {
    "hub.I_hub": 1250.0,
    "hub.R_sc": 1.0,
    "appendage.L": 7.5,
    "appendage.rhoA": 1.77,
    "appendage.EI": 817.0,
    "appendage.m_tip": 0.0,
    "appendage.zeta": 0.001,
    "appendage.damping": "modal",
    "appendage.N_modes": 5,
    "thermal.model": "honeycomb_panel",
    "thermal.alpha_cte": 2.3e-5,
    "thermal.absorptivity": 0.79,
    "thermal.emissivity": 0.81,
    "thermal.emissivity_lower": 0.86,
    "thermal.rho": 36.8,
    "thermal.k": 1.5,
    "thermal.c": 921.0,
    "thermal.t_core": 9.525e-3,
    "thermal.t_face": 2.54e-4,
}
"""Aluminium honeycomb panel, 7.5 m × 1.0 m, 9.525 mm core, 0.254 mm facesheets."""

PRESETS = {"boom": BOOM, "solar_panel": SOLAR_PANEL}


def thermal_model(p: dict):
    """The thermal model selected by ``thermal.model``.

    Parameters
    ----------
    p : dict
        A validated parameter set (:func:`thermal_attitude.model.params.validate`).

    Returns
    -------
    GenericThermal | BoomTubeThermal | HoneycombPanelThermal | BoomTubeFD | HoneycombPanelFD
        The lag models (Eq 1–4, 23–28) or the finite-difference models; all have ``tau``, ``c_M`` and
        ``dT_steady(S)``.
    """
    kind = p["thermal.model"]
    common = dict(rho=p["thermal.rho"], k=p["thermal.k"], c=p["thermal.c"], S0=p["thermal.S0"])
    if kind == "boom_tube_fd":
        return BoomTubeFD(
            R_tube=p["thermal.R_tube"], h_wall=p["thermal.h_wall"], absorptivity=p["thermal.absorptivity"],
            emissivity=p["thermal.emissivity"], alpha_cte=p["thermal.alpha_cte"], EI=p["appendage.EI"],
            emissivity_inner=p["thermal.emissivity_inner"], tau_model=p["thermal.tau_model"],
            n_cells=p["thermal.fd_cells"] or N_CELLS_DEFAULT, T_init=p["thermal.fd_T0"], **common,
        )
    if kind == "honeycomb_panel_fd":
        return HoneycombPanelFD(
            t_core=p["thermal.t_core"], t_face=p["thermal.t_face"], absorptivity=p["thermal.absorptivity"],
            emissivity=p["thermal.emissivity"], emissivity_lower=p["thermal.emissivity_lower"],
            alpha_cte=p["thermal.alpha_cte"], EI=p["appendage.EI"], rho_face=p["thermal.rho_face"],
            c_face=p["thermal.c_face"], n_core=p["thermal.fd_cells"] or N_CORE_DEFAULT, T_init=p["thermal.fd_T0"],
            **common,
        )
    if kind == "boom_tube":
        return BoomTubeThermal(
            R_tube=p["thermal.R_tube"], h_wall=p["thermal.h_wall"], absorptivity=p["thermal.absorptivity"],
            emissivity=p["thermal.emissivity"], alpha_cte=p["thermal.alpha_cte"], EI=p["appendage.EI"],
            tau_model=p["thermal.tau_model"], **common,
        )
    if kind == "honeycomb_panel":
        return HoneycombPanelThermal(
            t_core=p["thermal.t_core"], t_face=p["thermal.t_face"], absorptivity=p["thermal.absorptivity"],
            emissivity=p["thermal.emissivity"], emissivity_lower=p["thermal.emissivity_lower"],
            alpha_cte=p["thermal.alpha_cte"], EI=p["appendage.EI"], **common,
        )
    return GenericThermal(dT_ss=p["thermal.dT_ss"], M_Tss=p["thermal.M_Tss"], L_char=p["thermal.L_char"], **common)


def fd_start(p: dict, thermal: FDThermal, dt: float) -> tuple[int, np.ndarray]:
    """Physics steps per thermal step and the initial node temperatures of a finite-difference model.

    Parameters
    ----------
    p : dict
        A validated parameter set (``thermal.fd_dt``, ``thermal.fd_initial``, the ``sun.*`` orbit).
    thermal : FDThermal
        The model from :func:`thermal_model`.
    dt : float
        Physics step, s.

    Returns
    -------
    tuple[int, numpy.ndarray]
        m, with thermal step m dt (``thermal.fd_dt``, or :meth:`FDThermal.auto_dt` for 0), and the
        temperatures at t = 0 (uniform ``thermal.fd_T0``, or the periodic state of the ``sun.*`` orbit
        at its start phase), K.
    """
    fd_dt = p["thermal.fd_dt"] or thermal.auto_dt(dt)
    m = round(fd_dt / dt)
    if m < 1 or abs(m * dt - fd_dt) > 1e-9 * fd_dt:
        raise ValueError(f"parameter 'thermal.fd_dt': {fd_dt:g} s is not a whole multiple of sim.dt = {dt:g} s")
    if p["thermal.fd_initial"] == "uniform":
        return m, thermal.uniform()
    orbit = OrbitSun(p["sun.altitude"], p["sun.beta_deg"], p["thermal.S0"], p["sun.start_phase_deg"], p["sun.shadow"])
    return m, thermal.periodic_state(lambda t: _vectorise(orbit.flux, t), orbit.period, m * dt)


def coupled_model(p: dict, thermal=None) -> CoupledModel:
    """Assemble the coupled model (Eq 18–20) for a validated parameter set.

    Parameters
    ----------
    p : dict
        A validated planar parameter set.
    thermal : optional
        The thermal model, which gives τ and c_M (default :func:`thermal_model` of ``p``).

    Returns
    -------
    CoupledModel
    """
    thermal = thermal_model(p) if thermal is None else thermal
    hub = Hub(I_hub=p["hub.I_hub"], R_sc=p["hub.R_sc"])
    return CoupledModel.build(hub, Appendage.from_params(p), thermal.tau, thermal.c_M)


def flux_history(p: dict):
    """The batch sun-flux history S(t) selected by ``sun.mode``.

    Parameters
    ----------
    p : dict
        A validated parameter set (``sun.*`` and ``thermal.S0``).

    Returns
    -------
    callable
        S(t) of a scalar or an array of times (s), W/m².
    """
    S0, mode = p["thermal.S0"], p["sun.mode"]
    if mode == "sunrise":
        return FluxSchedule.sunrise(S0, p["sun.sunrise_time"])
    if mode == "eclipses":
        return FluxSchedule.eclipses(S0, p["sun.events"], p["sun.ramp"])
    if mode == "dark":
        return FluxSchedule.constant(0.0)
    orbit = OrbitSun(p["sun.altitude"], p["sun.beta_deg"], S0, p["sun.start_phase_deg"], p["sun.shadow"])
    return lambda t: _vectorise(orbit.flux, t)


def _vectorise(f, t):
    return np.vectorize(f, otypes=[float])(np.asarray(t, dtype=float))
