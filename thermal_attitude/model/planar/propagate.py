"""Time stepping of the coupled model.

:class:`ExactPropagator` discretises ż = A z + Bw w exactly for inputs w held
over each step (zero-order hold): z_{k+1} = Φ z_k + Γ w_k with
[Φ Γ; 0 I] = expm([A Bw; 0 0] dt).  Φ and Γ are computed once per model and
step size, so every step size is stable and a flux step that lands on the
grid is integrated without error.  :meth:`ExactPropagator.run` propagates
whole input histories; runs of constant input are evaluated as blocks of
precomputed matrix powers, which is what makes the batch path fast.

First-order hold: for inputs w(t) = w_k + ẇ_k (t − t_k), linear over each
step, the same construction on the input and its slope as extra states,
[Φ Γ Γ₁; 0 I dt I; 0 0 I] = expm([A Bw 0; 0 0 I; 0 0 0] dt), is exact
(:meth:`ExactPropagator.step_ramp`, :meth:`ExactPropagator.run_ramps`).  That
is how a ΔT(t) computed elsewhere (the finite-difference thermal models),
piecewise linear between its samples, drives the structure: the lag state
follows ΔT exactly when the held target is ΔT + τ dΔT/dt.

:class:`CentralDifference` is the paper's reference integrator (Applications
section) applied to Eq 20, with the M̈_T impulse at flux jumps applied as a
velocity jump.  It is conditionally stable (dt < 2/ω_max).
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.linalg import expm

from .coupled import CoupledModel

BLOCK_ENTRIES = 120_000
"""Size budget (matrix entries) of the precomputed powers used by :meth:`ExactPropagator.run`."""


def matrix_powers(Psi: np.ndarray, b: int) -> np.ndarray:
    """Ψ¹ … Ψᵇ as a (b, size, size) array, by doubling: Ψ^(m+j) = Ψ^j Ψ^m for j = 1 … m."""
    P = np.empty((b, *Psi.shape))
    P[0] = Psi
    m = 1
    while m < b:
        k = min(m, b - m)
        P[m : m + k] = P[:k] @ P[m - 1]
        m += k
    return P


class _BlockPowers:
    """Runs of ẑ_{j+1} = Ψ ẑ_j for an augmented state ẑ whose first n entries are the model state."""

    def __init__(self, Psi: np.ndarray, n: int):
        self.Psi, self.n = Psi, n
        self._powers: np.ndarray | None = None
        self._power_list: list[np.ndarray] | None = None  # (Ψʲ)ᵀ, j = 1 … b: views of the stacked powers
        self._every: dict[int, np.ndarray] = {}  # m -> [(Ψᵐ)ᵀ (Ψ²ᵐ)ᵀ …] up to the horizon

    def powers_T(self) -> np.ndarray:
        """[Ψ¹ᵀ Ψ²ᵀ … Ψᵇᵀ] as one (size, b·size) matrix; b from BLOCK_ENTRIES, 16 … 512."""
        if self._powers is None:
            size = self.Psi.shape[0]
            P = matrix_powers(self.Psi, int(np.clip(BLOCK_ENTRIES // size**2, 16, 512)))
            self._powers = np.ascontiguousarray(P.transpose(2, 0, 1).reshape(size, -1))
        return self._powers

    @property
    def horizon(self) -> int:
        """b: the most steps one stored power covers."""
        return self.powers_T().shape[1] // self.Psi.shape[0]

    def advance(self, start: np.ndarray, m: int) -> np.ndarray:
        """Ψᵐ ẑ for m ≥ 0: one product with a stored power for m ≤ b, chained by Ψᵇ beyond."""
        if self._power_list is None:
            powers_T, size = self.powers_T(), self.Psi.shape[0]
            self._power_list = [powers_T[:, j * size : (j + 1) * size] for j in range(powers_T.shape[1] // size)]
        powers, b = self._power_list, len(self._power_list)
        while m > b:
            start = start @ powers[-1]
            m -= b
        return start @ powers[m - 1] if m > 0 else start

    def every(self, start: np.ndarray, m: int, count: int) -> np.ndarray:
        """(Ψᵐ ẑ, Ψ²ᵐ ẑ, … Ψ^(count·m) ẑ) as (count, size) rows, from one product (count·m ≤ b)."""
        if not 1 <= m * count <= self.horizon:
            raise ValueError(f"{count} x {m} steps at once: at most {self.horizon} steps")
        size = self.Psi.shape[0]
        stacked = self._every.get(m)
        if stacked is None:
            stacked = self._every[m] = self.powers_T().reshape(size, -1, size)[:, m - 1 :: m].reshape(size, -1)
        return (start @ stacked[:, : count * size]).reshape(count, size)

    def fill(self, Z: np.ndarray, k0: int, k1: int, start: np.ndarray) -> None:
        """Fill Z[k0+1 … k1] (model states) from the augmented state ``start`` at k0.

        ẑ_{k0+ib+j} = Ψʲ ẑ_{k0+ib}: the block starts are stepped by Ψᵇ, then every state of every block
        comes from one product with the stacked powers.
        """
        n, size = self.n, start.size
        powers_T = self.powers_T()
        b = powers_T.shape[1] // size
        count = k1 - k0
        if count <= b:  # one block: only the powers needed
            Z[k0 + 1 : k1 + 1] = (start @ powers_T[:, : count * size]).reshape(count, size)[:, :n]
            return
        n_blocks = -(-count // b)
        starts = np.empty((n_blocks, size))
        starts[0] = start
        step_b_T = powers_T[:, (b - 1) * size :]  # (Ψᵇ)ᵀ
        for i in range(1, n_blocks):
            starts[i] = starts[i - 1] @ step_b_T
        states = (starts @ powers_T).reshape(n_blocks * b, size)
        Z[k0 + 1 : k1 + 1] = states[:count, :n]


class ExactPropagator:
    """Exact discretisation of a :class:`CoupledModel`: zero-order hold, and first-order hold on request.

    Parameters
    ----------
    model : CoupledModel
        The coupled model (Eq 18–20 in state-space form).
    dt : float
        Step, s (finite, > 0).
    """

    def __init__(self, model: CoupledModel, dt: float):
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        self.model = model
        self.dt = float(dt)
        A, Bw = model.state_space()
        n, m = A.shape[0], Bw.shape[1]
        aug = np.zeros((n + m, n + m))
        aug[:n, :n], aug[:n, n:] = A, Bw
        self.Psi = expm(aug * self.dt)
        self.Psi[n:, :n] = 0.0
        self.Psi[n:, n:] = np.eye(m)
        self.Phi, self.Gamma = self.Psi[:n, :n], self.Psi[:n, n:]
        self._zoh = _BlockPowers(self.Psi, n)
        self._foh: _BlockPowers | None = None

    @property
    def n_state(self) -> int:
        """Length of the state z."""
        return self.Phi.shape[0]

    def initial_state(self) -> np.ndarray:
        """The state at rest with ΔT = 0 (before sunrise)."""
        return np.zeros(self.n_state)

    def step(self, z: np.ndarray, w: np.ndarray) -> np.ndarray:
        """One step with the inputs held over it.

        Parameters
        ----------
        z : numpy.ndarray
            State (X, P, ΔT).
        w : numpy.ndarray
            Inputs (ΔT_target, u).

        Returns
        -------
        numpy.ndarray
            The state one step later.
        """
        return self.Phi @ z + self.Gamma @ w

    def advance(self, z: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
        """The state n steps on with the inputs held over all of them.

        Parameters
        ----------
        z : numpy.ndarray
            State at the start.
        w : numpy.ndarray
            Inputs (ΔT_target, u) held over the n steps.
        n : int
            Number of steps, ≥ 0.

        Returns
        -------
        numpy.ndarray
            Ψⁿ (z, w) restricted to the state: one product with a stored power for n ≤ :attr:`horizon`.
        """
        return self._zoh.advance(np.concatenate((z, w)), n)[: self.n_state]

    def ahead(self, z: np.ndarray, w: np.ndarray, n: int, count: int) -> np.ndarray:
        """The states n, 2n, … count·n steps on with the inputs held, each with w appended.

        Parameters
        ----------
        z, w : numpy.ndarray
            State and held inputs (ΔT_target, u) at the start.
        n, count : int
            Steps between the states, and how many (count·n ≤ :attr:`horizon`).

        Returns
        -------
        numpy.ndarray
            (count, n_state + 2) rows (z, w), from one product with the stored powers.
        """
        return self._zoh.every(np.concatenate((z, w)), n, count)

    @property
    def horizon(self) -> int:
        """The most steps :meth:`advance` and :meth:`ahead` cover with one product (the block length b)."""
        return self._zoh.horizon

    def run(self, z0: np.ndarray, W: np.ndarray) -> np.ndarray:
        """A whole history of held inputs (zero-order hold).

        Parameters
        ----------
        z0 : numpy.ndarray
            State at step 0.
        W : numpy.ndarray
            (K, 2) inputs (ΔT_target, u) held over each step.

        Returns
        -------
        numpy.ndarray
            (K+1, n_state) states z_0 … z_K.
        """
        W = np.asarray(W, dtype=float)
        K, n = W.shape[0], self.n_state
        Z = np.empty((K + 1, n))
        Z[0] = z0
        changes = np.flatnonzero(np.any(W[1:] != W[:-1], axis=1)) + 1
        bounds = np.concatenate(([0], changes, [K]))
        for k0, k1 in itertools.pairwise(bounds):
            self._zoh.fill(Z, k0, k1, np.concatenate((Z[k0], W[k0])))
        return Z

    @property
    def Psi_ramp(self) -> np.ndarray:
        """The first-order-hold step of the augmented state (z, w, ẇ): expm([A Bw 0; 0 0 I; 0 0 0] dt)."""
        return self._ramp().Psi

    def _ramp(self) -> _BlockPowers:
        """The block powers of :attr:`Psi_ramp`, built on first use."""
        if self._foh is None:
            A, Bw = self.model.state_space()
            n, m = A.shape[0], Bw.shape[1]
            aug = np.zeros((n + 2 * m, n + 2 * m))
            aug[:n, :n], aug[:n, n : n + m] = A, Bw
            aug[n : n + m, n + m :] = np.eye(m)
            Psi = expm(aug * self.dt)
            Psi[n:, :n] = 0.0  # the input block is exactly [I dt I; 0 I]
            Psi[n:, n:] = np.block([[np.eye(m), self.dt * np.eye(m)], [np.zeros((m, m)), np.eye(m)]])
            self._foh = _BlockPowers(Psi, n)
        return self._foh

    def step_ramp(self, zr: np.ndarray) -> np.ndarray:
        """One first-order-hold step.

        Parameters
        ----------
        zr : numpy.ndarray
            Augmented state (z, w, ẇ): the input w rises by ẇ dt over the step.

        Returns
        -------
        numpy.ndarray
            The augmented state one step later (w advanced by ẇ dt).
        """
        return self.Psi_ramp @ zr

    def run_ramps(self, z0: np.ndarray, knots: np.ndarray, W: np.ndarray, W_dot: np.ndarray, K: int) -> np.ndarray:
        """States z_0 … z_K for inputs linear between knots (first-order hold); returns (K+1, n_state).

        Parameters
        ----------
        z0 : numpy.ndarray
            State at step 0.
        knots : numpy.ndarray
            Increasing step indices, the first 0, at which the input's line changes.
        W, W_dot : numpy.ndarray
            (len(knots), 2): from step ``knots[i]`` to the next knot (or K) the input is
            w(t) = W[i] + W_dot[i] (t − t_knot).
        K : int
            Number of steps.

        Returns
        -------
        numpy.ndarray
            (K+1, n_state) states.  The states at the knots are stepped one after the other by Ψᵐ;
            the states between come from one product with the stacked powers.
        """
        foh = self._ramp()
        n, size = self.n_state, foh.Psi.shape[0]
        Z = np.empty((K + 1, n))
        Z[0] = z0
        bounds = np.append(np.asarray(knots, dtype=int), K)
        lengths = np.diff(bounds)
        L = int(lengths.max())
        if L > 4096:  # long segments: block by block
            for i, (k0, k1) in enumerate(itertools.pairwise(bounds)):
                foh.fill(Z, k0, k1, np.concatenate((Z[k0], W[i], W_dot[i])))
            return Z
        rows = matrix_powers(foh.Psi, L)[:, :n, :]  # Ψʲ, model-state rows only, j = 1 … L
        to_next = {int(m): rows[m - 1].T.copy() for m in np.unique(lengths)}
        starts = np.empty((lengths.size, size))
        starts[:, n : n + 2], starts[:, n + 2 :] = W, W_dot
        z = np.asarray(z0, dtype=float)
        for i, length in enumerate(lengths.tolist()):
            starts[i, :n] = z
            z = starts[i] @ to_next[length]
        states = (starts @ rows.reshape(L * n, size).T).reshape(lengths.size, L, n)
        if np.all(lengths[:-1] == L):  # equal segments (a shorter last one): the states are contiguous
            Z[1:] = states.reshape(-1, n)[:K]
        else:
            Z[1:] = states[np.arange(L) < lengths[:, None]]
        return Z


class CentralDifference:
    """The paper's central difference method on M Ẍ + C Ẋ + K X = F (Eq 20)."""

    def __init__(self, model: CoupledModel, dt: float):
        omega_max = float(np.sqrt(np.max(np.linalg.eigvals(np.linalg.solve(model.M, model.K)).real)))
        if not dt < 2.0 / omega_max:
            raise ValueError(f"central difference needs dt < 2/omega_max = {2.0 / omega_max:.3g} s, got {dt}")
        self.model = model
        self.dt = float(dt)

    def _force(self, M_T_dot: float, u: float) -> np.ndarray:
        """F = G M̈_T + D Ṁ_T + e0 u of Eq 20, with M̈_T = −Ṁ_T/τ between flux jumps."""
        F = self.model.G * (-M_T_dot / self.model.tau) + self.model.D * M_T_dot
        F[0] += u
        return F

    def run(self, W: np.ndarray) -> np.ndarray:
        """States z_0 … z_K (same layout as the exact propagator) for held inputs W (K, 2).

        ΔT is advanced exactly; X by central differences; Ẋ (and so P) by the
        central difference of X, so z is comparable with the exact states.
        Where a held input jumps at t_k, the force at t_k is the mean of its
        one-sided limits (the midpoint rule over the step around t_k); sampling
        the right limit instead would make the method first order and break
        the conservation of H by O(dt).
        """
        mdl, dt = self.model, self.dt
        W = np.asarray(W, dtype=float)
        K, n = W.shape[0], mdl.n_dof
        decay = np.exp(-dt / mdl.tau)
        kappa = mdl.c_M / mdl.tau
        lhs = mdl.M / dt**2 + mdl.C / (2.0 * dt)
        X = np.zeros((K + 2, n))
        X_back = np.zeros((K + 1, n))  # X_{k-1} as used at step k (after any velocity jump)
        dT = np.zeros(K + 1)
        X_prev = np.zeros(n)
        target_prev, u_prev = 0.0, 0.0
        F_right = {}  # right-limit forces at the steps where an input jumps
        for k in range(K + 1):
            target, u = W[min(k, K - 1)]
            M_T_dot = kappa * (target - dT[k])
            if target != target_prev:  # impulse of M̈_T: velocity jump at t_k
                X_prev = X_prev - dt * mdl.velocity_jump(target - target_prev)
                # the finite force jumps at t_k too: sample it as the mean of its one-sided limits
                F_right[k] = self._force(M_T_dot, u)
                M_T_dot = 0.5 * (M_T_dot + kappa * (target_prev - dT[k]))
                target_prev = target
            elif u != u_prev:
                F_right[k] = self._force(M_T_dot, u)
            F = self._force(M_T_dot, 0.5 * (u + u_prev))  # held torque: mean of the one-sided limits at t_k
            u_prev = u
            rhs = F - (mdl.K - 2.0 * mdl.M / dt**2) @ X[k] - (mdl.M / dt**2 - mdl.C / (2.0 * dt)) @ X_prev
            X_back[k] = X_prev
            X_prev = X[k]
            X[k + 1] = np.linalg.solve(lhs, rhs)
            if k < K:
                dT[k + 1] = target + (dT[k] - target) * decay
        Xd = (X[1:] - X_back) / (2.0 * dt)
        Minv = np.linalg.inv(mdl.M)
        for k, F_k in F_right.items():  # Ẋ is discontinuous there: report the right limit, to O(dt²)
            v_half = (X[k + 1] - X[k]) / dt
            Xd[k] = v_half - 0.5 * dt * Minv @ (F_k - mdl.C @ v_half - mdl.K @ X[k])
        Z = np.empty((K + 1, 2 * n + 1))
        Z[:, :n] = X[: K + 1]
        M_T_dot = kappa * (np.concatenate((W[:, 0], W[-1:, 0])) - dT)
        Z[:, n : 2 * n] = Xd @ mdl.M.T - np.multiply.outer(M_T_dot, mdl.G)
        Z[:, 2 * n] = dT
        return Z
