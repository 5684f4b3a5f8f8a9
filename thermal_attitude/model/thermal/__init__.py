"""The family of thermal models of the appendage section: ΔT(t), M_T(t) and the time constant τ.

Owns: the first-order lag models of the paper (Eq 1–4, 23–27: :mod:`.lag`) and the finite-difference
conduction–radiation models that replace the lag (:mod:`.fd`, the boom tube :mod:`.fd_boom`, the honeycomb
panel :mod:`.fd_panel`).

May import: numpy, scipy and itself; never an engine (:mod:`thermal_attitude.model.planar`,
:mod:`thermal_attitude.model.spacecraft`), the schema or anything outside the model.  Both engines import it.
"""
