"""The planar engine: the paper's hub with one flexible appendage, the exact reference case.

Owns: the hub and appendage and the coupled Eq 18–20 model (:mod:`.coupled`), its propagators
(:mod:`.propagate`), the paper's parameter sets with their builders (:mod:`.presets`), the one-pass build of
a run and the finite-difference drive (:mod:`.assembly`), and, on it, the stepping plant (:mod:`.plant`) and
the batch run (:mod:`.simulate`), neither of which imports the other.

May import: numpy, scipy, the thermal models (:mod:`thermal_attitude.model.thermal`) and the shared pieces
(:mod:`~thermal_attitude.model.beam`, :mod:`~thermal_attitude.model.flux`); never the 3-axis engine
(:mod:`thermal_attitude.model.spacecraft`, which is built on this one), :mod:`~thermal_attitude.model.linear`,
nor anything outside the model.
"""
