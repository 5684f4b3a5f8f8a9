"""The stateful plant: one model, one exact propagator, the current inputs.

This is what the ROS node, the batch runner and the tests all step.  Inputs
are the sun flux S (W/m²) and the external torque u on the hub (N m); both are
held over each physics step.  Time advances in whole steps of ``dt``, so sim
time is exactly ``k dt``.

With a finite-difference thermal model the plant steps it with the physics:
at every thermal boundary it takes one implicit thermal step with the flux
held, m physics steps long (:func:`~thermal_attitude.model.planar.presets.fd_start`)
or one when the flux has just changed, and drives the structure with ΔT linear
over it through the first-order-hold propagator, exactly as
:func:`~thermal_attitude.model.planar.simulate.simulate` does for a whole history
(:class:`~thermal_attitude.model.thermal.fd.ThermalSchedule`).  A flux set on
a boundary redoes the step that starts there; one set between boundaries ends
the current step at that instant.  Its parts are built in one pass
(:func:`~thermal_attitude.model.planar.assembly.assemble`), as the batch run's are.
"""

from __future__ import annotations

import math

import numpy as np

from ..thermal.fd import ThermalSchedule
from ..thermal.lag import check_flux
from .assembly import assemble, lag_target
from .coupled import SCALAR_OUTPUTS


