"""Transient conduction–radiation models of the section: the semi-discrete system and its implicit integrator.

The paper replaces the section's heat transfer by a first-order lag (Eq 1) with τ from Eq 2 or Eq 24 and
says that a finite-element analysis gives a better τ.  The models here are that analysis, by finite
volumes: the section is cut into n cells (nodes), and energy conservation per node reads

    C dT/dt = a(S) − K T − e(T)

with C the nodes' heat capacities, K the conduction matrix (symmetric, rows summing to zero, so
conduction moves energy without creating it), a the absorbed solar power (linear in the flux S) and e
the emitted power (σT⁴ terms, nonlinear).  Per unit area for the panel, per unit length for the boom.

Time stepping is BDF2, the implicit equations solved by Newton's method.  The first step, and the step
after each jump of the flux (sunrise, sunset), is backward Euler: across the kink a jump makes in T(t)
BDF2 is only first-order accurate, backward Euler is second-order locally.  The Newton matrix
J = (γ/Δt) C + K + ∂e/∂T is tridiagonal for the panel and cyclic pentadiagonal for the boom's ring (dense
with the boom's inner radiation).  As in stiff ODE codes, J is kept between steps (modified Newton) and
refreshed at the current temperatures whenever the iteration contracts by less than
:data:`REFRESH_CONTRACTION` per iteration; at these steps ∂e/∂T is ≲ 10⁻³ of the conduction and capacity
terms, so J changes little, and its inverse, applied as one matrix product, is the cheapest solve for
n ≲ 100 nodes in Python.  BDF2 is L-stable, so the stiff conduction modes of fine cells are damped at any
step.  The flux is held over each step at its value at the step's start, as the structural propagators
hold it.  The steady state is solved by full Newton.

The output is the temperature difference that bends the section, ΔT = wᵀ T (linear in T), and the
thermal moment M_T = c_M ΔT with the same c_M as the lag models (Eq 25, Eq 28).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .lag import SIGMA_SB, BoomTubeThermal, HoneycombPanelThermal, check_flux

NEWTON_TOL = 1e-8
"""Newton stops when the estimated error of the temperatures left is below this, K."""

REFRESH_CONTRACTION = 0.05
"""Refresh the Newton matrix when an iteration shrinks the update by less than this factor."""

NEWTON_MAX_ITER = 30
"""Newton iterations before a step is declared failed."""

RESTART_JUMP = 0.05
"""A change of the absorbed power by more than this fraction between steps restarts BDF2 with a backward
Euler step: the temperatures' slope jumps there, and BDF2 across the kink would commit an O(Δt) error."""

STEPS_PER_TAU = 25
"""The automatic step: the largest multiple of the physics step not above τ / STEPS_PER_TAU."""


