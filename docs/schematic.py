"""Draw docs/figures/schematic.png: the hub, the appendage and the frames of the model.

Run: ``python docs/schematic.py``.  The deflected shape is the boom preset's
v(x) at t = 60 s after sunrise, computed by the core; v is drawn 5x and the hub rotation 20x.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from thermal_attitude.model import params as P  # noqa: E402
from thermal_attitude.model.planar.plant import Plant  # noqa: E402
from thermal_attitude.model.planar.presets import BOOM  # noqa: E402

SCALE = 5.0
HUB_SCALE = 20.0


def main() -> None:
    """Simulate 60 s of the boom sunrise and draw the spacecraft."""
    plant = Plant(P.validate(dict(BOOM)))
    plant.set_flux(plant.params["thermal.S0"])
    plant.step(6000)
    R, L = plant.params["hub.R_sc"], plant.params["appendage.L"]
    x = np.linspace(0.0, L, 200)
    v = SCALE * plant.shape(x)
    th = HUB_SCALE * plant.outputs()["theta"]
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    fig, ax = plt.subplots(figsize=(9, 4.2))
    ax.add_patch(plt.Circle((0, 0), R, fc="#c9d6e3", ec="k"))
    ax.annotate("", xy=(L + R + 1.2, 0), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "0.5"})
    ax.text(L + R + 1.25, -0.1, "$I_1$", color="0.4")
    ax.annotate("", xy=(0, 2.0), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "0.5"})
    ax.text(0.05, 2.05, "$I_2$", color="0.4")
    b1 = rot @ np.array([L + R + 0.8, 0.0])
    b2 = rot @ np.array([0.0, 1.6])
    ax.annotate("", xy=b1, xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "tab:blue"})
    ax.text(*(b1 + [0.05, 0.05]), "$B_1$", color="tab:blue")
    ax.annotate("", xy=b2, xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "tab:blue"})
    ax.text(*(b2 + [0.05, 0.0]), "$B_2$", color="tab:blue")
    ax.plot(*(rot @ np.vstack((R + x, np.zeros_like(x)))), "k--", lw=0.8, label="undeformed")
    ax.plot(*(rot @ np.vstack((R + x, v))), color="tab:red", lw=2.5, label=f"v(x, t) x{SCALE:g}")
    tip = rot @ np.array([R + L, v[-1]])
    ax.plot(*tip, "ks", ms=8, label="tip mass")
    for xs in np.linspace(R + 0.5, R + L - 0.5, 8):
        ax.annotate("", xy=(xs, 0.6), xytext=(xs, 1.4), arrowprops={"arrowstyle": "->", "color": "orange"})
    ax.text(R + L / 2 - 1.0, 1.5, "sun flux S(t) on the upper face", color="darkorange")
    ax.text(-0.55, -0.25, "hub\n$I_{hub}$", fontsize=9)
    ax.text(R + L / 2, -0.9, "appendage: $\\rho A$, $EI$, thermal moment $M_T(t)$", ha="center")
    ax.text(-0.2, 1.2, "θ", color="tab:blue", fontsize=13)
    ax.set_aspect("equal")
    ax.set_xlim(-1.5, L + R + 2.2)
    ax.set_ylim(-1.6, 2.4)
    ax.axis("off")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(f"Hub + cantilevered appendage heated by the sun; v x{SCALE:g}, hub rotation θ x{HUB_SCALE:g}")
    out = ROOT / "docs" / "figures" / "schematic.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    print(out)


if __name__ == "__main__":
    main()
