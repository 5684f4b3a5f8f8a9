"""The paper's thermal claims against the finite-difference models, and the figures of docs/thermal.md.

``python -m thermal_attitude.studies.thermal_fd_study [DIR]`` prints every number docs/thermal.md
quotes and writes its figures into DIR (default docs/figures).  Definitions:

* **τ₆₃** — the time ΔT takes to cover 63.2 % of its change: after a sunrise from a uniform 200 K to
  the steady ΔT_ss at S0 (heating), after a sunset from that steady state to 0 (cooling).
* **first-order fit** — least squares of Eq 1, A(1 − e^{−t/τ}) (heating) or A e^{−t/τ} (cooling), over
  0 … 10 τ_Eq2 of the FD history.
* **ΔT_ss** — the FD model's steady state at S0 (for the panel, Eq 26–27 exactly).
* **the orbit** — 500 km, period 5677 s (:class:`~thermal_attitude.model.flux.OrbitSun`), a 36 min
  umbra between 10 s linear penumbra ramps; the lit arc is the rest of the period.

:func:`paper_rows` adds ``tau63_fd_s``, ``dT_ss_fd_K`` and ``dT_fd_at_K`` to ``thermal-attitude paper
--json`` in its ``{ours, paper, rel_diff}`` layout.  The paper values are its own model: τ₆₃ of Eq 1 is τ
itself (the panel's "paper" τ₆₃ is the finite-element value its text implies, 1.99 s / 1.2; the boom's
is Eq 24's 21.93 s), ΔT_ss the printed 3.3 K and 11 K, and ΔT(t) Eq 1 with those values and the
printed τ of Eq 2 (1.99 s, 22.02 s).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, curve_fit

from ..model import params as P
from ..model.flux import FluxSchedule, OrbitSun
from ..model.planar.presets import PRESETS, thermal_model
from ..model.planar.simulate import simulate
from ..model.thermal.fd_panel import HoneycombPanelFD

S0 = 1367.0
FD_MODELS = {"boom": "boom_tube_fd", "solar_panel": "honeycomb_panel_fd"}
LAG_MODELS = {"boom": "boom_tube", "solar_panel": "honeycomb_panel"}
SAMPLE_TIMES = {"solar_panel": (0.5, 1.0, 2.0, 5.0, 10.0, 30.0), "boom": (5.0, 20.0, 60.0, 150.0)}
"""Times after a sunrise from 200 K at which ``dT_fd_at_K`` samples ΔT, s."""
FD_ROWS = ("tau63_fd_s", "dT_ss_fd_K", "dT_fd_at_K")
"""The rows :func:`paper_rows` adds per appendage."""
PAPER_EQ1 = {"solar_panel": (3.3, 1.99), "boom": (11.0, 22.02)}
"""The paper's Eq 1: printed ΔT_ss (K) and τ of Eq 2 (s)."""
PAPER_TAU63 = {"solar_panel": 1.99 / 1.2, "boom": 21.93}
"""The paper's τ: the panel's finite-element value implied by "Eq 2 is 20 % greater"; the boom's Eq 24."""
ECLIPSE, PENUMBRA, ALTITUDE = 36 * 60.0, 10.0, 500e3
"""The orbit of the history figure: umbra (s), each penumbra ramp (s), altitude (m)."""


def fd_params(preset: str, **overrides) -> dict:
    """The preset with its FD thermal model (``a__b`` keys stand for ``a.b``)."""
    extra = {k.replace("__", "."): v for k, v in overrides.items()}
    return P.validate({"thermal.model": FD_MODELS[preset], **extra}, base=P.validate(PRESETS[preset]))


def tau63(t: np.ndarray, dT: np.ndarray, start: float, end: float) -> float:
    """First time ΔT has covered 63.2 % of the way from ``start`` to ``end`` (linear interpolation), s."""
    level = start + (1.0 - math.exp(-1.0)) * (end - start)
    past = (dT - level) * np.sign(end - start) >= 0.0
    i = int(np.argmax(past))
    if not past[i] or i == 0:
        return math.nan
    return float(t[i - 1] + (level - dT[i - 1]) * (t[i] - t[i - 1]) / (dT[i] - dT[i - 1]))


