"""The paper reproduction: every number Johnston & Thornton report, beside ours, and their figures.

:func:`paper_table` runs both applications (the sunrise step at t = 0 of the
paper, 600 s, dt = 0.01 s, N = 5 modes, S0 = ``thermal.S0`` = 1367 W/m²,
which the paper does not state) and returns, per application, one entry per
quantity: ``{"ours": float, "paper": float | None, "rel_diff": float | None}``
with rel_diff = ours/paper − 1.  Names end in their unit.  Definitions:

``tau_s``          τ of Eq 2, L_char²ρc/k (boom: L_char = R; panel: the core thickness).
``tau_tube_s``     (boom) τ_tube of Eq 24, radiation linearised at S0.
``dT_ss_K``        steady ΔT at S0: Eq 23 with τ of Eq 2 (boom), Eq 26–27 (panel).
``M_Tss_Nm``       steady thermal moment: Eq 25 with E = EI/(πR³h) (boom), Eq 28 (panel).
``f_fixed_Hz``     fixed-base fundamental frequency (cantilever with tip mass).
``B``              Boley parameter, Eq 21, τ of Eq 2 and the fixed-base period.
``f_system_Hz``    fundamental of the free hub + appendage system (M, K of Eq 20).
``tip_qs_ss_m``    steady quasistatic tip displacement, Eq 14 at x = L with M_Tss.
``tip_pp_m``       tip oscillation peak to peak: max − min of tip − v_qs(L, t) over the run.
                   Reading: the paper describes the tip motion as "a quasistatic
                   displacement and superimposed oscillations" and quotes the oscillations'
                   peak to peak (for the decaying panel, the "maximum" one), i.e. the swing
                   about the quasistatic curve, not the range of the total displacement.
``f_tip_Hz``       frequency of tip − v_qs(L, t) from its upward zero crossings over
                   20 system periods after 10τ: measured on the signal, not an eigenvalue.
``theta_ss_deg``   steady quasistatic attitude angle, Eq 16.
``jitter_pp_deg``  as tip_pp_m, on θ − θ_qs (Eq 15): the "peak-to-peak amplitude" of
                   the oscillations superimposed on the pointing error.
``T_TID_peak_Nm``  max |T_TID| (Eq 10) over the run.  The impulse of M̈_T at the flux step
                   is excluded: the outputs are the finite part of T_TID between jumps.
                   The paper gives no value.

The run metrics are those of :mod:`thermal_attitude.studies.metrics` (the one definition,
shared with the parameter studies and ``make run``).  :func:`write_figures`
reproduces Figs 3–5 and 8–10 from the same runs, and the parameter studies of
Figs 6 and 11 through :func:`thermal_attitude.studies.sweep.paper_study`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model import params as P
from ..model.planar.presets import PRESETS, coupled_model, thermal_model
from ..model.planar.simulate import simulate
from . import metrics, sweep

DURATION = 600.0
"""Length of each application run, s."""

DT = 0.01
"""Output and physics step of the application runs, s."""

PAPER_TEXT = {
    "boom": {
        "tau_s": "22.02", "tau_tube_s": "21.93", "dT_ss_K": "11", "M_Tss_Nm": None, "f_fixed_Hz": "0.096",
        "B": "1.45", "f_system_Hz": "0.10", "tip_qs_ss_m": "-0.34", "tip_pp_m": "0.05", "f_tip_Hz": "0.10",
        "theta_ss_deg": "0.20", "jitter_pp_deg": "0.03", "T_TID_peak_Nm": None,
    },
    "solar_panel": {
        "tau_s": "1.99", "dT_ss_K": "3.3", "M_Tss_Nm": None, "f_fixed_Hz": "0.21", "B": "0.65",
        "f_system_Hz": "0.24", "tip_qs_ss_m": "-0.22", "tip_pp_m": "0.12", "f_tip_Hz": "0.24",
        "theta_ss_deg": "0.23", "jitter_pp_deg": "0.15", "T_TID_peak_Nm": None,
    },
}
"""The values printed in the paper's Applications section (None: not reported).  The boom's system
frequency is the 0.10 Hz the paper identifies with the combined-system fundamental; the panel's is
its 0.24 Hz oscillation frequency, which the Conclusions identify with the same mode.  Kept as printed
(the number of digits is the paper's precision)."""

PAPER = {app: {k: None if v is None else float(v) for k, v in rows.items()} for app, rows in PAPER_TEXT.items()}
"""PAPER_TEXT as numbers."""

LABELS = {
    "tau_s": "tau, Eq 2 [s]",
    "tau_tube_s": "tau_tube, Eq 24 [s]",
    "dT_ss_K": "DeltaT_ss [K]",
    "M_Tss_Nm": "M_Tss [N m]",
    "f_fixed_Hz": "fixed-base frequency [Hz]",
    "B": "Boley parameter B",
    "f_system_Hz": "system frequency [Hz]",
    "tip_qs_ss_m": "steady quasistatic tip [m]",
    "tip_pp_m": "tip oscillation p-p [m]",
    "f_tip_Hz": "tip oscillation frequency [Hz]",
    "theta_ss_deg": "theta_ss, Eq 16 [deg]",
    "jitter_pp_deg": "attitude jitter p-p [deg]",
    "T_TID_peak_Nm": "peak |T_TID| [N m]",
}
"""Row labels of the printed table."""

NOTES = {
    ("boom", "tau_tube_s"): "Eq 24 radiation term: 3.7% of 1/tau here, 0.4% in the paper",
    ("boom", "tip_qs_ss_m"): "prop. to M_Tss: Eq 25 with E = EI/(pi R^3 h) = 152 GPa",
    ("boom", "tip_pp_m"): "prop. to M_Tss (as tip_qs)",
    ("boom", "theta_ss_deg"): "prop. to M_Tss (as tip_qs)",
    ("boom", "jitter_pp_deg"): "prop. to M_Tss (as tip_qs)",
    ("solar_panel", "tau_s"): "1.99 s needs rho c/k 2.9% lower",
    ("solar_panel", "dT_ss_K"): "S0 not stated: 3.3 K needs S0 = 1303 W/m^2",
    ("solar_panel", "tip_qs_ss_m"): "prop. to DeltaT_ss",
    ("solar_panel", "tip_pp_m"): "prop. to DeltaT_ss",
    ("solar_panel", "theta_ss_deg"): "prop. to DeltaT_ss",
    ("solar_panel", "jitter_pp_deg"): "prop. to DeltaT_ss",
}
"""One-line causes of the gaps over 2 % (docs/validation.md has the computations)."""

TITLES = {"boom": "Boom with tip mass (stainless Bi-STEM, 7.5 m, 1.5 kg tip)",
          "solar_panel": "Solar panel (aluminium honeycomb, 7.5 m x 1.0 m)"}


@dataclass(frozen=True)
class Run:
    """One application: parameters, thermal and coupled models, the sunrise run and its metrics."""

    params: dict
    thermal: object
    model: object
    out: dict
    metrics: dict


def application_run(name: str, duration: float = DURATION, dt: float = DT, damping: str | None = None) -> Run:
    """The paper's sunrise run of one preset, with its :func:`~thermal_attitude.studies.metrics.run_metrics`.

    ``damping`` overrides the preset's ``appendage.damping`` (``modal``; ``distributed`` reads Eq 7 and 19 as
    printed).
    """
    p = P.validate({} if damping is None else {"appendage.damping": damping}, base=P.validate(PRESETS[name]))
    thermal = thermal_model(p)
    model = coupled_model(p, thermal)
    out = simulate(p, duration=duration, dt=dt)
    return Run(p, thermal, model, out, metrics.run_metrics(p, model, thermal, out))


def our_values(run: Run) -> dict[str, float]:
    """Every quantity of the table for one run (see the module docstring for the definitions)."""
    p, th, model, out, m = run.params, run.thermal, run.model, run.out, run.metrics
    dT_ss = th.dT_steady(p["thermal.S0"])
    values = {"tau_s": float(getattr(th, "tau_eq2", th.tau))}
    if hasattr(th, "tau_tube"):
        values["tau_tube_s"] = float(th.tau_tube)
    values.update({
        "dT_ss_K": float(dT_ss),
        "M_Tss_Nm": float(th.c_M * dT_ss),
        "f_fixed_Hz": m["f_fixed_Hz"],
        "B": m["B"],
        "f_system_Hz": m["f_system_Hz"],
        "tip_qs_ss_m": m["tip_qs_m"],
        "tip_pp_m": m["tip_pp_m"],
        "f_tip_Hz": metrics.measured_frequency(out["t"], metrics.tip_oscillation(model, out), model.tau,
                                               model.f_system),
        "theta_ss_deg": m["theta_ss_deg"],
        "jitter_pp_deg": m["jitter_pp_deg"],
        "T_TID_peak_Nm": m["T_TID_peak_Nm"],
    })
    return values


def paper_table(duration: float = DURATION, dt: float = DT, runs: dict[str, Run] | None = None) -> dict:
    """{"boom": {...}, "solar_panel": {...}}: per quantity {"ours", "paper", "rel_diff"} (SI, names end in units)."""
    runs = {name: application_run(name, duration, dt) for name in PAPER} if runs is None else runs
    table = {}
    for name, paper in PAPER.items():
        ours = our_values(runs[name])
        table[name] = {}
        for key, ref in paper.items():
            rel = None if ref is None else ours[key] / ref - 1.0
            table[name][key] = {"ours": ours[key], "paper": ref, "rel_diff": rel}
    return table


def format_table(table: dict) -> str:
    """The table as aligned text, with the cause of every gap over 2 %."""
    lines = []
    for name, rows in table.items():
        lines += ["", TITLES[name], f"  {'quantity':32s} {'paper':>9s} {'ours':>11s} {'rel. diff':>10s}  note"]
        for key, row in rows.items():
            paper = PAPER_TEXT[name][key] or "—"
            rel = "" if row["rel_diff"] is None else f"{100 * row['rel_diff']:+.1f}%"
            note = NOTES.get((name, key), "")
            lines.append(f"  {LABELS[key]:32s} {paper:>9s} {row['ours']:>11.4g} {rel:>10s}  {note}".rstrip())
    lines.append("")
    lines.append("Ours: S0 = 1367 W/m^2 (not stated in the paper), N = 5 modes, 600 s sunrise run at dt = 0.01 s.")
    return "\n".join(lines)


# --- figures ---------------------------------------------------------------------------------------

FIGURE_SPANS = {"boom": (200.0, 600.0), "solar_panel": (30.0, 600.0)}
"""Time axis of the ΔT figure and of the tip/attitude figures, s."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _time_figure(plt, path: Path, t, curves, ylabel: str, title: str, t_end: float, paper_level=None):
    """One response-vs-time figure: (label, values, style) curves, optional dotted paper steady value."""
    fig, ax = plt.subplots(figsize=(8, 4))
    keep = t <= t_end
    for label, y, style in curves:
        ax.plot(t[keep], np.asarray(y)[keep], style, lw=0.9, label=label)
    if paper_level is not None:
        ax.axhline(paper_level, color="k", ls=":", lw=1.0, label=f"paper steady value {paper_level:g}")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def response_figures(plt, directory: Path, runs: dict[str, Run]) -> list[Path]:
    """Figs 3–5 (boom) and 8–10 (panel): ΔT, tip displacement, attitude angle vs time."""
    numbers = {"boom": (3, 4, 5), "solar_panel": (8, 9, 10)}
    paths = []
    for name, (f_dT, f_tip, f_theta) in numbers.items():
        run, paper = runs[name], PAPER[name]
        out, model = run.out, run.model
        t = out["t"]
        span_dT, span = FIGURE_SPANS[name]
        label = "boom with tip mass" if name == "boom" else "solar panel"
        paths.append(_time_figure(plt, directory / f"fig{f_dT}_{name}_temperature.png", t,
                                  [("ΔT (Eq 1)", out["dT"], "C0-")], "ΔT [K]",
                                  f"Fig {f_dT}: temperature difference, {label}", span_dT, paper["dT_ss_K"]))
        paths.append(_time_figure(plt, directory / f"fig{f_tip}_{name}_tip.png", t,
                                  [("tip v(L, t)", out["tip"], "C0-"),
                                   ("quasistatic v_qs(L, t) (Eq 14)", model.tip_qs(out["M_T"]), "C1--")],
                                  "tip displacement [m]", f"Fig {f_tip}: tip displacement (body frame), {label}",
                                  span, paper["tip_qs_ss_m"]))
        paths.append(_time_figure(plt, directory / f"fig{f_theta}_{name}_attitude.png", t,
                                  [("θ", np.degrees(out["theta"]), "C0-"),
                                   ("θ_qs (Eq 15)", np.degrees(out["theta_qs"]), "C1--")],
                                  "attitude angle θ [deg]", f"Fig {f_theta}: attitude angle, {label}", span,
                                  paper["theta_ss_deg"]))
    return paths


def _study_figure(plt, path: Path, x, rows, xlabel: str, title: str, logx: bool, f_fixed=None):
    """Frequency, θ_ss and jitter of a parameter study against x (Figs 6 and 11)."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    col = {k: np.array([r[k] for r in rows]) for k in ("f_system_Hz", "f_measured_Hz", "theta_ss_deg",
                                                       "jitter_pp_deg")}
    axes[0].plot(x, col["f_system_Hz"], "C0o-", ms=4, label="system fundamental (eigenvalue)")
    axes[0].plot(x, col["f_measured_Hz"], "C1x", ms=6, label="measured from θ − θ_qs")
    if f_fixed is not None:
        axes[0].axhline(f_fixed, color="k", ls=":", lw=1.0, label=f"fixed-base {f_fixed:.4f} Hz")
    axes[0].set_ylabel("frequency [Hz]")
    axes[0].legend(fontsize=8)
    axes[1].plot(x, col["theta_ss_deg"], "C2o-", ms=4)
    axes[1].set_ylabel("θ_ss (Eq 16) [deg]")
    axes[2].plot(x, col["jitter_pp_deg"], "C3o-", ms=4)
    axes[2].set_ylabel("jitter p-p [deg]")
    axes[2].set_xlabel(xlabel)
    for ax in axes:
        ax.grid(True, alpha=0.3, which="both")
        if logx:
            ax.set_xscale("log")
    if not logx:
        axes[0].set_yscale("log")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def study_figures(plt, directory: Path, duration: float, dt: float, workers: int | None,
                  damping: str | None = None) -> list[Path]:
    """Figs 6 (boom, I_hub 125–12,500 kg m² against I_ratio) and 11 (panel, L = 1–30 m)."""
    overrides = {} if damping is None else {"appendage.damping": damping}
    fig6 = sweep.paper_study("fig6", duration=duration, dt=dt, workers=workers, overrides=overrides)
    fig11 = sweep.paper_study("fig11", duration=duration, dt=dt, workers=workers, overrides=overrides)
    f_fixed = fig6[0]["f_fixed_Hz"]
    return [
        _study_figure(plt, directory / "fig6_inertia_ratio.png", [r["I_ratio"] for r in fig6], fig6,
                      "inertia ratio I_ratio = I_hub / (I_boom + I_tip)",
                      "Fig 6: boom response vs inertia ratio (I_hub 125–12,500 kg m²)", True, f_fixed),
        _study_figure(plt, directory / "fig11_panel_length.png", [r["appendage.L"] for r in fig11], fig11,
                      "solar panel length L [m]", "Fig 11: solar panel response vs length", False),
    ]


def write_figures(directory, runs: dict[str, Run], duration: float = DURATION, dt: float = DT,
                  workers: int | None = None, damping: str | None = None) -> list[Path]:
    """Write Figs 3–6 and 8–11 as PNG into ``directory`` (created if missing); returns the paths.

    ``damping`` overrides the presets' damping reading in the studies of Figs 6 and 11 (the runs carry their own).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    return response_figures(plt, directory, runs) + study_figures(plt, directory, duration, dt, workers, damping)