class FDThermal:
    """Semi-discrete section C dT/dt = a(S) − K T − e(T) with a BDF2–Newton integrator.

    Subclasses set ``capacity`` (n,), the conduction matrix ``K`` (n, n; symmetric, rows summing to zero,
    banded, cyclic for a ring), ``absorbed_per_flux`` (n,) with a = S × absorbed_per_flux,
    ``emission`` (n,) with the nodes' σT⁴ coefficients (e = emission σ T⁴), ``weights`` (n,) with
    ΔT = weights · T, ``lag`` (the lag model of the same section, which gives c_M and the nominal τ),
    ``S0`` (W/m²) and ``T_init`` (K).
    """

    capacity: np.ndarray
    K: np.ndarray
    absorbed_per_flux: np.ndarray
    emission: np.ndarray
    weights: np.ndarray
    lag: BoomTubeThermal | HoneycombPanelThermal
    S0: float
    T_init: float

    def _finish(self) -> None:
        """Precompute constants (call at the end of a subclass's __init__)."""
        self._e_coef = SIGMA_SB * self.emission
        self._steady_cache: dict[float, np.ndarray] = {}

    @property
    def n_nodes(self) -> int:
        """Number of nodes n."""
        return self.capacity.size

    @property
    def tau(self) -> float:
        """The lag model's time constant (Eq 2, or Eq 24 for the boom's ``tau_model = "tube"``), s."""
        return self.lag.tau

    @property
    def c_M(self) -> float:
        """dM_T/dΔT of the lag model (Eq 25 for the boom, Eq 28 for the panel), N m/K."""
        return self.lag.c_M

    # --- physics of one state ------------------------------------------------------------------------

    def absorbed(self, S: float) -> np.ndarray:
        """Absorbed solar power per node.

        Parameters
        ----------
        S : float
            Sun flux, W/m².

        Returns
        -------
        numpy.ndarray
            (n,) W per m² of panel or per m of boom.
        """
        return S * self.absorbed_per_flux

    def emitted(self, T: np.ndarray) -> np.ndarray:
        """Emitted power per node.

        Parameters
        ----------
        T : numpy.ndarray
            (n,) node temperatures, K.

        Returns
        -------
        numpy.ndarray
            (n,) W per m² of panel or per m of boom (the boom's includes the net inner exchange).
        """
        T = np.asarray(T, dtype=float)
        return self._emission_terms(T)

    def stored(self, T: np.ndarray) -> np.ndarray:
        """Stored energy Σ C_i T_i relative to 0 K.

        Parameters
        ----------
        T : numpy.ndarray
            (..., n) node temperatures, K.

        Returns
        -------
        numpy.ndarray
            (...,) J per m² of panel or per m of boom.
        """
        return np.asarray(T) @ self.capacity

    def delta_T(self, T: np.ndarray) -> np.ndarray:
        """The temperature difference that bends the section, ΔT = weights · T.

        Parameters
        ----------
        T : numpy.ndarray
            (..., n) node temperatures, K.

        Returns
        -------
        numpy.ndarray
            (...,) ΔT, K.
        """
        return np.asarray(T) @ self.weights

    def uniform(self, T: float | None = None) -> np.ndarray:
        """Uniform node temperatures.

        Parameters
        ----------
        T : float, optional
            The temperature, K (default ``T_init``).

        Returns
        -------
        numpy.ndarray
            (n,) K.
        """
        return np.full(self.n_nodes, self.T_init if T is None else float(T))

    def _emission_terms(self, T: np.ndarray) -> np.ndarray:
        """e(T), W."""
        T2 = T * T
        return self._e_coef * (T2 * T2)

    def jacobian(self, T: np.ndarray, g: float) -> np.ndarray:
        """The Newton matrix J = g C + K + ∂e/∂T.

        Parameters
        ----------
        T : numpy.ndarray
            (n,) node temperatures, K.
        g : float
            Capacity factor, 1/s (1/Δt for backward Euler, 1.5/Δt for BDF2, 0 for the steady state).

        Returns
        -------
        numpy.ndarray
            (n, n) W/K per m² or m.
        """
        return self.K + np.diag(g * self.capacity + 4.0 * self._e_coef * T**3)

    def _implicit(self, T: np.ndarray, g: float, source: np.ndarray, newton: NewtonState) -> np.ndarray:
        """Solve g C T + K T + e(T) = source for T by modified Newton from the guess T."""
        if newton.g != g:
            newton.refresh(self, T, g)
        theta, last = newton.theta, None  # the contraction seen last time estimates the first one
        for _ in range(NEWTON_MAX_ITER):
            delta = newton.J_inv @ (source - newton.A @ T - self._emission_terms(T))
            T = T + delta
            size = float(np.abs(delta).max())
            if last is not None:
                theta = size / last
                if theta > REFRESH_CONTRACTION:
                    newton.refresh(self, T, g)
            if theta < 1.0 and theta / (1.0 - theta) * size < NEWTON_TOL or size < 1e-3 * NEWTON_TOL:
                newton.theta = theta
                return T
            last = size
        raise ArithmeticError("thermal Newton iteration did not converge")

    # --- steady state --------------------------------------------------------------------------------

    def steady_state(self, S: float) -> np.ndarray:
        """Node temperatures in equilibrium with a flux held: K T + e(T) = a(S).

        Parameters
        ----------
        S : float
            Sun flux, W/m² (finite, ≥ 0).

        Returns
        -------
        numpy.ndarray
            (n,) K; zero for S = 0.  Cached per flux value.
        """
        S = check_flux(S)
        if S not in self._steady_cache:
            if S == 0.0:
                T = np.zeros(self.n_nodes)
            elif not np.any(self.emission > 0.0):
                raise ValueError("no steady state with radiation switched off (every emissivity is 0)")
            else:
                T = self._steady_newton(S)
            if len(self._steady_cache) > 4096:
                self._steady_cache.clear()
            self._steady_cache[S] = T
        return self._steady_cache[S]

    def _steady_newton(self, S: float) -> np.ndarray:
        """Full Newton on K T + e(T) = a(S) from the uniform temperature that emits what is absorbed."""
        T = np.full(self.n_nodes, (np.sum(self.absorbed(S)) / (SIGMA_SB * np.sum(self.emission))) ** 0.25)
        for _ in range(NEWTON_MAX_ITER):
            delta = np.linalg.solve(self.jacobian(T, 0.0), self.absorbed(S) - self.K @ T - self._emission_terms(T))
            T = T + delta
            if np.abs(delta).max() < 1e-9 * np.abs(T).max():  # converging quadratically: the error left is ~1e-18
                return T
        raise ArithmeticError(f"no steady thermal state found for S = {S:g} W/m^2")

    def dT_steady(self, S: float) -> float:
        """Steady ΔT for a flux held.

        Parameters
        ----------
        S : float
            Sun flux, W/m².

        Returns
        -------
        float
            K (for the panel, the Eq 26–27 solution).
        """
        return float(self.delta_T(self.steady_state(S)))

    # --- time stepping -------------------------------------------------------------------------------

    def auto_dt(self, dt_physics: float) -> float:
        """The automatic thermal step.

        Parameters
        ----------
        dt_physics : float
            Physics step, s.

        Returns
        -------
        float
            The largest whole multiple of ``dt_physics`` not above τ / STEPS_PER_TAU (at least one), s.
        """
        return dt_physics * max(1, math.floor(self.tau / (STEPS_PER_TAU * dt_physics) + 1e-9))

    def stepper(self, dt: float, T0: np.ndarray | None = None) -> FDStepper:
        """A stateful integrator.

        Parameters
        ----------
        dt : float
            Thermal step, s.
        T0 : numpy.ndarray, optional
            (n,) initial temperatures, K (default uniform ``T_init``).

        Returns
        -------
        FDStepper
        """
        return FDStepper(self, dt, self.uniform() if T0 is None else T0)

    def solve(self, S: np.ndarray, dt: float, T0: np.ndarray | None = None) -> np.ndarray:
        """A whole flux history.

        Parameters
        ----------
        S : numpy.ndarray
            (J,) fluxes S_j held over step j, W/m².
        dt : float
            Thermal step, s.
        T0 : numpy.ndarray, optional
            (n,) initial temperatures, K (default uniform ``T_init``).

        Returns
        -------
        numpy.ndarray
            (J+1, n) temperatures at t_j = j dt, K.
        """
        S = np.asarray(S, dtype=float)
        if not np.all(np.isfinite(S)) or np.any(S < 0.0):
            raise ValueError("sun flux S must be finite and >= 0 W/m^2")
        step = self.stepper(dt, T0)
        out = np.empty((S.size + 1, self.n_nodes))
        out[0] = step.T
        jumps = np.abs(np.diff(S)) > RESTART_JUMP * np.maximum(S[1:], S[:-1])
        for j, (a, jump) in enumerate(zip(np.outer(S, self.absorbed_per_flux), np.append(False, jumps),
                                          strict=True)):
            out[j + 1] = step.step_absorbed(a, restart=bool(jump))
        return out

    def periodic_state(self, flux: Callable[[np.ndarray], np.ndarray], period: float, dt: float,
                       T0: np.ndarray | None = None, tol: float = 1e-6, max_orbits: int = 400) -> np.ndarray:
        """The orbit-periodic state, found by iterating orbits (each from the previous one's end state).

        Parameters
        ----------
        flux : callable
            S(t) of an array of times, W/m², periodic with ``period``.
        period : float
            Orbit period, s.
        dt : float
            Thermal step, s (rounded so that a whole number of steps fills the period).
        T0 : numpy.ndarray, optional
            Start of the iteration, K (default uniform ``T_init``).
        tol : float
            The state must repeat to this, K.
        max_orbits : int
            ArithmeticError if it does not within this many orbits.

        Returns
        -------
        numpy.ndarray
            (n,) temperatures at t = 0, K.
        """
        steps = max(1, int(round(period / dt)))
        S = np.asarray(flux(np.arange(steps) * (period / steps)), dtype=float)
        T = self.uniform() if T0 is None else np.asarray(T0, dtype=float)
        for _ in range(max_orbits):
            T_end = self.solve(S, period / steps, T)[-1]
            change = float(np.max(np.abs(T_end - T)))
            T = T_end
            if change < tol:
                return T
        raise ArithmeticError(f"no periodic orbit state within {max_orbits} orbits (last change {change:.3g} K)")


