"""Check 1: the 3-axis engine reduces to the planar engine (the paper's model) about a fixed axis.

With the appendage along +B1 rooted at R_sc, bending along B2 and the sun fixed in B along +B2, the spacecraft
turns about B3 only: 2 atan2(qz, qw), wz and Tz must equal the planar θ, θ̇ and T_TID (and the tip, ΔT, the
inertial momentum H), to 1e-9 of their maxima over 600 s.  The planar engine is the independent reference (its
own matrices, propagator and outputs); the 3-axis engine computes 3-vector coefficients, a split step and a
quaternion.
"""

import numpy as np
import pytest

from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import SOLAR_PANEL
from thermal_attitude.model.planar.simulate import simulate as simulate_planar
from thermal_attitude.model.spacecraft import config, simulate

TOL = 1e-9

PANEL_3AXIS = {
    "hub.J_hub": [1000.0, 0.0, 0.0, 0.0, 1000.0, 0.0, 0.0, 0.0, 1250.0],
    "appendages.names": ["panel"],
    "appendages.panel.kind": "panel",
    "appendages.panel.root": [1.0, 0.0, 0.0],
    "appendages.panel.axis": [1.0, 0.0, 0.0],
    "appendages.panel.normal": [0.0, 1.0, 0.0],
    **{f"appendages.panel.{k.split('.', 1)[1] if k.startswith('appendage.') else k}": v
       for k, v in SOLAR_PANEL.items() if not k.startswith("hub.")},
    "sun.frame": "body",
    "sun.direction": [0.0, 1.0, 0.0],
}


def _pairs(out, ref):
    return {
        "theta": (2.0 * np.arctan2(out["qz"], out["qw"]), ref["theta"]),
        "theta_dot": (out["wz"], ref["theta_dot"]),
        "T_TID": (out["Tz"], ref["T_TID"]),
        "H": (out["Hz"], ref["H"]),
    }


@pytest.mark.parametrize("damping", ["modal", "distributed"])
@pytest.mark.parametrize("case", ["boom", "panel"])
def test_planar_limit(case, damping):
    """Under either damping reading (the boom's per-mode ratios differ: ζ_n of its five modes)."""
    zeta_modes = [0.001, 0.002, 0.003, 0.004, 0.005] if case == "boom" else []
    if case == "boom":
        _, p3 = config.load_yaml("config/boom_3axis.yaml")
        _, pp = P.load_yaml("config/boom.yaml")
        app, dT = "boom", "boom.dT_1"
    else:
        p3 = config.validate(PANEL_3AXIS)
        _, pp = P.load_yaml("config/solar_panel.yaml")
        app, dT = "panel", "panel.dT"
    p3 = config.validate({f"appendages.{app}.damping": damping, f"appendages.{app}.zeta_modes": zeta_modes},
                         base=p3)
    pp = P.validate({"appendage.damping": damping, "appendage.zeta_modes": zeta_modes}, base=pp)
    out = simulate(p3, duration=600.0, dt=0.01)
    ref = simulate_planar(pp, duration=600.0, dt=0.01)
    pairs = _pairs(out, ref)
    pairs["tip"] = (out[f"{app}.tip_y"], ref["tip"])
    pairs["dT"] = (out[dT], ref["dT"])
    for name, (ours, theirs) in pairs.items():
        scale = np.max(np.abs(theirs))
        if name == "H":  # H = 0 throughout: compare with the scale of the appendage's own momentum
            scale = np.max(np.abs(out[f"{app}.hz"]))
        assert scale > 0.0
        err = np.max(np.abs(ours - theirs)) / scale
        assert err < TOL, f"{name}: max error {err:.3g} of its maximum {scale:.3g}"
    # the motion stays about B3: the other components vanish
    for col in ("qx", "qy", "wx", "wy", "Tx", "Ty", f"{app}.tip_x", f"{app}.tip_z"):
        assert np.max(np.abs(out[col])) == 0.0, col
    assert np.max(np.abs(ref["theta"])) > 1e-3  # the reference moved (0.2 deg class pointing error)