def eq23(boom, tau: float) -> float:
    """Eq 23's steady ΔT = αS0τ/(ρch) of an FD boom's tube for the time constant τ, K."""
    return boom.absorptivity * S0 * tau / (boom.rho * boom.c * boom.h_wall)


def first_order_fit(t: np.ndarray, dT: np.ndarray, heating: bool, tau0: float) -> tuple[float, float]:
    """(A, τ) of A(1 − e^{−t/τ}) (heating) or A e^{−t/τ} (cooling) fitted to ΔT(t) by least squares."""
    def model(x, A, tau):
        return A * -np.expm1(-x / tau) if heating else A * np.exp(-x / tau)

    (A, tau), _ = curve_fit(model, t, dT, p0=(dT[-1] if heating else dT[0], tau0))
    return float(A), float(tau)


def step_responses(model, horizon: float = 15.0, per_tau: int = 200) -> dict:
    """Heating (sunrise from ``T_init``) and cooling (sunset from the steady state) of one FD model."""
    dt = model.tau / per_tau
    n = int(round(horizon * model.tau / dt))
    t = np.arange(n + 1) * dt
    ss = model.dT_steady(S0)
    heat = model.delta_T(model.solve(np.full(n, S0), dt))
    cool = model.delta_T(model.solve(np.zeros(n), dt, model.steady_state(S0)))
    fit = t <= 10.0 * model.tau
    return {"t": t, "heat": heat, "cool": cool, "dT_ss": ss,
            "tau63_heat": tau63(t, heat, 0.0, ss), "tau63_cool": tau63(t, cool, ss, 0.0),
            "fit_heat": first_order_fit(t[fit], heat[fit], True, model.tau),
            "fit_cool": first_order_fit(t[fit], cool[fit], False, model.tau)}


def panel_variant(upper: float = 1.0, lower: float = 1.0, radiation: bool = True) -> HoneycombPanelFD:
    """The preset FD panel with its upper and lower facesheets' heat capacities scaled by ``upper``, ``lower``
    (each face node keeps its half core cell), and its radiation on or off."""
    p = fd_params("solar_panel")
    eps = (p["thermal.emissivity"], p["thermal.emissivity_lower"]) if radiation else (0.0, 0.0)
    model = HoneycombPanelFD(t_core=p["thermal.t_core"], t_face=p["thermal.t_face"], rho=p["thermal.rho"],
                             k=p["thermal.k"], c=p["thermal.c"], absorptivity=p["thermal.absorptivity"],
                             emissivity=eps[0], emissivity_lower=eps[1], alpha_cte=p["thermal.alpha_cte"],
                             EI=p["appendage.EI"], rho_face=p["thermal.rho_face"], c_face=p["thermal.c_face"],
                             T_init=p["thermal.fd_T0"])
    half_cell = 0.5 * model.capacity[1]
    model.capacity[0] = upper * model.face_capacity + half_cell
    model.capacity[-1] = lower * model.face_capacity + half_cell
    return model


def heating_tau63(model, horizon: float = 15.0) -> float:
    """τ₆₃ after a sunrise from the model's initial temperature; without radiation, to its 15 τ value."""
    dt = model.tau / 200
    n = int(round(horizon * model.tau / dt))
    dT = model.delta_T(model.solve(np.full(n, S0), dt))
    end = model.dT_steady(S0) if np.any(model.emission > 0) else dT[-1]
    return tau63(np.arange(n + 1) * dt, dT, 0.0, end)


def face_factor_for(target: float) -> float:
    """The factor on both facesheets' heat capacity that makes the panel's heating τ₆₃ equal ``target``."""
    return float(brentq(lambda f: heating_tau63(panel_variant(f, f)) - target, 0.0, 1.0, xtol=1e-4))


def orbit_schedule(orbits: int = 3) -> tuple[FluxSchedule, float]:
    """(S(t), period): sunrise ramps at t = 0, P, 2P …, the umbra ending each orbit."""
    period = OrbitSun(ALTITUDE).period
    lit = period - ECLIPSE - 2 * PENUMBRA
    events = []
    for i in range(orbits):
        events += [i * period, i * period + PENUMBRA + lit]
    return FluxSchedule.eclipses(S0, events, PENUMBRA), period


