"""Slope feedback: heating that follows the appendage's own slope (thermal flutter).

To first order in the deflection, as the structural model itself, the local axis of appendage k at x is
a + Σ_l w_l'(x) b_l, and each local bending direction tilts to b_j − w_j'(x) a.  The sun's component across
the section along b_j is then s·b_j − w_j'(x)(s·a) (Yu 1969; Thornton & Kim 1993), so the steady temperature
difference of direction j changes by

    δΔT_target,j(x) = Σ_l G_jl w_l'(x),     G_jl = −(s·a) Γ_jl,     Γ_jl = ∂ΔT_target,j/∂s · b_l,

with Γ the incidence law's own Jacobian (:mod:`.incidence`) at the held sun and flux: Γ = ν S0 dΔT_ss/dS
δ_jl for the boom tube and the generic model (ΔT_ss ∝ S), the panel's ΔT_ss(S) linearised about its
operating point S = ν S0 |n·s| for the honeycomb panel.  The gain is proportional to s·a, the sun's component
along the appendage; with an inertial sun it follows the attitude.

The heating is split ΔT = ΔT̄(t) + δT(x, t): ΔT̄ is the engine's uniform lag state per direction, and δT
lags its target with the same τ.  With w_l'(x) = Σ_k q_lk φ_k'(x) − c_M ΔT̄_l x/EI (Eq 17 and Eq 14), δT
is exactly δT_j(x, t) = Σ_k e_jk(t) φ_k'(x) + e_jq(t) x, one lag state per mode and direction plus one for
the quasistatic slope:

    τ ė_jk = Σ_l G_jl q_lk − e_jk,      τ ė_jq = −Σ_l G_jl c_M ΔT̄_l/EI − e_jq.

Its thermal moment c_M δT(x) is distributed, so it loads mode n of direction j with −∫c_M δT φ_n'' dx:

    Q_jn = −c_M (Σ_k W_nk e_jk + w_n e_jq),   W_nk = ∫φ_n''φ_k' dx,   w_n = ∫x φ_n'' dx = L φ_n'(L) − φ_n(L),

which couples the modes through W (its symmetric part is φ_n'(L)φ_k'(L)/2).  δT moves no momentum of its
own (no quasistatic part), so the hub equation and H are unchanged.

The feedback is linear in the state: the linear sub-flow includes it at a reference gain G_ref (the config's
attitude and sun direction in full sun), exactly, and in the dark the step without it is taken.  Otherwise the
kernel adds (G_k − G_ref) y to the lag targets, with G_k at the sun and attitude held over step k (zero-order
hold, as the flux targets) and y averaged over the step (its start and its predicted end: second order in dt).
So the step is exact whenever the gain is the reference one (a sun fixed in B, in full sun) or zero.

With a finite-difference thermal model the uniform part stays the FD solution and δT lags with the section's
lag model (its τ and dΔT_ss/dS), a first-order reading of the FD response to the slope-dependent flux.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..thermal.fd import FDThermal
from .incidence import HONEYCOMB, PANEL, ThermalTable, _dT_steady


@dataclass(frozen=True)
class SlopeFeedback:
    """The slope-feedback states of a model: layout, modal loads, slope sources, gain table, reference gain.

    ``enabled`` (K,) per appendage; ``e0`` (K,) first lag state of each appendage in e (−1 when off),
    ``per_dir`` (K,) lag states per direction (N + 1), ``n_dir`` (K,); ``load`` (n_q, n_e) the modal force
    per unit e (Q = load e); ``src`` and ``scale`` (n_e,): the slope term of lag state r is
    y_r = scale_r z[src_r]; ``table`` the incidence arrays of the gain (lag models for FD appendages);
    ``G_ref`` (K, 2, 2).
    """

    enabled: np.ndarray
    e0: np.ndarray
    per_dir: np.ndarray
    n_dir: np.ndarray
    load: np.ndarray
    src: np.ndarray
    scale: np.ndarray
    tau: np.ndarray
    table: tuple
    G_ref: np.ndarray

    @property
    def n_e(self) -> int:
        """Number of slope lag states."""
        return self.src.size

    @classmethod
    def build(cls, appendages, thermals, layout, c_M: np.ndarray, enabled) -> SlopeFeedback:
        """The feedback of the appendages where ``enabled`` (per appendage), with a zero reference gain.

        Parameters
        ----------
        appendages, thermals : sequences
            The placed appendages and their thermal models, in order.
        layout : Layout
            The model's layout without the slope states (their indices are appended after ΔT).
        c_M : numpy.ndarray
            dM_T/dΔT per bending direction, N m/K.
        enabled : sequence of bool
            Slope feedback per appendage.

        Returns
        -------
        SlopeFeedback
        """
        K = len(appendages)
        e0, per_dir, n_dir = np.full(K, -1, dtype=np.int64), np.zeros(K, dtype=np.int64), np.zeros(K, dtype=np.int64)
        loads, src, scale, tau = [], [], [], []
        n_e = 0
        z_q, z_dT = layout.n_v, layout.n_v + layout.n_q
        for i, (geo, th) in enumerate(zip(appendages, thermals, strict=True)):
            n_dir[i] = geo.n_dir
            if not enabled[i]:
                continue
            modes, N = geo.modes, geo.app.N
            W = (modes.phi(modes.x, derivative=2) * modes.w) @ modes.phi(modes.x, derivative=1).T
            w_q = modes.integral(modes.x, derivative=2)
            e0[i], per_dir[i] = n_e, N + 1
            for d in range(layout.dirs[i].start, layout.dirs[i].stop):
                block = np.zeros((layout.n_q, N + 1))
                block[layout.modes[d]] = -c_M[d] * np.column_stack((W, w_q))
                loads.append(block)
                src += [z_q + layout.modes[d].start + k for k in range(N)] + [z_dT + d]
                scale += [1.0] * N + [-c_M[d] / geo.app.EI]
                tau += [th.tau] * (N + 1)
                n_e += N + 1
        load = np.hstack(loads) if loads else np.zeros((layout.n_q, 0))
        lag = [th.lag if isinstance(th, FDThermal) else th for th in thermals]
        table = ThermalTable.build(appendages, lag).arrays()
        return cls(np.asarray(enabled, dtype=np.bool_), e0, per_dir, n_dir, load, np.array(src, dtype=np.int64),
                   np.array(scale), np.array(tau), table, np.zeros((K, 2, 2)))

    def gains(self, s_B, nu: float, S0: float) -> np.ndarray:
        """G (K, 2, 2) for a body-frame sun s_B and illumination ν (zero for the appendages without feedback)."""
        G = np.zeros((self.enabled.size, 2, 2))
        slope_gains(np.asarray(s_B, dtype=float), float(nu), float(S0), *self.table, self.enabled, G)
        return G

    def with_reference(self, G_ref: np.ndarray) -> SlopeFeedback:
        """The same feedback with the reference gain of the linear sub-flow set to G_ref (K, 2, 2)."""
        return SlopeFeedback(self.enabled, self.e0, self.per_dir, self.n_dir, self.load, self.src, self.scale,
                             self.tau, self.table, np.ascontiguousarray(G_ref, dtype=float))

    def target_map(self, G: np.ndarray, n_state: int) -> np.ndarray:
        """(n_e, n_state): the lag targets Σ_l G_jl y_l of gain G as a map on z."""
        T = np.zeros((self.n_e, n_state))
        for i in np.flatnonzero(self.enabled):
            for j in range(self.n_dir[i]):
                for k in range(self.per_dir[i]):
                    r = self.e0[i] + j * self.per_dir[i] + k
                    for m in range(self.n_dir[i]):
                        c = self.e0[i] + m * self.per_dir[i] + k
                        T[r, self.src[c]] += G[i, j, m] * self.scale[c]
        return T

    def kernel_arrays(self) -> tuple:
        """The packed form of :func:`deviation_targets`: (enabled, e0, per_dir, n_dir, src, scale, G_ref, table…)."""
        return (self.enabled, self.e0, self.per_dir, self.n_dir, self.src, np.ascontiguousarray(self.scale),
                np.ascontiguousarray(self.G_ref), *self.table)


@njit(cache=True)
def _slope(i, S, itab, ftab):
    """dΔT_ss/dS of appendage i's model at flux S: ``lin``, or Eq 26–27 differentiated (see linear.py)."""
    if itab[i, 2] != HONEYCOMB:
        return ftab[i, 3]
    absorptivity, eu, el, cond = ftab[i, 4], ftab[i, 5], ftab[i, 6], ftab[i, 7]
    dT = _dT_steady(i, S, itab, ftab)
    T_l = (dT * cond / el) ** 0.25
    r = el * T_l**3 / cond
    return absorptivity * (el / cond) / (eu * (1.0 + r) ** 3 * (1.0 + 4.0 * r) + el)