class Plant:
    """Coupled hub + appendage plant for a validated parameter set (see :mod:`thermal_attitude.model.params`).

    Parameters
    ----------
    params : dict
        A validated parameter set.
    dt : float, optional
        Physics step, s (``sim.dt`` by default).
    """

    def __init__(self, params: dict, dt: float | None = None):
        self.params = dict(params)
        self.dt = float(self.params["sim.dt"] if dt is None else dt)
        parts = assemble(self.params, self.dt)
        self.thermal, self.model, self.propagator, self.fd = parts.thermal, parts.model, parts.propagator, parts.fd
        if self.fd:
            self.fd_steps, self._T0, self._ramp_column = parts.fd_steps, parts.T0, parts.ramp_column
            self._Psi_ramp = self.propagator.Psi_ramp
        self.reset()

    def reset(self) -> None:
        """Back to rest, no flux, no torque, t = 0; ΔT = 0, or the FD model's initial temperatures."""
        self.k = 0
        self.z = self.propagator.initial_state()
        self.S = 0.0
        self.u = 0.0
        self._w = np.zeros(2)
        self._w_dot = 0.0
        if self.fd:
            self._schedule = ThermalSchedule(self.thermal, self.fd_steps, self.dt, self._T0, redo=True)
            self.z[-1] = self.thermal.delta_T(self._T0)
            self._S_held = None  # the flux of the last physics step
            self._thermal_step(self._schedule.start(0, self.S, False))

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.k * self.dt

    @property
    def temperatures(self) -> np.ndarray | None:
        """FD node temperatures at the end of the current thermal step, K (None for a lag model)."""
        return self._schedule.stepper.T if self.fd else None

    def set_flux(self, S: float) -> None:
        """Hold the sun flux from the next step on (FD models: from the thermal step that starts next).

        Parameters
        ----------
        S : float
            W/m², finite and ≥ 0 (ValueError otherwise, the plant unchanged).
        """
        if self.fd:
            S = check_flux(S)
            if S != self.S:
                self.S = S
                if self.k == self._schedule.k0:  # redo the thermal step that starts now
                    self._thermal_step(self._schedule.redo(S, self._S_held is not None and S != self._S_held))
                else:  # end the current one here
                    self._thermal_step(self._schedule.cut(self.k, S))
            return
        target = self.thermal.dT_steady(S)  # validates S
        self.S = float(S)
        self._w[0] = target

    def set_torque(self, u: float) -> None:
        """Hold the external hub torque from the next step on.

        Parameters
        ----------
        u : float
            N m, finite (ValueError otherwise, the plant unchanged).
        """
        u = float(u)
        if not math.isfinite(u):
            raise ValueError(f"control torque must be finite, got {u!r}")
        self.u = u
        self._w[1] = u

    def step(self, n: int = 1) -> None:
        """Advance physics steps with the held inputs.

        Parameters
        ----------
        n : int
            Number of steps of ``dt`` (lag models: one product with Ψⁿ, :meth:`ExactPropagator.advance`).
        """
        if not self.fd:
            if n > 0:
                self.z = self.propagator.advance(self.z, self._w, n)
                self.k += n
            return
        n_state = self.z.size
        for _ in range(n):
            zr = self._Psi_ramp @ np.concatenate((self.z, self._w, (self._w_dot, 0.0)))
            self.z, self._w = zr[:n_state], zr[n_state : n_state + 2]
            self.k += 1
            self._S_held = self.S
            if self.k - self._schedule.k0 == self._schedule.length:
                self._thermal_step(self._schedule.start(self.k, self.S, False))

    def rates(self) -> np.ndarray:
        """Ẋ = (θ̇, q̇_1 … q̇_N) at the current state and held inputs, Ẋ = M⁻¹(P + G Ṁ_T)."""
        m, n = self.model, self.model.n_dof
        M_T_dot = m.c_M * (self._w[0] - self.z[2 * n]) / m.tau
        return m.M_inv @ (self.z[n : 2 * n] + m.G * M_T_dot)

    def set_state(self, X, X_dot, dT: float) -> None:
        """Stand at coordinates X = (θ, q), rates Ẋ and ΔT under the held inputs (lag models).

        The momenta follow from this model, P = M Ẋ − G Ṁ_T with Ṁ_T = c_M (ΔT_target − ΔT)/τ; sim time is
        not moved.  ValueError for a finite-difference thermal model (its temperature field is not set here).
        """
        if self.fd:
            raise ValueError("set_state needs a lag thermal model (the FD temperature field is not part of it)")
        m, n = self.model, self.model.n_dof
        X, X_dot, dT = np.asarray(X, dtype=float), np.asarray(X_dot, dtype=float), float(dT)
        if X.shape != (n,) or X_dot.shape != (n,):
            raise ValueError(f"X and X_dot must have N_modes + 1 = {n} entries, got {X.size} and {X_dot.size}")
        M_T_dot = m.c_M * (self._w[0] - dT) / m.tau
        self.z = np.concatenate((X, m.M @ X_dot - m.G * M_T_dot, (dT,)))

    def _thermal_step(self, step: tuple[float, float, int]) -> None:
        """The lag target's ramp over a thermal step (ΔT at its start, slope, length)."""
        dT_j, slope, _ = step
        self._w[0], self._w_dot = lag_target(dT_j, slope, self.model.tau, 0.0), slope

    @property
    def max_ahead(self) -> int:
        """Steps :meth:`samples_ahead` covers at once (0: not available, a finite-difference thermal model)."""
        return 0 if self.fd else self.propagator.horizon

    def peek(self, n: int) -> dict[str, float]:
        """The outputs (as :meth:`outputs`) n steps on with the held inputs, the plant not moved (lag models).

        :meth:`step` (n) then reaches the same state by the same product, bit for bit.
        """
        if self.fd:
            raise ValueError("peek needs a lag thermal model (the FD model steps boundary by boundary)")
        y = self.model.output_map @ np.concatenate((self.propagator.advance(self.z, self._w, n), self._w))
        out = dict(zip(SCALAR_OUTPUTS, y.tolist(), strict=True))
        out["t"], out["S"], out["u"] = (self.k + n) * self.dt, self.S, self.u
        return out

    def samples_ahead(self, n: int, count: int):
        """The outputs n, 2n, … count·n steps on with the held inputs, the plant standing at each as it is yielded.

        Parameters
        ----------
        n, count : int
            Steps between samples and how many (count·n ≤ :attr:`max_ahead`); stop iterating to stay at the
            last sample yielded.

        Yields
        ------
        dict[str, float]
            As :meth:`outputs`.  All count states come from one product (:meth:`ExactPropagator.ahead`).
        """
        if self.fd:
            raise ValueError("samples_ahead needs a lag thermal model (the FD model steps boundary by boundary)")
        rows = self.propagator.ahead(self.z, self._w, n, count)
        outputs = (rows @ self.model.output_map.T).tolist()
        n_state = self.propagator.n_state
        for row, y in zip(rows, outputs, strict=True):
            self.z = row[:n_state]
            self.k += n
            out = dict(zip(SCALAR_OUTPUTS, y, strict=True))
            out["t"], out["S"], out["u"] = self.t, self.S, self.u
            yield out

    def outputs(self) -> dict[str, float]:
        """Scalar outputs at the current time (see :meth:`CoupledModel.outputs`), plus t and S.

        Returns
        -------
        dict[str, float]
            The :data:`~thermal_attitude.model.planar.coupled.SCALAR_OUTPUTS` and ``t`` (s), ``S`` (W/m²),
            ``u`` (N m).
        """
        y = self.model.output_map @ np.concatenate((self.z, self._w))
        if self.fd:
            y = y + self._ramp_column * self._w_dot
        out = dict(zip(SCALAR_OUTPUTS, y.tolist(), strict=True))
        out["t"] = self.t
        out["S"] = self.S
        out["u"] = self.u
        return out

    def shape(self, x) -> np.ndarray:
        """Deflected shape at the current time (Eq 17).

        Parameters
        ----------
        x : array_like
            Stations along the appendage, m.

        Returns
        -------
        numpy.ndarray
            v(x), m.
        """
        return self.model.shape(self.z, x)
