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

The numbers are :func:`thermal_attitude.studies.metrics.run_metrics`, the definitions ``sweep`` and
``paper`` use.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..io.mcap_writer import log_simulation
from ..model import params as P
from ..model.planar.presets import BOOM, coupled_model, thermal_model
from ..model.planar.simulate import simulate
from ..studies.metrics import SETTLED_TAUS, run_metrics
from ..viz.view import log_simulation as rerun_log_simulation
from .tables import write_table


def boom_sunrise_params(duration: float = 600.0, dt: float = 0.01) -> dict:
    """The boom preset with a sunrise (0 → S0 step) at t = 0, validated."""
    return P.validate({"sun.mode": "sunrise", "sun.sunrise_time": 0.0, "sim.duration": duration, "sim.dt": dt},
                      base=P.validate(BOOM))


def summarize(params: dict, out: dict[str, np.ndarray]) -> dict[str, float]:
    """The :func:`~thermal_attitude.studies.metrics.run_metrics` of a sunrise run.

    Raises ValueError if the run is too short to hold a whole jitter period after the thermal transient.
    """
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    m = run_metrics(params, model, thermal, out)
    if math.isnan(m["f_measured_Hz"]):
        raise ValueError(f"run too short: need t well beyond {SETTLED_TAUS:g} tau = {SETTLED_TAUS * model.tau:.0f} s "
                         f"plus a few periods of {1.0 / model.f_system:.1f} s, got {out['t'][-1]:.0f} s")
    return m


def write_csv(out: dict[str, np.ndarray], path: Path) -> Path:
    """Every output column of the run as CSV (header row, SI units); returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_table(out, path)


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


def format_summary(m: dict[str, float], duration: float, files: dict[str, Path]) -> str:
    """The text printed at the end of the main job, from :func:`summarize`."""
    lines = [
        f"boom preset, sunrise at t = 0, {duration:g} s simulated (tau = {m['tau_s']:.2f} s, Boley B = {m['B']:.3f})",
        f"  theta_ss   {m['theta_ss_run_deg']:.4f} deg from the run (mean over whole periods, t > {SETTLED_TAUS:g} tau)"
        f"   {m['theta_ss_deg']:.4f} deg Eq 16",
        f"  jitter     {m['jitter_pp_deg']:.4f} deg peak to peak (theta - theta_qs)",
        f"  frequency  {m['f_measured_Hz']:.4f} Hz from the run's zero crossings"
        f"   {m['f_system_Hz']:.4f} Hz f_system (M, K)",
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
        summary = summarize(params, out)  # a run too short to measure fails here, before any file is written
        files = {"CSV": write_csv(out, args.out_dir / "boom_run.csv"),
                 "MCAP": write_mcap(out, params, args.out_dir / "boom_run.mcap"),
                 "Rerun": write_rrd(out, params, args.out_dir / "boom_run.rrd")}
        print(format_summary(summary, args.duration, files))
    except (ValueError, OSError) as exc:
        print(f"thermal_attitude.cli.demo: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
