"""The compiled step bound to one model and step size, and the model of a parameter set.

:class:`Stepper` holds the exact zero-order-hold matrices of the linear sub-flow (:meth:`.SpacecraftModel.discretise`)
and the rotation terms in the packed form of :func:`.kernel.advance`; the stepping plant and the batch run both
step through it, so they follow the same trajectory.
"""

from __future__ import annotations

import math

import numpy as np

from ..planar.coupled import Appendage
from ..planar.presets import thermal_model
from .config import appendage_params, hub_inertia
from .dynamics import SpacecraftModel
from .geometry import AppendageGeometry
from .incidence import dcm
from .kernel import advance


def build_model(p: dict) -> SpacecraftModel:
    """The :class:`SpacecraftModel` of a validated 3-axis parameter set (:func:`.config.validate`).

    The slope feedback's reference gain (:mod:`.slope`) is the one at the initial attitude and the configured
    sun direction in full sun.
    """
    geos, thermals, feedback = [], [], []
    for name in p["appendages.names"]:
        a = appendage_params(p, name)
        geos.append(AppendageGeometry.place(name, a["kind"], Appendage.from_params(a), a["root"], a["axis"],
                                            a["normal"]))
        thermals.append(thermal_model(a))
        feedback.append(a["thermal.slope_feedback"])
    model = SpacecraftModel.build(hub_inertia(p), geos, thermals, feedback)
    return model.with_slope_gain(model.slope.gains(sun_in_body(p), 1.0, p["sun.S0"])) if any(feedback) else model


def sun_in_body(p: dict) -> np.ndarray:
    """The configured sun direction in B at the initial attitude (s_B = C(q₀)ᵀ s_N, or s itself if fixed in B)."""
    s = np.asarray(p["sun.direction"], dtype=float)
    return s if p["sun.frame"] == "body" else dcm(np.asarray(p["initial.quaternion"], dtype=float)).T @ s


class Stepper:
    """The compiled step of one model and step size: exact linear sub-flow matrices plus the rotation terms.

    With slope feedback it holds two linear steps: at the reference gain (full sun) and without feedback (dark).
    """

    def __init__(self, model: SpacecraftModel, dt: float, S0: float, body_frame: bool):
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        self.model, self.dt, self.S0, self.body_frame = model, float(dt), float(S0), bool(body_frame)
        models = (model, model.with_slope_gain(np.zeros_like(model.slope.G_ref))) if model.layout.n_e else (model,)
        self.F = np.ascontiguousarray(np.array([np.block([[Phi, Gamma], [Phi_phi, Gamma_phi]])
                                                for Phi, Gamma, Phi_phi, Gamma_phi in
                                                (m.discretise(self.dt) for m in models)]))
        A_wH, A_wP, A_wT = model.rotation_terms()
        self.R = np.ascontiguousarray(np.hstack((A_wH, A_wP, A_wT * model.kappa)))
        self.table = model.table.arrays()
        self.slope = (*model.slope.kernel_arrays(), np.zeros((len(model.appendages), 2, 2)))
        self._no_record = (np.empty((0, model.n_state)), np.empty((0, 4)), np.empty((0, model.n_input)),
                           np.empty((0, len(model.appendages))))
        self._no_targets = (np.empty((0, model.layout.n_dir)), np.zeros(model.layout.n_dir, dtype=np.bool_))

    def advance(self, z, q, n_steps, nu, sun, u, record=None, held=None, every: int = 1) -> None:
        """Step (z, q) in place; ``nu`` (n,), ``sun`` (n, 3), ``u`` (n, 3) per step or n = 1; records (Z, Q, W, S).

        With a record, the samples 0, every, 2 every, … n_steps go to its rows 0, 1, … (n_steps a multiple of
        ``every``).

        ``held`` = (targets (n_steps+1, n_dir), mask (n_dir,)) overrides the incidence's targets where mask is
        True (the finite-difference appendages, :class:`.thermal_fd.FDDrive`).
        """
        lay = self.model.layout
        Z, Q, W, S = self._no_record if record is None else record
        targets, mask = self._no_targets if held is None else held
        advance(z, q, int(n_steps), int(every), self.dt, self.S0, self.body_frame, lay.n_q, lay.n_dir, self.F, self.R,
                *self.table, self.slope, nu, sun, u, targets, mask, Z, Q, W, S)
