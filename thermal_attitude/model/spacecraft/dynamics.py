"""Hub + K appendages: mass matrix, momentum-like state, linear sub-flow and outputs.

Generalised velocities V = (ω, q̇) with ω the body rate (B) and q̇ the modal
rates of every bending direction of every appendage (Eq 17 in each).  The
kinetic energy to first order in the deflection (Eq 5 generalised, see
:mod:`.geometry`) is T = ½ Vᵀ 𝕄 V with

    𝕄 = [[J_sc, D], [Dᵀ, blockdiag(M_qq)]],   J_sc = J_hub + Σ J_k,

D the 3 × N_q matrix of the coupling coefficients D_n.  With 𝔾 the forcing of
M̈_T (G_d in the ω rows, p in the modal rows of direction d), 𝔻 the damping
forcing of Ṁ_T, and the momentum-like state

    P = 𝕄 V − 𝔾 Ṁ_T = (H, P_q),     H = J_sc ω + Σ D_n q̇_n − Σ G_d Ṁ_T,d,

the equations of motion are (Ḣ + ω × H = u is Euler's equation for the total
angular momentum about the fixed hub centre; the modal rows are Eq 19 with
b_n θ̈ replaced by D_n · ω̇):

    Ḣ   = −ω × H + u
    Ṗ_q = −C q̇ − K q + 𝔻_q Ṁ_T
    q̇_quat = ½ q_quat ⊗ (0, ω),        V = 𝕄⁻¹ (P + 𝔾 Ṁ_T)
    τ ΔṪ = ΔT_target − ΔT,             M_T = c_M ΔT   (per bending direction)

P is continuous through a flux step (the M̈_T impulse only moves V), so the
impulse needs no special treatment, exactly as in the planar engine.
Dropping −ω × H leaves a linear time-invariant system (the *linear sub-flow*),
solved exactly for inputs held over a step; the rotation ω × H is the
*rotation sub-flow* (see :mod:`.kernel`).  The state vector is
z = (H, P_q, q, ΔT) and the held inputs are w = (ΔT_target, u).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from scipy.linalg import expm

from .geometry import AppendageGeometry
from .incidence import ThermalTable
from .kernel import output_rows
from .slope import SlopeFeedback


@dataclass(frozen=True)
class Layout:
    """Index ranges of z = (H, P_q, q, ΔT, e) and of the directions and modes of each appendage.

    e are the slope-feedback lag states (:mod:`.slope`), none when no appendage has slope feedback.
    """

    n_q: int
    n_dir: int
    modes: tuple[slice, ...]
    """Modal indices (into q) of each direction."""
    dirs: tuple[slice, ...]
    """Direction indices of each appendage."""
    n_e: int = 0

    @property
    def n_v(self) -> int:
        """Length of V = (ω, q̇) and of P = (H, P_q)."""
        return 3 + self.n_q

    @property
    def n_state(self) -> int:
        """Length of z."""
        return 3 + 2 * self.n_q + self.n_dir + self.n_e

    @property
    def q(self) -> slice:
        """Slice of q in z."""
        return slice(self.n_v, self.n_v + self.n_q)

    @property
    def dT(self) -> slice:
        """Slice of ΔT in z."""
        return slice(self.n_v + self.n_q, self.n_v + self.n_q + self.n_dir)

    @property
    def e(self) -> slice:
        """Slice of the slope-feedback lag states in z."""
        return slice(self.n_state - self.n_e, self.n_state)


@dataclass(frozen=True)
class SpacecraftModel:
    """The hub inertia, the placed appendages with their thermal models, and the assembled matrices.

    Build with :meth:`build`.  ``tau`` and ``c_M`` are per bending direction.
    """

    J_hub: np.ndarray
    appendages: tuple[AppendageGeometry, ...]
    thermals: tuple
    layout: Layout
    J_sc: np.ndarray
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    G: np.ndarray
    D_damp: np.ndarray
    tau: np.ndarray
    c_M: np.ndarray
    table: ThermalTable
    slope: SlopeFeedback

    @classmethod
    def build(cls, J_hub: np.ndarray, appendages, thermals, slope_feedback=None) -> SpacecraftModel:
        """Assemble 𝕄, C, K, 𝔾, 𝔻 for a hub inertia (3×3, kg m²) and appendages with their thermal models.

        Parameters
        ----------
        J_hub : np.ndarray
            Hub inertia about its centre, B, kg m².
        appendages : sequence of AppendageGeometry
            The placed appendages, in output order.
        thermals : sequence
            One thermal model per appendage (:mod:`thermal_attitude.model.thermal.lag`).
        slope_feedback : sequence of bool, optional
            Slope feedback (:mod:`.slope`) per appendage; default none.  Its reference gain is zero until
            :meth:`with_slope_gain`.

        Returns
        -------
        SpacecraftModel
        """
        appendages, thermals = tuple(appendages), tuple(thermals)
        mode_slices, dir_slices, tau, c_M = [], [], [], []
        n_q = n_dir = 0
        for geo, th in zip(appendages, thermals, strict=True):
            dir_slices.append(slice(n_dir, n_dir + geo.n_dir))
            for _ in range(geo.n_dir):
                mode_slices.append(slice(n_q, n_q + geo.app.N))
                n_q += geo.app.N
                tau.append(th.tau)
                c_M.append(th.c_M)
            n_dir += geo.n_dir
        lay = Layout(n_q, n_dir, tuple(mode_slices), tuple(dir_slices))
        enabled = [False] * len(appendages) if slope_feedback is None else list(slope_feedback)
        slope = SlopeFeedback.build(appendages, thermals, lay, np.array(c_M), enabled)
        lay = Layout(n_q, n_dir, lay.modes, lay.dirs, slope.n_e)
        nv = lay.n_v
        J_sc = np.array(J_hub, dtype=float)
        M, C, K = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nv))
        G, D_damp = np.zeros((nv, n_dir)), np.zeros((nv, n_dir))
        d = 0
        for geo in appendages:
            J_sc = J_sc + geo.inertia()
            dm = geo.direction_model()
            for D_n, G_d in zip(geo.coupling(), geo.qs_coupling(), strict=True):
                rows = slice(3 + mode_slices[d].start, 3 + mode_slices[d].stop)
                M[:3, rows], M[rows, :3] = D_n.T, D_n
                M[rows, rows], K[rows, rows], C[rows, rows] = dm.M_qq, dm.K_qq, dm.C_qq
                G[:3, d], G[rows, d], D_damp[rows, d] = G_d, dm.p, dm.d
                d += 1
        M[:3, :3] = J_sc
        return cls(np.array(J_hub, dtype=float), appendages, thermals, lay, J_sc, M, C, K, G, D_damp,
                   np.array(tau), np.array(c_M), ThermalTable.build(appendages, thermals), slope)

    def with_slope_gain(self, G_ref: np.ndarray) -> SpacecraftModel:
        """The same model with the slope feedback's reference gain G_ref (K, 2, 2) in its linear sub-flow."""
        return replace(self, slope=self.slope.with_reference(G_ref))

    @cached_property
    def M_inv(self) -> np.ndarray:
        """𝕄⁻¹ (𝕄 is symmetric positive definite)."""
        return np.linalg.inv(self.M)

    @property
    def kappa(self) -> np.ndarray:
        """c_M/τ per direction: Ṁ_T = κ (ΔT_target − ΔT)."""
        return self.c_M / self.tau

    @property
    def n_state(self) -> int:
        """Length of z = (H, P_q, q, ΔT)."""
        return self.layout.n_state

    @property
    def n_input(self) -> int:
        """Length of w = (ΔT_target, u, δe_target): δe_target the slope lag targets beyond the reference gain."""
        return self.layout.n_dir + 3 + self.layout.n_e

    def index(self, name: str) -> int:
        """Position of the appendage called ``name``."""
        for i, geo in enumerate(self.appendages):
            if geo.name == name:
                return i
        raise KeyError(f"no appendage named {name!r}; have {[g.name for g in self.appendages]}")

    def initial_state(self, omega0=(0.0, 0.0, 0.0)) -> np.ndarray:
        """z with the appendages at rest in B, ΔT = 0, body rate ω0 (rad/s): H = J_sc ω0, P_q = Dᵀ ω0."""
        z = np.zeros(self.n_state)
        V = np.zeros(self.layout.n_v)
        V[:3] = omega0
        z[: self.layout.n_v] = self.M @ V
        return z

    def linear_flow(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous (A, B) of the linear sub-flow on (z, φ) with inputs w; φ̇ = ω accumulates the rotation.

        Returns (A, B) of sizes (n+3, n+3) and (n+3, n_input), n = n_state.
        """
        lay = self.layout
        nv, n, nd = lay.n_v, lay.n_state, lay.n_dir
        Minv = self.M_inv
        MG = Minv @ self.G
        kap = np.diag(self.kappa)
        A = np.zeros((n + 3, n + 3))
        B = np.zeros((n + 3, self.n_input))
        dT, q = lay.dT, lay.q
        # V = 𝕄⁻¹P + 𝕄⁻¹𝔾κ(ΔT_target − ΔT): rows of V as a map on (P, ΔT) and on ΔT_target
        V_P, V_dT, V_tg = Minv, -MG @ kap, MG @ kap
        # Ṗ = −C V − K X + 𝔻 κ (ΔT_target − ΔT) + E u
        A[:nv, :nv] = -self.C @ V_P
        A[:nv, q] = -self.K[:, 3:]
        A[:nv, dT] = -self.C @ V_dT - self.D_damp @ kap
        B[:nv, :nd] = -self.C @ V_tg + self.D_damp @ kap
        B[:3, nd : nd + 3] = np.eye(3)
        # q̇ = V_q, φ̇ = ω
        for rows, vrows in ((q, slice(3, nv)), (slice(n, n + 3), slice(0, 3))):
            A[rows, :nv] = V_P[vrows]
            A[rows, dT] = V_dT[vrows]
            B[rows, :nd] = V_tg[vrows]
        A[dT, dT] = -np.diag(1.0 / self.tau)
        B[dT, :nd] = np.diag(1.0 / self.tau)
        if lay.n_e:  # slope feedback (.slope): the modal loads of e, and τ ė = G_ref y(z) + δe_target − e
            e, inv_tau = lay.e, 1.0 / self.slope.tau
            A[3:nv, e] += self.slope.load
            A[e, :n] += inv_tau[:, None] * self.slope.target_map(self.slope.G_ref, n)
            A[e, e] -= np.diag(inv_tau)
            B[e, nd + 3 :] = np.diag(inv_tau)
        return A, B

    def discretise(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact zero-order-hold step of the linear sub-flow: z⁺ = Φ z + Γ w and φ = Φ_φ z + Γ_φ w (φ from 0)."""
        A, B = self.linear_flow()
        n, m = A.shape[0], B.shape[1]
        aug = np.zeros((n + m, n + m))
        aug[:n, :n], aug[:n, n:] = A, B
        Psi = expm(aug * dt)
        ns = self.n_state
        return (np.ascontiguousarray(Psi[:ns, :ns]), np.ascontiguousarray(Psi[:ns, n:]),
                np.ascontiguousarray(Psi[ns:n, :ns]), np.ascontiguousarray(Psi[ns:n, n:]))

    def rotation_terms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_ωH, A_ωP, A_ωT): ω = A_ωH H + A_ωP P_q + A_ωT Ṁ_T, the body rate as the rotation sub-flow sees it."""
        Minv = self.M_inv
        return (np.ascontiguousarray(Minv[:3, :3]), np.ascontiguousarray(Minv[:3, 3:]),
                np.ascontiguousarray((Minv @ self.G)[:3]))

    # --- outputs -----------------------------------------------------------

    @cached_property
    def output_maps(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Linear maps (Y_z, Y_w) with y = z Y_zᵀ + w Y_wᵀ for V, Ṁ_T and the linear part of V̇.

        V̇ = 𝕄⁻¹(Ṗ + 𝔾 M̈_T) with M̈_T = −Ṁ_T/τ between flux jumps; its one nonlinear term,
        −𝕄⁻¹ (ω × H, 0), is added by :meth:`sample`.
        """
        lay = self.layout
        n, nv, nd = lay.n_state, lay.n_v, lay.n_dir
        A, B = self.linear_flow()
        MT_z = np.zeros((nd, n))
        MT_z[:, lay.dT] = -np.diag(self.kappa)
        MT_w = np.zeros((nd, self.n_input))
        MT_w[:, :nd] = np.diag(self.kappa)
        V_z = self.M_inv @ (np.eye(nv, n) + self.G @ MT_z)
        V_w = self.M_inv @ self.G @ MT_w
        G_tau = self.G / self.tau
        Vd_z = self.M_inv @ (A[:nv, :n] - G_tau @ MT_z)
        Vd_w = self.M_inv @ (B[:nv] - G_tau @ MT_w)
        return {"V": (V_z, V_w), "M_T_dot": (MT_z, MT_w), "V_dot": (Vd_z, Vd_w)}

    def _apply(self, name: str, z: np.ndarray, w: np.ndarray) -> np.ndarray:
        Yz, Yw = self.output_maps[name]
        return np.asarray(z) @ Yz.T + np.asarray(w) @ Yw.T

    def velocities(self, z: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(V, Ṁ_T) for states z (..., n_state) and held inputs w (..., n_input)."""
        return self._apply("V", z, w), self._apply("M_T_dot", z, w)

    def _momentum_rows(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(H_V, H_M) with h_k = H_V V + H_M Ṁ_T."""
        lay = self.layout
        H_V = np.zeros((3, lay.n_v))
        H_V[:, :3] = self.appendages[i].inertia()
        H_M = np.zeros((3, lay.n_dir))
        for d in range(lay.dirs[i].start, lay.dirs[i].stop):
            rows = slice(3 + lay.modes[d].start, 3 + lay.modes[d].stop)
            H_V[:, rows] = self.M[:3, rows]
            H_M[:, d] = -self.G[:3, d]
        return H_V, H_M

    @cached_property
    def sample_map(self) -> np.ndarray:
        """Y_lin (r, n_state + n_input) with y = Y_lin (z, w), stacking every output that is linear in (z, w).

        Rows: ω (3), the linear part of ω̇ (3), then per appendage its tip deflection (3, :meth:`deflection`)
        and its angular momentum about the hub centre h_k = J_k ω + Σ D_n q̇_n − Σ G_d Ṁ_T,d (3).
        """
        V_z, V_w = self.output_maps["V"]
        Vd_z, Vd_w = self.output_maps["V_dot"]
        MT_z, MT_w = self.output_maps["M_T_dot"]
        rows_z, rows_w = [V_z[:3], Vd_z[:3]], [V_w[:3], Vd_w[:3]]
        for i, geo in enumerate(self.appendages):
            tip = self.deflection_map(i, [geo.app.L])[0]
            H_V, H_M = self._momentum_rows(i)
            rows_z += [tip, H_V @ V_z + H_M @ MT_z]
            rows_w += [np.zeros((3, self.n_input)), H_V @ V_w + H_M @ MT_w]
        return np.ascontiguousarray(np.hstack((np.vstack(rows_z), np.vstack(rows_w))))

    @cached_property
    def n_outputs(self) -> int:
        """Number of output columns after ``t``: 16, then 3 + n_dir + 1 + 3 per appendage."""
        return 16 + sum(7 + geo.n_dir for geo in self.appendages)

    @cached_property
    def _output_terms(self) -> tuple:
        lay = self.layout
        app_dirs = np.array([d.start for d in lay.dirs] + [lay.n_dir], dtype=np.int64)
        return self.sample_map, self.M_inv_HH, np.ascontiguousarray(self.J_sc), lay.dT.start, lay.n_dir, app_dirs

    def sample(self, Z: np.ndarray, Q: np.ndarray, W: np.ndarray, S: np.ndarray, out: np.ndarray | None = None
               ) -> np.ndarray:
        """Physical outputs of recorded samples, one compiled pass (:func:`.kernel.output_rows`).

        Parameters
        ----------
        Z, Q, W, S : numpy.ndarray
            States (K, n_state), quaternions (K, 4), held inputs (K, n_input) and incident flux per appendage
            (K, n_app), C-contiguous.
        out : numpy.ndarray, optional
            (n_outputs, K) to fill.

        Returns
        -------
        numpy.ndarray
            (n_outputs, K): the columns of :func:`.batch.columns` after ``t``, in order: q (4); ω (3, B);
            T = J_sc ω̇ + ω × J_sc ω − u (3, N m, B; the finite part between flux jumps); u (3); H_N = C(q) H (3,
            N m s); then per appendage its tip deflection (3, m, B), ΔT per direction, S, and its angular momentum
            about the hub centre (3, N m s, B).
        """
        out = np.empty((self.n_outputs, len(Z))) if out is None else out
        output_rows(Z, Q, W, S, *self._output_terms, out)
        return out

    @cached_property
    def M_inv_HH(self) -> np.ndarray:
        """The ω rows and H columns of 𝕄⁻¹ (ω = 𝕄⁻¹_ωH H + …), contiguous."""
        return np.ascontiguousarray(self.M_inv[:3, :3])

    def deflection_map(self, i: int, x) -> np.ndarray:
        """Y (len(x), 3, n_state) with the deflection Σ_d w_d(x) b_d of appendage i = Y @ z (m, B).

        w_d(x) = −M_T,d x²/(2EI) + Σ_n q_n φ_n(x) (Eq 14, 17) is linear in the state.
        """
        geo, lay = self.appendages[i], self.layout
        x = np.atleast_1d(np.asarray(x, dtype=float))
        phi = geo.modes.phi(x)
        Y = np.zeros((x.size, 3, self.n_state))
        for j, d in enumerate(range(lay.dirs[i].start, lay.dirs[i].stop)):
            b = geo.directions[j]
            cols = slice(lay.q.start + lay.modes[d].start, lay.q.start + lay.modes[d].stop)
            Y[:, :, cols] = b[None, :, None] * phi.T[:, None, :]
            Y[:, :, lay.dT.start + d] = -self.c_M[d] * np.outer(x**2 / (2.0 * geo.app.EI), b)
        return Y

    def deflection(self, z: np.ndarray, i: int, x) -> np.ndarray:
        """Deflection of appendage i at stations x (m from the root) for states z: (..., len(x), 3), m (B)."""
        Y = self.deflection_map(i, x)
        return (np.asarray(z) @ Y.reshape(-1, self.n_state).T).reshape(np.shape(z)[:-1] + Y.shape[:2])

    def mechanical_energy(self, z: np.ndarray, w: np.ndarray) -> np.ndarray:
        """½ Vᵀ𝕄V + ½ qᵀKq, J: the energy conserved with no heating and no damping."""
        V, _ = self.velocities(z, w)
        q = z[..., self.layout.q]
        return 0.5 * np.einsum("...i,ij,...j", V, self.M, V) + 0.5 * np.einsum("...i,ij,...j", q, self.K[3:, 3:], q)

    @property
    def system_frequencies(self) -> np.ndarray:
        """Coupled (free-free) frequencies of the linearised structure at rest, Hz (the three rigid zeros dropped)."""
        lam = np.sort(np.linalg.eigvals(np.linalg.solve(self.M, self.K)).real)[3:]
        return np.sqrt(np.maximum(lam, 0.0)) / (2.0 * np.pi)