class NewtonState:
    """The kept Newton matrix of one solve sequence: g, A = g C + K, J⁻¹ and the last contraction θ."""

    def __init__(self):
        self.g: float | None = None
        self.A: np.ndarray | None = None
        self.J_inv: np.ndarray | None = None
        self.theta = 1.0

    def refresh(self, model: FDThermal, T: np.ndarray, g: float) -> None:
        """The Newton matrix of ``model`` at temperatures T and capacity factor g."""
        self.g, self.A = g, model.K + np.diag(g * model.capacity)
        self.J_inv = np.linalg.inv(model.jacobian(T, g))
        self.theta = 1.0

    def copy(self) -> NewtonState:
        """An independent copy (the arrays are never changed in place, so they are shared)."""
        new = NewtonState()
        new.g, new.A, new.J_inv, new.theta = self.g, self.A, self.J_inv, self.theta
        return new


class FDStepper:
    """BDF2 with Newton for one :class:`FDThermal` (backward Euler first, after a flux jump or a new step)."""

    def __init__(self, model: FDThermal, dt: float, T0: np.ndarray):
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"thermal FD step must be finite and > 0 s, got {dt!r}")
        T0 = np.array(T0, dtype=float)
        if T0.shape != (model.n_nodes,) or not np.all(np.isfinite(T0)) or np.any(T0 < 0.0):
            raise ValueError(f"initial temperatures must be {model.n_nodes} finite values >= 0 K")
        self.model, self.dt = model, float(dt)
        self.T, self.T_prev, self.T_prev2 = T0, None, None
        self.newton = NewtonState()
        self.a_prev: np.ndarray | None = None
        self._C_bdf = (2.0 * model.capacity / self.dt, 0.5 * model.capacity / self.dt)
        self.dt_prev: float | None = None  # the steps that led to T and to T_prev
        self.dt_prev2: float | None = None
        self._fused: tuple | None = None  # (J⁻¹, dt, matrix) of :meth:`_bdf2_equal_steps`

    def snapshot(self) -> tuple:
        """The whole integrator state, for :meth:`restore`."""
        return (self.T, self.T_prev, self.T_prev2, self.a_prev, self.dt, self._C_bdf, self.dt_prev, self.dt_prev2,
                self.newton.copy())

    def restore(self, state: tuple) -> None:
        """Return to a :meth:`snapshot` (the steps from there are then repeated exactly)."""
        (self.T, self.T_prev, self.T_prev2, self.a_prev, self.dt, self._C_bdf, self.dt_prev, self.dt_prev2,
         newton) = state
        self.newton = newton.copy()

    def set_step(self, dt: float) -> None:
        """Take the next steps at ``dt`` (s): BDF2 with variable steps (keep dt / previous step < 1 + √2)."""
        if dt != self.dt:
            if not (math.isfinite(dt) and dt > 0.0):
                raise ValueError(f"thermal FD step must be finite and > 0 s, got {dt!r}")
            self.dt = float(dt)
            self._C_bdf = (2.0 * self.model.capacity / self.dt, 0.5 * self.model.capacity / self.dt)

    def restart_at(self, T: np.ndarray) -> None:
        """Continue from temperatures T (K) without history: the next step is backward Euler."""
        self.T, self.T_prev, self.T_prev2 = np.asarray(T, dtype=float), None, None

    def step(self, S: float) -> np.ndarray:
        """Advance one step with a flux held.

        Parameters
        ----------
        S : float
            Sun flux, W/m² (finite, ≥ 0; ValueError otherwise).

        Returns
        -------
        numpy.ndarray
            (n,) the new temperatures, K.
        """
        return self.step_absorbed(self.model.absorbed(check_flux(S)))

    def step_absorbed(self, a: np.ndarray, restart: bool | None = None) -> np.ndarray:
        """Advance one step with the absorbed power per node held.

        Parameters
        ----------
        a : numpy.ndarray
            (n,) absorbed power per node, W per m² or m.
        restart : bool, optional
            Whether the absorbed power jumped (by more than RESTART_JUMP) since the last step, which makes
            this step backward Euler; None compares a with the last step's.

        Returns
        -------
        numpy.ndarray
            (n,) the new temperatures, K.
        """
        T, T1, T2 = self.T, self.T_prev, self.T_prev2
        if restart is None and self.a_prev is not None:
            change = np.abs(a - self.a_prev).max()
            restart = change > RESTART_JUMP * max(np.abs(a).max(), np.abs(self.a_prev).max())
        if restart:
            T1 = T2 = None  # the flux jumped: restart
        if T1 is not None and T2 is not None and self.dt == self.dt_prev == self.dt_prev2:
            T_new = self._bdf2_equal_steps(a)
            self.T_prev2, self.T_prev, self.T, self.a_prev = T1, T, T_new, a
            return T_new
        if T1 is None:  # backward Euler: C (T − T_n)/dt = f(T)
            g, source, guess = 1.0 / self.dt, a + self.model.capacity * T / self.dt, T
        elif self.dt == self.dt_prev:  # BDF2: C (3T − 4T_n + T_{n−1})/(2 dt) = f(T); guess through the last states
            g, source = 1.5 / self.dt, a + self._C_bdf[0] * T - self._C_bdf[1] * T1
            guess = 2.0 * T - T1 if T2 is None or self.dt_prev2 != self.dt else 3.0 * (T - T1) + T2
        else:  # variable-step BDF2, ω = dt/dt_prev: C((1+2ω)T − (1+ω)²T_n + ω²T_{n−1})/((1+ω) dt) = f(T)
            w = self.dt / self.dt_prev
            g = (1.0 + 2.0 * w) / ((1.0 + w) * self.dt)
            source = a + self.model.capacity * ((1.0 + w) * T - w * w / (1.0 + w) * T1) / self.dt
            guess = T + w * (T - T1)
        T_new = self.model._implicit(guess, g, source, self.newton)
        self.T_prev2, self.T_prev, self.T, self.a_prev = T1, T, T_new, a
        self.dt_prev2, self.dt_prev = self.dt_prev, self.dt
        return T_new


    def _bdf2_equal_steps(self, a: np.ndarray) -> np.ndarray:
        """The common step: BDF2 on equal steps from the quadratic predictor, its first Newton iteration one product.

        With h = (T, T_{n−1}, T_{n−2}), the guess is (3, −3, 1)·h and the BDF2 source minus A·guess is
        a + [C₀ − 3A, 3A − C₁, −A] h, so the first update J⁻¹(source − A guess − e(guess)) is J⁻¹(a − e) plus a
        fixed matrix times h; the matrix is kept until J⁻¹ or the step changes.  Further iterations, if the
        error estimate asks for them, are those of :meth:`FDThermal._implicit`.
        """
        m, nw, n = self.model, self.newton, self.T.size
        g = 1.5 / self.dt
        if nw.g != g:  # a new capacity factor: the general path refreshes the Newton matrix
            source = a + self._C_bdf[0] * self.T - self._C_bdf[1] * self.T_prev
            return m._implicit(3.0 * (self.T - self.T_prev) + self.T_prev2, g, source, nw)
        if self._fused is None or self._fused[0] is not nw.J_inv or self._fused[1] != self.dt:
            eye = np.eye(n)
            A, (C0, C1) = nw.A, self._C_bdf
            H = np.hstack((np.diag(C0) - 3.0 * A, 3.0 * A - np.diag(C1), -A))
            self._fused = (nw.J_inv, self.dt, np.vstack((nw.J_inv @ H, np.hstack((3.0 * eye, -3.0 * eye, eye)))))
        y = self._fused[2] @ np.concatenate((self.T, self.T_prev, self.T_prev2))
        guess = y[n:]
        delta = nw.J_inv @ (a - m._emission_terms(guess)) + y[:n]
        T_new = guess + delta
        size, theta = float(np.abs(delta).max()), nw.theta
        if theta < 1.0 and theta / (1.0 - theta) * size < NEWTON_TOL or size < 1e-3 * NEWTON_TOL:
            return T_new
        source = a + self._C_bdf[0] * self.T - self._C_bdf[1] * self.T_prev
        return m._implicit(T_new, g, source, nw)


