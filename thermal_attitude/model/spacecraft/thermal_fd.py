"""Finite-difference thermal models in the 3-axis engine: each FD appendage heated by its incident flux.

An appendage whose ``thermal.model`` is ``honeycomb_panel_fd`` or ``boom_tube_fd`` is stepped with the
physics, as in the planar :class:`~thermal_attitude.model.planar.plant.Plant`: at every thermal boundary (each
m physics steps) the sun in B, s_B = C(q)ᵀ s, gives its incident flux, it takes one implicit thermal step
with that flux held, and its ΔT per bending direction, linear over the next m physics steps, drives the
engine's lag state.  The coupling stays one way.

* **Panel** (normal n): S = ν S0 |n·s_B| is absorbed by the face towards the sun, the upper face
  (node 0) for n·s_B > 0, the lower one otherwise (with the same absorptivity); each face keeps its own
  emissivity.  ΔT along n is T_upper − T_lower.
* **Boom** (directions b_1 = n, b_2 = a × n): the component of the sun across the axis,
  s_⊥ = s_B − (a·s_B) a, gives S = ν S0 |s_⊥| arriving from φ_s = atan2(s_⊥·b_2, s_⊥·b_1) in the
  section; the gradient's components along b_1, b_2 are the ring's first cosine and sine coefficients.

The engine's step holds its inputs (zero-order hold) and its lag state obeys τ dΔT/dt = target − ΔT, so
the target of physics step i is the one that lands ΔT exactly on the line at the step's end:
target_i = (ΔT_{i+1} − e^{−dt/τ} ΔT_i)/(1 − e^{−dt/τ}).  ΔT then equals the FD model's at every sample;
between samples it is exponential instead of linear, a difference of O(dt²) in M_T.
"""

from __future__ import annotations

import math

import numpy as np

from ..planar.presets import fd_start
from ..thermal.fd import FDThermal
from .config import appendage_params


def _sun_body(q: np.ndarray, s: np.ndarray, body_frame: bool) -> np.ndarray:
    """s_B = C(q)ᵀ s, or s when the sun is fixed in B."""
    if body_frame:
        return np.asarray(s, dtype=float)
    w, x, y, z = q
    C = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return C.T @ np.asarray(s, dtype=float)


class FDDrive:
    """The FD appendages of one :class:`~.dynamics.SpacecraftModel`: steppers, thermal step, held targets.

    Parameters
    ----------
    model : SpacecraftModel
        The assembled model (its ``thermals`` decide which appendages are FD).
    params : dict
        The validated 3-axis parameters (each FD appendage's ``thermal.fd_*`` keys, the ``sun.*`` orbit).
    dt : float
        Physics step, s.
    """

    def __init__(self, model, params: dict, dt: float):
        self.model, self.dt = model, float(dt)
        self.fd = [i for i, th in enumerate(model.thermals) if isinstance(th, FDThermal)]
        sun = {k: v for k, v in params.items() if k.startswith("sun.")}
        starts = [fd_start({**appendage_params(params, model.appendages[i].name), **sun,
                            "thermal.S0": params["sun.S0"]}, model.thermals[i], self.dt) for i in self.fd]
        self.m = min(m for m, _ in starts)
        self._T0 = [T0 for _, T0 in starts]
        lay = model.layout
        self.mask = np.zeros(lay.n_dir, dtype=np.bool_)
        for i in self.fd:
            self.mask[lay.dirs[i]] = True
        self.decay = np.exp(-self.dt / model.tau)
        self.reset()

    @staticmethod
    def needed(model) -> bool:
        """Whether any appendage of ``model`` has a finite-difference thermal model."""
        return any(isinstance(th, FDThermal) for th in model.thermals)

    def reset(self) -> None:
        """Every FD appendage back to its initial temperatures."""
        self.steppers = [self.model.thermals[i].stepper(self.m * self.dt, T0) for i, T0 in zip(self.fd, self._T0,
                                                                                               strict=True)]

    def delta_T(self) -> np.ndarray:
        """ΔT per bending direction of the FD appendages' current temperatures (0 for the others), K."""
        out = np.zeros(self.model.layout.n_dir)
        for i, st in zip(self.fd, self.steppers, strict=True):
            out[self.model.layout.dirs[i]] = self._components(i, st.T)
        return out

    def _components(self, i: int, T: np.ndarray) -> np.ndarray:
        th = self.model.thermals[i]
        if self.model.appendages[i].kind == "panel":
            return np.array([th.delta_T(T)])
        return np.array([th.delta_T(T), th.delta_T_sin(T)])

    def _absorbed(self, i: int, s_B: np.ndarray, flux: float) -> np.ndarray:
        """Absorbed power per node of FD appendage i for the body-frame sun s_B and flux ν S0."""
        geo, th = self.model.appendages[i], self.model.thermals[i]
        if geo.kind == "panel":
            c = float(geo.directions[0] @ s_B)
            a = np.zeros(th.n_nodes)
            a[0 if c >= 0.0 else -1] = th.absorptivity * flux * abs(c)
            return a
        across = s_B - float(geo.axis @ s_B) * geo.axis
        size = float(np.linalg.norm(across))
        if size == 0.0:
            return np.zeros(th.n_nodes)
        phi = math.atan2(float(geo.directions[1] @ across), float(geo.directions[0] @ across))
        return flux * size * th.absorption_profile(phi)

    def snapshot(self) -> list:
        """The steppers' states, for :meth:`restore`."""
        return [st.snapshot() for st in self.steppers]

    def restore(self, states: list) -> None:
        """Back to a :meth:`snapshot`."""
        for st, state in zip(self.steppers, states, strict=True):
            st.restore(state)

    def plan(self, q: np.ndarray, sun: np.ndarray, flux: float, body_frame: bool) -> tuple[np.ndarray, np.ndarray]:
        """One thermal step of every FD appendage; the held targets of the next m physics steps.

        Parameters
        ----------
        q : numpy.ndarray
            Attitude at the boundary (scalar-first quaternion of B relative to N).
        sun : numpy.ndarray
            Unit sun vector, in N (in B when ``body_frame``).
        flux : float
            ν S0, W/m².
        body_frame : bool
            Whether ``sun`` is fixed in B.

        Returns
        -------
        tuple[numpy.ndarray, numpy.ndarray]
            (targets, mask): targets (m + 1, n_dir) held over the next m physics steps (row m repeats row
            m − 1, for the record of the last sample), used where mask (n_dir,) is True.
        """
        s_B = _sun_body(q, sun, body_frame)
        start = self.delta_T()
        for i, st in zip(self.fd, self.steppers, strict=True):
            st.step_absorbed(self._absorbed(i, s_B, flux))
        end = self.delta_T()
        frac = np.arange(self.m + 1)[:, None] / self.m
        line = start + frac * (end - start)
        targets = np.zeros((self.m + 1, self.mask.size))
        targets[: self.m] = (line[1:] - self.decay * line[:-1]) / (1.0 - self.decay)
        targets[self.m] = targets[self.m - 1]
        targets[:, ~self.mask] = 0.0
        return targets, self.mask