def orbit_histories(preset: str, orbits: int = 3, dt: float = 0.1) -> dict:
    """ΔT(t) over the orbits: FD from 200 K, FD from its periodic state, and the lag model."""
    flux, period = orbit_schedule(orbits)
    p = fd_params(preset, sim__dt=dt)
    th = thermal_model(p)
    duration = orbits * period
    out = {"t": None, "period": period}
    runs = {"fd_200K": p, "lag": P.validate({"thermal.model": LAG_MODELS[preset]}, base=p)}
    for name, q in runs.items():
        r = simulate(q, duration=duration, dt=dt, flux=flux)
        out["t"], out[name] = r["t"], r["dT"]
    T_per = th.periodic_state(flux, period, th.auto_dt(dt))  # the state at t = 0, found at the coarser step
    out["fd_periodic"] = th.delta_T(th.solve(flux(out["t"][:-1]), dt, T_per))
    out["S"] = flux(out["t"])
    return out


def attitude_pair(preset: str, duration: float, dt: float, flux=None) -> dict:
    """θ and T_TID driven by the FD model and by the lag model (the preset's) for one flux history."""
    p = fd_params(preset, sim__dt=dt)
    lag = P.validate({"thermal.model": LAG_MODELS[preset]}, base=p)
    return {"fd": simulate(p, duration=duration, dt=dt, flux=flux),
            "lag": simulate(lag, duration=duration, dt=dt, flux=flux)}


def paper_rows() -> dict:
    """{"boom": {...}, "solar_panel": {...}}: tau63_fd_s, dT_ss_fd_K, dT_fd_at_K as {ours, paper, rel_diff}."""
    rows = {}
    for preset, times in SAMPLE_TIMES.items():
        th = thermal_model(fd_params(preset))
        dt = th.tau / 200
        n = int(round(max(times) / dt)) + 1
        t = np.arange(n + 1) * dt
        dT = th.delta_T(th.solve(np.full(n, S0), dt))
        ss = th.dT_steady(S0)
        at = [float(np.interp(x, t, dT)) for x in times]
        A, tau = PAPER_EQ1[preset]
        paper_at = [A * -math.expm1(-x / tau) for x in times]
        rows[preset] = {
            "tau63_fd_s": _row(tau63(t, dT, 0.0, ss), PAPER_TAU63[preset]),
            "dT_ss_fd_K": _row(ss, A),
            "dT_fd_at_K": {"t_s": list(times), "ours": at, "paper": paper_at,
                           "rel_diff": [o / q - 1.0 for o, q in zip(at, paper_at, strict=True)]},
        }
    return rows


def _row(ours: float, paper: float) -> dict:
    return {"ours": float(ours), "paper": paper, "rel_diff": float(ours) / paper - 1.0}


def add_paper_rows(table: dict) -> dict:
    """The ``paper`` table with :func:`paper_rows` merged into each appendage."""
    extra = paper_rows()
    return {name: {**rows, **extra.get(name, {})} for name, rows in table.items()}


def summary() -> dict:
    """Every number docs/thermal.md quotes (the step responses, the facesheet question, the boom's Eq 23)."""
    out = {}
    for preset in ("solar_panel", "boom"):
        th = thermal_model(fd_params(preset))
        r = step_responses(th)
        out[preset] = {k: v for k, v in r.items() if k not in ("t", "heat", "cool")}
        out[preset]["tau_eq2"] = th.tau if preset == "solar_panel" else th.lag.tau_eq2
        if preset == "boom":
            lag = th.lag
            out[preset]["tau_tube"] = lag.tau_tube
            out[preset]["eq23_tau_eq2"] = eq23(th, lag.tau_eq2)
            out[preset]["eq23_tau_tube"] = eq23(th, lag.tau_tube)
    tau2 = out["solar_panel"]["tau_eq2"]
    out["faces"] = {
        "tau63_no_face_capacity": heating_tau63(panel_variant(0.0, 0.0)),
        "tau63_upper_only": heating_tau63(panel_variant(1.0, 0.0)),
        "tau63_lower_only": heating_tau63(panel_variant(0.0, 1.0)),
        "tau63_no_radiation": heating_tau63(panel_variant(radiation=False)),
        "factor_for_eq2_over_1.2": face_factor_for(tau2 / 1.2),
        "factor_for_paper_1.99_over_1.2": face_factor_for(1.99 / 1.2),
    }
    return out