@njit(cache=True)
def slope_gains(s_B, nu, S0, itab, ftab, dirs, enabled, G):
    """Fill G (K, 2, 2) with G_jl = −(s·a) Γ_jl per appendage (zero where not enabled); see the module docstring.

    Parameters
    ----------
    s_B : (3,) the unit sun direction in B.
    nu, S0 : the illumination and the solar flux, W/m².
    itab, ftab : the integer and float incidence arrays (``SlopeFeedback.table``).
    dirs : (n_dir, 3) the bending directions in B.
    enabled : (K,) bool, slope feedback per appendage.
    G : (K, 2, 2) float, written in place (K/m of slope; a panel uses G[i, 0, 0] only).

    Returns
    -------
    None
    """
    for i in range(itab.shape[0]):
        G[i, :, :] = 0.0
        if not enabled[i] or nu <= 0.0:
            continue
        S = nu * S0
        d = itab[i, 1]
        ca = ftab[i, 0] * s_B[0] + ftab[i, 1] * s_B[1] + ftab[i, 2] * s_B[2]
        if itab[i, 0] == PANEL:
            c = dirs[d, 0] * s_B[0] + dirs[d, 1] * s_B[1] + dirs[d, 2] * s_B[2]
            G[i, 0, 0] = -ca * S * _slope(i, S * abs(c), itab, ftab)
            continue
        u = np.empty(2)
        for j in range(2):
            u[j] = dirs[d + j, 0] * s_B[0] + dirs[d + j, 1] * s_B[1] + dirs[d + j, 2] * s_B[2]
        m = np.sqrt(u[0] * u[0] + u[1] * u[1])
        slope = _slope(i, S * m, itab, ftab)
        secant = _dT_steady(i, S * m, itab, ftab) / m if m > 0.0 else S * slope
        for j in range(2):
            for k in range(2):
                uu = u[j] * u[k] / (m * m) if m > 0.0 else 0.0
                G[i, j, k] = -ca * (S * slope * uu + secant * ((1.0 if j == k else 0.0) - uu))


@njit(cache=True)
def deviation_targets(z, s_B, nu, S0, enabled, e0, per_dir, n_dir, src, scale, G_ref, itab, ftab, dirs, G, out):
    """out (n_e,) = (G − G_ref) y(z): the part of the lag targets that the linear sub-flow's reference gain misses."""
    slope_gains(s_B, nu, S0, itab, ftab, dirs, enabled, G)
    for i in range(enabled.shape[0]):
        if not enabled[i]:
            continue
        for j in range(n_dir[i]):
            for k in range(per_dir[i]):
                s = 0.0
                for m in range(n_dir[i]):
                    c = e0[i] + m * per_dir[i] + k
                    s += (G[i, j, m] - G_ref[i, j, m]) * scale[c] * z[src[c]]
                out[e0[i] + j * per_dir[i] + k] = s