class ThermalSchedule:
    """Thermal steps on a physics grid of step ``dt``, shared by the batch run and the stepping plant.

    A thermal step spans one physics step when the flux has just changed, so that a ramp sampled by the
    physics is followed step by step (not as a staircase of long thermal steps, which would excite the
    structure where the smooth ramp does not), and then doubles at each step while the flux holds, up to m
    (variable-step BDF2, whose step ratio must stay below 1 + √2).  A change between boundaries ends the
    current thermal step there: the temperatures are the step's line at that instant, and a new step starts
    from them with the new flux.  Each step gives ΔT at its start and its slope; ΔT is linear over the step.

    Parameters
    ----------
    model : FDThermal
        The thermal model.
    m : int
        Physics steps per thermal step while the flux holds.
    dt : float
        Physics step, s.
    T0 : numpy.ndarray
        (n,) temperatures at the first boundary, K.
    redo : bool
        Keep what :meth:`redo` needs (the stepping plant; a batch run knows its fluxes in advance).
    """

    def __init__(self, model: FDThermal, m: int, dt: float, T0: np.ndarray, redo: bool = False):
        self.model, self.m, self.dt = model, int(m), float(dt)
        self.stepper = model.stepper(self.m * self.dt, T0)
        self.length = self.m
        self._keep = redo
        self._dT_end: float | None = None  # ΔT at the end of the last step, the next one's start
        self._S_last: float | None = None  # the flux of the last step

    def start(self, k: int, S: float, changed: bool) -> tuple[float, float, int]:
        """A thermal step from a physics step with the flux held.

        Parameters
        ----------
        k : int
            The physics step it starts at.
        S : float
            Sun flux held over it, W/m² (finite, ≥ 0).
        changed : bool
            Whether S differs from step k − 1's (the step is then one physics step long).

        Returns
        -------
        tuple[float, float, int]
            ΔT at the start (K), its slope over the step (K/s) and the step's length in physics steps.
        """
        st = self.stepper
        if self._keep:  # before the step is chosen: a redo may choose another
            self._at_start = st.snapshot(), self.length, self._dT_end, self._S_last
        length = 1 if changed else min(self.m, 2 * self.length)
        st.set_step(length * self.dt)
        self.k0, self.length = k, length
        self._T_start = st.T
        weights = self.model.weights
        dT_start = float(st.T @ weights) if self._dT_end is None else self._dT_end
        last, self._S_last = self._S_last, S
        jump = last is not None and abs(S - last) > RESTART_JUMP * max(S, last)
        self._dT_end = float(st.step_absorbed(S * self.model.absorbed_per_flux, jump) @ weights)
        return dT_start, (self._dT_end - dT_start) / st.dt, length

    def redo(self, S: float, changed: bool) -> tuple[float, float, int]:
        """The flux changed at the step's start: take the step again with S."""
        state, self.length, self._dT_end, self._S_last = self._at_start
        self.stepper.restore(state)
        return self.start(self.k0, S, changed)

    def cut(self, k: int, S: float) -> tuple[float, float, int]:
        """The flux changed to S at physics step k inside the step: end the step there and start the next."""
        frac = (k - self.k0) / self.length
        self.stepper.restart_at(self._T_start + frac * (self.stepper.T - self._T_start))
        self._dT_end = None
        return self.start(k, S, True)
