"""The main job (``make run``): the boom preset through a sunrise at t = 0, then a short summary.

``python -m thermal_attitude.cli.demo`` simulates the paper's Bi-STEM boom (Table 1) on the paper's hub for
600 s at dt = 0.01 s with the exact propagator, writes every output to ``out/boom_run.csv``, the
plant's telemetry topics to ``out/boom_run.mcap``, a Rerun recording to ``out/boom_run.rrd`` and prints:

- θ_ss measured from the run (θ averaged over whole oscillation periods once the thermal transient has
  died out, t > 10 τ) next to Eq 16's closed form;
- the jitter θ − θ_qs peak to peak (the oscillation about the quasistatic response, Eq 15);
- the jitter frequency counted from the run's zero crossings next to f_system, the fundamental
  unconstrained eigenfrequency of Eq 20's M, K;
- the Boley parameter B (Eq 21) and where the outputs are.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.mcap_writer import log_simulation
from ..model import params as P
from ..model.presets import BOOM, coupled_model, thermal_model
from ..model.simulate import simulate
from ..viz.view import log_simulation as rerun_log_simulation
from .simulate import write_table

SETTLED_TAUS = 10.0
"""θ_ss and the frequency are measured after t > SETTLED_TAUS τ, where θ_qs is within e^-10 of θ_ss (Eq 15)."""


@dataclass(frozen=True)
class Summary:
    """The headline numbers of one sunrise run (angles in rad, frequencies in Hz, τ in s)."""

    theta_ss_run: float
    theta_ss_eq16: float
    jitter_pp: float
    f_jitter_run: float
    f_system: float
    boley: float
    tau: float


def boom_sunrise_params(duration: float = 600.0, dt: float = 0.01) -> dict:
    """The boom preset with a sunrise (0 → S0 step) at t = 0, validated."""
    return P.validate({"sun.mode": "sunrise", "sun.sunrise_time": 0.0, "sim.duration": duration, "sim.dt": dt},
                      base=P.validate(BOOM))


def upward_crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times where y crosses zero going up, linearly interpolated between samples."""
    neg = y < 0.0
    k = np.nonzero(neg[:-1] & ~neg[1:])[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def summarize(params: dict, out: dict[str, np.ndarray]) -> Summary:
    """Measure θ_ss, jitter and its frequency from a sunrise run and compute their closed forms.

    Raises ValueError if the run is too short to hold two jitter periods after the thermal transient.
    """
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    t, theta = out["t"], out["theta"]
    jitter = theta - out["theta_qs"]
    settled = t > SETTLED_TAUS * model.tau
    crossings = upward_crossings(t[settled], jitter[settled])
    if crossings.size < 3:
        raise ValueError(f"run too short: need t well beyond {SETTLED_TAUS:g} tau = {SETTLED_TAUS * model.tau:.0f} s "
                         f"plus a few periods of {1.0 / model.f_system:.1f} s, got {t[-1]:.0f} s")
    window = (t >= crossings[0]) & (t <= crossings[-1])
    theta_ss_run = np.trapezoid(theta[window], t[window]) / (t[window][-1] - t[window][0])
    M_Tss = thermal.c_M * thermal.dT_steady(params["thermal.S0"])
    return Summary(
        theta_ss_run=float(theta_ss_run),
        theta_ss_eq16=float(model.theta_ss(M_Tss)),
        jitter_pp=float(jitter.max() - jitter.min()),
        f_jitter_run=float((crossings.size - 1) / (crossings[-1] - crossings[0])),
        f_system=model.f_system,
        boley=model.boley,
        tau=model.tau,
    )


def write_csv(out: dict[str, np.ndarray], path: Path) -> Path:
    """Every output column of the run as CSV (header row, SI units); returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_table(out, str(path))
    return path


def write_mcap(out: dict[str, np.ndarray], params: dict, path: Path) -> Path:
    """The run as the plant's telemetry topics in a rosbag2-compatible MCAP; returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    log_simulation(out, path, params)
    return path


def write_rrd(out: dict[str, np.ndarray], params: dict, path: Path) -> Path:
    """The run as a Rerun recording with the project's blueprint; returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rerun_log_simulation(out, coupled_model(params), mode="save", path=str(path))
    return path


def format_summary(s: Summary, duration: float, files: dict[str, Path]) -> str:
    """The text printed at the end of the main job."""
    deg = math.degrees
    lines = [
        f"boom preset, sunrise at t = 0, {duration:g} s simulated (tau = {s.tau:.2f} s, Boley B = {s.boley:.3f})",
        f"  theta_ss   {deg(s.theta_ss_run):.4f} deg from the run (mean over whole periods, t > {SETTLED_TAUS:g} tau)"
        f"   {deg(s.theta_ss_eq16):.4f} deg Eq 16",
        f"  jitter     {deg(s.jitter_pp):.4f} deg peak to peak (theta - theta_qs)",
        f"  frequency  {s.f_jitter_run:.4f} Hz from the run's zero crossings   {s.f_system:.4f} Hz f_system (M, K)",
        "outputs:",
        *(f"  {what:<10} {path}" for what, path in files.items()),
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the main job; returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m thermal_attitude.cli.demo", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="seconds of sim time (default 600)")
    ap.add_argument("--dt", type=float, default=0.01, help="step, s (default 0.01)")
    ap.add_argument("--out-dir", type=Path, default=Path("out"), help="where outputs go (default ./out)")
    args = ap.parse_args(argv)
    try:
        params = boom_sunrise_params(args.duration, args.dt)
        out = simulate(params)
        files = {"CSV": write_csv(out, args.out_dir / "boom_run.csv"),
                 "MCAP": write_mcap(out, params, args.out_dir / "boom_run.mcap"),
                 "Rerun": write_rrd(out, params, args.out_dir / "boom_run.rrd")}
        print(format_summary(summarize(params, out), args.duration, files))
    except (ValueError, OSError) as exc:
        print(f"thermal_attitude.cli.demo: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