# --- figures ---------------------------------------------------------------------------------------

TITLES = {"solar_panel": "solar panel (honeycomb_panel_fd)", "boom": "boom (boom_tube_fd)"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def step_figure(plt, directory: Path, preset: str) -> Path:
    """Heating and cooling of one appendage: FD, its first-order fit and the lag of Eq 1 (τ of Eq 2 / Eq 24)."""
    th = thermal_model(fd_params(preset))
    r = step_responses(th)
    t, ss = r["t"], r["dT_ss"]
    taus = {"Eq 2": th.tau} if preset == "solar_panel" else {"Eq 2": th.lag.tau_eq2, "Eq 24": th.lag.tau_tube}
    keep = t <= 8 * th.tau
    fig, (ax_h, ax_c, ax_n) = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, key, heating in ((ax_h, "heat", True), (ax_c, "cool", False)):
        ax.plot(t[keep], r[key][keep], "k-", lw=1.6, label="FD")
        A, tau = r["fit_" + key]
        fit = A * -np.expm1(-t / tau) if heating else A * np.exp(-t / tau)
        ax.plot(t[keep], fit[keep], "C3--", lw=1.0, label=f"first-order fit, τ = {tau:.3g} s")
        for (name, tau_lag), style in zip(taus.items(), ("C0:", "C2-."), strict=False):
            # the lag's own steady value: Eq 26–27 (panel), Eq 23 with the same τ (boom); cooling from the FD's
            A_lag = th.lag.dT_steady(S0) if preset == "solar_panel" else eq23(th, tau_lag)
            lag = A_lag * -np.expm1(-t / tau_lag) if heating else ss * np.exp(-t / tau_lag)
            ax.plot(t[keep], lag[keep], style, lw=1.2, label=f"lag, Eq 1 with τ of {name} = {tau_lag:.3g} s")
        t63 = r["tau63_" + key]
        ax.axvline(t63, color="0.5", lw=0.8, ls="--")
        ax.set_title(f"{'heating: sunrise from 200 K' if heating else 'cooling: sunset from steady'}; "
                     f"τ₆₃ = {t63:.3g} s", fontsize=9)
        ax.set_xlabel("time after the flux step [s]")
        ax.set_ylabel("ΔT [K]")
    ax_n.plot(t[keep], r["heat"][keep] / ss, "C1-", label="heating, ΔT/ΔT_ss")
    ax_n.plot(t[keep], 1.0 - r["cool"][keep] / r["cool"][0], "C0-", label="cooling, 1 − ΔT/ΔT(0)")
    ax_n.axhline(1.0 - math.exp(-1.0), color="0.5", lw=0.8, ls="--", label="63.2 %")
    ax_n.set_title("heating against cooling, normalised", fontsize=9)
    ax_n.set_xlabel("time after the flux step [s]")
    fig.suptitle(f"{TITLES[preset]}: step responses (ΔT_ss = {ss:.4g} K)", fontsize=10)
    path = _save(fig, directory / f"fd_step_{preset}.png")
    plt.close(fig)
    return path


def face_capacity_figure(plt, directory: Path) -> Path:
    """Panel τ₆₃ against the facesheets' heat capacity (a factor on 6061-T6), with Eq 2 and Eq 2 / 1.2."""
    factors = np.linspace(0.0, 1.5, 13)
    taus = [heating_tau63(panel_variant(f, f)) for f in factors]
    tau2 = thermal_model(fd_params("solar_panel")).tau
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(factors, taus, "ko-", ms=4, label="FD heating τ₆₃ from 200 K")
    ax.axhline(tau2, color="C0", ls=":", label=f"Eq 2, L_char = t_core: {tau2:.3g} s")
    ax.axhline(tau2 / 1.2, color="C3", ls="--", label=f"Eq 2 / 1.2 (the paper's FE reading): {tau2 / 1.2:.3g} s")
    f = face_factor_for(tau2 / 1.2)
    ax.axvline(f, color="C3", lw=0.8)
    ax.set_xlabel("facesheet heat capacity / that of 0.254 mm of 6061-T6")
    ax.set_ylabel("τ₆₃ [s]")
    ax.set_title(f"solar panel: the 20 % statement holds at a factor {f:.2f}", fontsize=10)
    path = _save(fig, directory / "fd_face_capacity.png")
    plt.close(fig)
    return path


def orbit_figure(plt, directory: Path) -> Path:
    """ΔT over three orbits (36 min umbra, 10 s penumbra ramps) for both appendages."""
    fig, axes = plt.subplots(2, 2, figsize=(13, 7), gridspec_kw={"width_ratios": (3, 1)})
    for row, preset in enumerate(("solar_panel", "boom")):
        h = orbit_histories(preset)
        t = h["t"] / 60.0
        for ax, zoom in ((axes[row, 0], None), (axes[row, 1], (h["period"] - 60.0, h["period"] + 240.0))):
            keep = slice(None) if zoom is None else (h["t"] >= zoom[0]) & (h["t"] <= zoom[1])
            ax.plot(t[keep], h["lag"][keep], "C0-", lw=1.0, label="lag (Eq 1)")
            ax.plot(t[keep], h["fd_200K"][keep], "k-", lw=1.2, label="FD from 200 K")
            ax.plot(t[keep], h["fd_periodic"][keep], "C1--", lw=1.0, label="FD, periodic orbit state")
            ax.set_xlabel("time [min]")
            ax.set_ylabel("ΔT [K]")
        axes[row, 0].set_title(f"{TITLES[preset]}: three orbits of 500 km, 36 min umbra", fontsize=9)
        axes[row, 1].set_title("zoom: the second sunrise", fontsize=9)
    path = _save(fig, directory / "fd_orbit_history.png")
    plt.close(fig)
    return path


def attitude_figure(plt, directory: Path, orbit: bool) -> Path:
    """θ and T_TID of boom and panel, FD against lag: after a sunrise, or over one orbit."""
    fig, axes = plt.subplots(2, 2, figsize=(13, 7))
    for col, preset in enumerate(("boom", "solar_panel")):
        if orbit:
            flux, period = orbit_schedule(1)
            runs, span = attitude_pair(preset, period, 0.02, flux), period
        else:
            span = 300.0 if preset == "boom" else 60.0
            runs = attitude_pair(preset, span, 0.01)
        for name, style, alpha in (("fd", "k-", 1.0), ("lag", "C1-", 0.6)):
            r = runs[name]
            x = r["t"] / (60.0 if orbit else 1.0)
            label = "FD model" if name == "fd" else "lag (Eq 1)"
            axes[0, col].plot(x, np.degrees(r["theta"]), style, lw=0.9, alpha=alpha, label=f"θ, {label}")
            axes[1, col].plot(x, r["T_TID"], style, lw=0.6, alpha=alpha, label=f"T_TID, {label}")
        axes[0, col].set_title(f"{TITLES[preset]}: " + ("one orbit" if orbit else "sunrise at t = 0"), fontsize=9)
        axes[0, col].set_ylabel("θ [deg]")
        axes[1, col].set_ylabel("T_TID [N m]")
        for ax in axes[:, col]:
            ax.set_xlabel("time [min]" if orbit else "time [s]")
        if not orbit:
            axes[1, col].set_xlim(0.0, span)
    path = _save(fig, directory / f"fd_attitude_{'orbit' if orbit else 'sunrise'}.png")
    plt.close(fig)
    return path


def write_all(directory: Path) -> list[Path]:
    """Every figure of docs/thermal.md into ``directory``."""
    plt = _pyplot()
    return [step_figure(plt, directory, "solar_panel"), step_figure(plt, directory, "boom"),
            face_capacity_figure(plt, directory), orbit_figure(plt, directory),
            attitude_figure(plt, directory, orbit=False), attitude_figure(plt, directory, orbit=True)]


def main(argv: list[str] | None = None) -> int:
    """Print :func:`summary` and :func:`paper_rows`, write the figures into DIR (default docs/figures)."""
    import json

    argv = sys.argv[1:] if argv is None else argv
    directory = Path(argv[0] if argv else "docs/figures")
    directory.mkdir(parents=True, exist_ok=True)
    print(json.dumps({"summary": summary(), "paper_rows": paper_rows()}, indent=1, default=float))
    for path in write_all(directory):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
