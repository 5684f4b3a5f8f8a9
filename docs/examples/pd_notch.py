"""PD attitude control with a notch at the appendage mode, designed with python-control on the linear export.

Run from the repository root (needs the optional ``control`` package):

    python docs/examples/pd_notch.py config/boom.yaml

1. The plant: ``linearize`` → ``to_control``, the u → (θ, θ̇) channels.
2. The design: a PD law u = −N(s) (K_p θ + K_d θ̇) on the rigid inertia I_sc
   (bandwidth ω_c, damping ratio 0.7), with an optional notch N(s) at the
   first coupled frequency f_system (the loop's resonance), discretised by
   Tustin with prewarping at the notch, sampled at ``sim.dt``.
3. The check: the loop is closed on the simulator itself, by stepping the
   :class:`~thermal_attitude.model.planar.plant.Plant` (the model the ROS node and the
   batch runner step) with the flux history of a sunrise and of one orbit with
   eclipses, and the pointing error θ is reported, with and without the notch.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

import control
import numpy as np

from thermal_attitude.model import loader
from thermal_attitude.model import params as P
from thermal_attitude.model.flux import OrbitSun
from thermal_attitude.model.linear import linearize, to_control
from thermal_attitude.model.planar.plant import Plant
from thermal_attitude.model.planar.presets import flux_history
from thermal_attitude.model.planar.simulate import simulate


@dataclass(frozen=True)
class Design:
    """The PD gains, the notch and the discrete controller (inputs θ, θ̇ → output u)."""

    Kp: float
    Kd: float
    f_notch: float | None
    controller: control.StateSpace
    phase_margin_deg: float
    closed_loop_radius: float


def notch(f_hz: float, depth_zeta: float = 0.02, width_zeta: float = 0.5) -> control.TransferFunction:
    """N(s) = (s² + 2ζ_z ω s + ω²)/(s² + 2ζ_p ω s + ω²): unit gain away from ω, ζ_z/ζ_p at ω."""
    w = 2 * math.pi * f_hz
    return control.tf([1.0, 2 * depth_zeta * w, w * w], [1.0, 2 * width_zeta * w, w * w])


def design(params: dict, bandwidth_ratio: float = 0.2, with_notch: bool = True) -> Design:
    """PD (+ notch) for ω_c = bandwidth_ratio × 2π f_system, on the exported model."""
    lin = linearize(params)
    plant = to_control(lin)[["theta", "theta_dot"], "u"]
    wc = bandwidth_ratio * 2 * math.pi * lin.f_system[0]
    Kp, Kd = lin.I_sc * wc**2, 2 * 0.7 * lin.I_sc * wc
    f_notch = lin.f_system[0] if with_notch else None
    shaping = notch(f_notch) if with_notch else control.tf([1.0], [1.0])
    law = control.ss(shaping) * control.ss([], [], [], [[Kp, Kd]])  # (θ, θ̇) → K_p θ + K_d θ̇ → N(s)
    loop = law * plant  # u → (θ, θ̇) → u, to be closed with negative feedback
    _, pm, *_ = control.stability_margins(loop)
    controller = control.c2d(law, lin.dt, method="tustin", prewarp_frequency=2 * math.pi * lin.f_system[0])
    closed = control.feedback(to_control(lin, discrete=True)[["theta", "theta_dot"], "u"], controller)
    return Design(Kp, Kd, f_notch, controller, float(pm), float(np.max(np.abs(closed.poles()))))


def closed_loop(params: dict, ctrl: control.StateSpace, flux, duration: float) -> dict[str, np.ndarray]:
    """Step the Plant with u_k = −(controller output) from (θ_k, θ̇_k), flux S(t_k) held over step k."""
    plant = Plant(params)
    Ac, Bc, Cc, Dc = (np.asarray(m, dtype=float) for m in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    xc = np.zeros(Ac.shape[0])
    K = int(round(duration / plant.dt))
    t = np.arange(K + 1) * plant.dt
    S = np.asarray(flux(t), dtype=float)
    theta, u_log = np.empty(K + 1), np.empty(K + 1)
    for k in range(K + 1):
        plant.set_flux(S[k])
        y = plant.outputs()
        e = np.array([y["theta"], y["theta_dot"]])
        u = -float((Cc @ xc + Dc @ e)[0])
        xc = Ac @ xc + Bc @ e
        theta[k], u_log[k] = y["theta"], u
        if k < K:
            plant.set_torque(u)
            plant.step()
    return {"t": t, "S": S, "theta": theta, "u": u_log}


def pointing(theta: np.ndarray) -> dict[str, float]:
    """Peak and RMS pointing error, rad."""
    return {"peak": float(np.max(np.abs(theta))), "rms": float(np.sqrt(np.mean(theta**2)))}


def scenarios(params: dict, sunrise_duration: float) -> dict[str, tuple]:
    """(flux history, duration) of the sunrise run and of one orbit with eclipses."""
    orbit = OrbitSun(params["sun.altitude"], params["sun.beta_deg"], params["thermal.S0"],
                     params["sun.start_phase_deg"], params["sun.shadow"])
    sunrise = P.validate({"sun.mode": "sunrise", "sun.sunrise_time": 0.0}, base=params)
    in_orbit = P.validate({"sun.mode": "orbit"}, base=params)
    return {"sunrise": (flux_history(sunrise), sunrise_duration), "orbit": (flux_history(in_orbit), orbit.period)}


def run(params: dict, sunrise_duration: float = 600.0, bandwidth_ratio: float = 0.2) -> dict:
    """Both designs through both scenarios: {(controller, scenario): pointing}, plus the designs.

    The controller is ``"PD"`` or ``"PD + notch"``; ``"none"`` is the uncontrolled spacecraft (batch simulate).
    """
    designs = {"PD": design(params, bandwidth_ratio, False), "PD + notch": design(params, bandwidth_ratio, True)}
    results = {}
    for name, (flux, duration) in scenarios(params, sunrise_duration).items():
        results[("none", name)] = pointing(simulate(params, duration=duration, flux=flux)["theta"])
        for label, d in designs.items():
            results[(label, name)] = pointing(closed_loop(params, d.controller, flux, duration)["theta"])
    return {"designs": designs, "pointing": results}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default="config/boom.yaml")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--sunrise-duration", type=float, default=600.0, help="s")
    ap.add_argument("--bandwidth-ratio", type=float, default=0.2, help="ω_c / (2π f_system)")
    args = ap.parse_args(argv)
    try:
        params = loader.load_config(args.config, args.set)
    except ValueError as exc:
        ap.error(str(exc))
    if "appendages.names" in params:
        ap.error(f"{args.config} is a 3-axis config; this example designs for the planar engine")
    out = run(params, args.sunrise_duration, args.bandwidth_ratio)
    for label, d in out["designs"].items():
        if d.f_notch is not None:
            label += f" at {d.f_notch:.4f} Hz"
        print(f"{label}: Kp = {d.Kp:.6g} N m/rad, Kd = {d.Kd:.6g} N m s/rad, phase margin {d.phase_margin_deg:.1f} deg,"
              f" closed-loop spectral radius {d.closed_loop_radius:.9f}")
    print(f"{'controller':<12}{'scenario':<10}{'peak |theta|, rad':>20}{'rms theta, rad':>20}")
    for (label, name), err in out["pointing"].items():
        print(f"{label:<12}{name:<10}{err['peak']:>20.9e}{err['rms']:>20.9e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
