"""Check 2: an independent solve_ivp (DOP853, rtol 1e-12) on the full nonlinear equations of tumbling spacecraft.

The reference is written here from the kinetic energy of mass points: each appendage is sampled at
Gauss–Legendre nodes x_i (masses m_i = ρA w_i at ρ_i = r + x_i a, plus the tip mass at x = L), deflecting along
each of its bending directions b (a panel's normal; a boom's n and a × n) by w(x) = Σ φ_n(x) q_n − M_T x²/(2EI),
so its inertia, coupling vectors and modal masses are point sums, not the engine's closed forms.  The stiffness
is ω_n² times the modal mass (the cantilever eigenproblem, whose modes are orthogonal in the mass with the tip).
The sun's incidence is recomputed here from its definition.  The equations are in acceleration form, with the
velocities (ω, q̇) as states and the flux-step impulse applied as a velocity jump:

    [J_sc D; Dᵀ M_qq] (ω̇, q̈) = (−ω × H + G M̈_T,  −C q̇ − K q + p M̈_T + d Ṁ_T),  H = J_sc ω + D q̇ − G Ṁ_T,
    q̇_quat = ½ q_quat ⊗ (0, ω),   τ ΔṪ = ΔT_target − ΔT.

The engine instead steps the momentum-like state with a split step (exact linear flow, Cayley rotation).

Independent of the engine: the 3-axis rigid-flexible dynamics (inertia, coupling and modal masses as point
sums, the equations in acceleration form, the quaternion kinematics) and the incidence.  Shared with it, and
checked elsewhere: the cantilever mode shapes and frequencies (CantileverModes, test_beam.py against the
clamped-free roots and by quadrature), the thermal law ΔT_ss(S) and τ (thermal_model, test_thermal.py and
test_paper.py against the paper's formulas and values) and the direction-cosine matrix (dcm, against SciPy's
Rotation below).  A defect in one of those would not show here.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from thermal_attitude.model.beam import CantileverModes
from thermal_attitude.model.planar.presets import thermal_model
from thermal_attitude.model.spacecraft import config, simulate
from thermal_attitude.model.spacecraft.incidence import dcm

OMEGA0 = [0.01, 0.02, 0.005]


def tumbling_params(frame: str, direction, path="config/two_wing.yaml", modes=None) -> dict:
    """A preset tumbling at ω0, with few modes per appendage (the reference's cost grows with the top frequency).

    The reference heats each appendage by the sun and the attitude only: slope feedback off.
    """
    _, p = config.load_yaml(path)
    modes = modes or {name: 3 for name in p["appendages.names"]}
    values = {"initial.omega": OMEGA0, "sun.frame": frame, "sun.direction": direction,
              **{f"appendages.{name}.N_modes": n for name, n in modes.items()},
              **{f"appendages.{name}.thermal.slope_feedback": False for name in p["appendages.names"]}}
    return config.validate(values, base=p)


class PointMassReference:
    """The spacecraft as mass points; see the module docstring.  One block per bending direction."""

    def __init__(self, p):
        self.p = p
        self.dirs, self.apps = [], []
        nq = 0
        J = np.array(p["hub.J_hub"], dtype=float).reshape(3, 3)
        for name in p["appendages.names"]:
            g = f"appendages.{name}."
            L, rhoA, EI, m_tip = p[g + "L"], p[g + "rhoA"], p[g + "EI"], p[g + "m_tip"]
            modes = CantileverModes.solve(L, rhoA, EI, m_tip, p[g + "N_modes"])
            xg, wg = np.polynomial.legendre.leggauss(200)
            x, w = 0.5 * L * (xg + 1.0), 0.5 * L * wg
            x_all, m_all = np.append(x, L), np.append(rhoA * w, m_tip)  # the tip mass is the last point
            r, a, n = (np.array(p[g + k]) for k in ("root", "axis", "normal"))
            rho = r + np.outer(x_all, a)
            J = J + np.einsum("i,ijk->jk", m_all, np.einsum("ij,ij->i", rho, rho)[:, None, None] * np.eye(3)
                              - np.einsum("ij,ik->ijk", rho, rho))
            th = thermal_model(config.appendage_params(p, name))
            phi_all, phi = modes.phi(x_all), modes.phi(x)
            mass_qq = np.einsum("i,ni,mi->nm", m_all, phi_all, phi_all)
            assert not p[g + "zeta_modes"], "the reference takes one ζ per appendage"
            two_zeta_omega = 2.0 * p[g + "zeta"] * modes.omega
            g_all = x_all**2 / (2 * EI)  # the quasistatic shape, tip point included
            if p[g + "damping"] == "modal":  # 2ζ_n ω_n on each mode, acting on the whole body-frame velocity
                C = np.diag(two_zeta_omega * np.diag(mass_qq))
                d = two_zeta_omega * np.einsum("i,ni,i->n", m_all, phi_all, g_all)
            else:  # Eq 7 read literally: c = 2ζω_n ρA on the beam only, the diagonal of Eq 19's C
                C = np.diag(two_zeta_omega * rhoA * np.einsum("i,ni,ni->n", w, phi, phi))
                d = two_zeta_omega * rhoA * np.einsum("i,ni,i->n", w, phi, x**2 / (2 * EI))
            kind = p[g + "kind"]
            bs = [n] if kind == "panel" else [n, np.cross(a, n)]
            self.apps.append(dict(kind=kind, axis=a, dirs=list(range(len(self.dirs), len(self.dirs) + len(bs))),
                                  th=th))
            for b in bs:
                arm = np.cross(rho, b)  # ρ_i × b
                self.dirs.append(dict(
                    sl=slice(nq, nq + modes.N), b=b, D=np.einsum("i,ni,ij->jn", m_all, phi_all, arm),
                    G=np.einsum("i,i,ij->j", m_all, x_all**2 / (2 * EI), arm), M=mass_qq,
                    K=np.diag(modes.omega**2 * np.diag(mass_qq)),
                    C=C, p=np.einsum("i,ni,i->n", m_all, phi_all, g_all), d=d,
                    tau=th.tau, c_M=th.c_M, tip=modes.phi([L])[:, 0], L=L, EI=EI))
                nq += modes.N
        self.nq, self.nd, self.J = nq, len(self.dirs), J
        nv = 3 + nq
        self.Mbig = np.zeros((nv, nv))
        self.Mbig[:3, :3] = J
        for blk in self.dirs:
            rows = slice(3 + blk["sl"].start, 3 + blk["sl"].stop)
            self.Mbig[:3, rows] = blk["D"]
            self.Mbig[rows, :3] = blk["D"].T
            self.Mbig[rows, rows] = blk["M"]
        self.Minv = np.linalg.inv(self.Mbig)
        self.Gb, self.Db = self.forcing_vectors()
        self.c_M = np.array([blk["c_M"] for blk in self.dirs])
        self.tau = np.array([blk["tau"] for blk in self.dirs])

    def targets(self, quat):
        """Per direction: a panel's sign(n·s_B) ΔT_ss(S0 |n·s_B|); a boom's ΔT_ss(S0 |s⊥|) (s⊥·b)/|s⊥|."""
        s = np.array(self.p["sun.direction"])
        s_B = s if self.p["sun.frame"] == "body" else dcm(quat).T @ s
        out = np.zeros(self.nd)
        S0 = self.p["sun.S0"]
        for app in self.apps:
            if app["kind"] == "panel":
                (d,) = app["dirs"]
                c = float(self.dirs[d]["b"] @ s_B)
                out[d] = np.sign(c) * app["th"].dT_steady(S0 * abs(c))
            else:
                perp = s_B - (app["axis"] @ s_B) * app["axis"]
                size = np.linalg.norm(perp)
                for d in app["dirs"]:
                    out[d] = app["th"].dT_steady(S0 * size) * float(perp @ self.dirs[d]["b"]) / size
        return out

    def unpack(self, y):
        nq, nd = self.nq, self.nd
        return y[:3], y[3:3 + nq], y[3 + nq:3 + 2 * nq], y[3 + 2 * nq:3 + 2 * nq + nd], y[3 + 2 * nq + nd:]

    def forcing_vectors(self):
        nv = 3 + self.nq
        Gb, Db = np.zeros((nv, self.nd)), np.zeros((nv, self.nd))
        for k, blk in enumerate(self.dirs):
            rows = slice(3 + blk["sl"].start, 3 + blk["sl"].stop)
            Gb[:3, k], Gb[rows, k], Db[rows, k] = blk["G"], blk["p"], blk["d"]
        return Gb, Db

    def rhs(self, t, y, target):
        omega, q, qd, dT, quat = self.unpack(y)
        tau = self.tau
        MT_dot = self.c_M * (target - dT) / tau
        MT_ddot = -MT_dot / tau
        Gb, Db = self.Gb, self.Db
        V = np.concatenate((omega, qd))
        H = self.Mbig[:3] @ V - Gb[:3] @ MT_dot
        rhs = Gb @ MT_ddot + Db @ MT_dot
        rhs[:3] -= np.cross(omega, H)
        for blk in self.dirs:
            rows = slice(3 + blk["sl"].start, 3 + blk["sl"].stop)
            rhs[rows] -= blk["C"] @ qd[blk["sl"]] + blk["K"] @ q[blk["sl"]]
        acc = self.Minv @ rhs
        w0, w1, w2 = omega
        a0, a1, a2, a3 = quat
        quat_dot = 0.5 * np.array([-a1 * w0 - a2 * w1 - a3 * w2, a0 * w0 + a2 * w2 - a3 * w1,
                                   a0 * w1 - a1 * w2 + a3 * w0, a0 * w2 + a1 * w1 - a2 * w0])
        return np.concatenate((acc[:3], qd, acc[3:], (target - dT) / tau, quat_dot))

    def jump(self, y, d_target):
        """Velocity jump of a jump in the held targets: 𝕄 ΔV = 𝔾 ΔṀ_T (the impulse of M̈_T)."""
        dV = np.linalg.solve(self.Mbig, self.Gb @ (self.c_M * d_target / self.tau))
        y = y.copy()
        y[:3] += dV[:3]
        y[3 + self.nq:3 + 2 * self.nq] += dV[3:]
        return y

    def initial(self):
        y = np.zeros(3 + 2 * self.nq + self.nd + 4)
        y[:3] = self.p["initial.omega"]
        y[-4:] = self.p["initial.quaternion"]
        return y

    def tip(self, y, k):
        """Tip deflection of appendage k: Σ over its directions of (Σ q_n φ_n(L) − M_T L²/(2EI)) b."""
        _, q, _, dT, _ = self.unpack(y)
        out = np.zeros(3)
        for d in self.apps[k]["dirs"]:
            blk = self.dirs[d]
            out += (blk["tip"] @ q[blk["sl"]] - blk["c_M"] * dT[d] * blk["L"] ** 2 / (2 * blk["EI"])) * blk["b"]
        return out


def _integrate(ref, y, t0, t1, target, t_eval=None):
    sol = solve_ivp(ref.rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-14, args=(target,), t_eval=t_eval)
    assert sol.status == 0, sol.message
    return sol


def _compare(out, ref, Y, idx, tol, target=None):
    """Max differences of the quaternion, body rate, tip deflections and (given the targets) the disturbance
    torque, each relative to its quantity's scale."""
    errs = {}
    quat = np.column_stack([out[c][idx] for c in ("qw", "qx", "qy", "qz")])
    quat_ref = Y[:, -4:]
    errs["quaternion"] = np.max(np.abs(quat - np.sign(np.sum(quat * quat_ref, 1))[:, None] * quat_ref))
    omega = np.column_stack([out[c][idx] for c in ("wx", "wy", "wz")])
    errs["omega"] = np.max(np.abs(omega - Y[:, :3])) / np.max(np.abs(Y[:, :3]))
    for k, name in enumerate(ref.p["appendages.names"]):
        tip = np.column_stack([out[f"{name}.tip_{c}"][idx] for c in "xyz"])
        tip_ref = np.array([ref.tip(y, k) for y in Y])
        errs[name] = np.max(np.abs(tip - tip_ref)) / np.max(np.abs(tip_ref))
    if target is not None:  # T = J_sc ω̇ + ω × J_sc ω (u = 0), with ω̇ from the reference's equations
        T = np.column_stack([out[c][idx] for c in ("Tx", "Ty", "Tz")])
        T_ref = np.array([ref.J @ ref.rhs(0.0, y, target)[:3] + np.cross(y[:3], ref.J @ y[:3]) for y in Y])
        errs["T"] = np.max(np.abs(T - T_ref)) / np.max(np.abs(T_ref))
    for key, err in errs.items():
        # ω̇ carries the higher modes' accelerations, which weigh the split step's error by their ω_n²
        assert err < (30.0 * tol if key == "T" else tol), f"{key}: {err:.3g} (all: {errs})"
    return errs


@pytest.mark.slow
def test_tumbling_two_wing_sun_fixed_in_body():
    """30 s of tumbling at |ω0| = 0.023 rad/s after sunrise, sun fixed in B (one continuous reference solve).

    The engine's error is that of its second-order split step: it must be small at dt = 10 ms and fall by
    about 4 when dt halves.
    """
    p = tumbling_params("body", [0.6, 0.0, 0.8])
    T = 30.0
    ref = PointMassReference(p)
    y0 = ref.initial()
    target = ref.targets(y0[-4:])
    y0 = ref.jump(y0, target)
    sol = _integrate(ref, y0, 0.0, T, target, t_eval=np.arange(0.0, T + 0.5, 1.0))
    errs = {}
    for dt in (0.01, 0.005):
        out = simulate(p, duration=T, dt=dt)
        errs[dt] = _compare(out, ref, sol.y.T, slice(None, None, int(round(1.0 / dt))), tol=1e-6, target=target)
    for key, err in errs[0.01].items():
        assert 3.0 < err / errs[0.005][key] < 5.0, (key, errs)
    assert np.max(np.abs(out["wing_pos.dT"])) > 1.0 and np.max(np.abs(out["wing_pos.tip_z"])) > 0.1
    assert np.max(2.0 * np.arccos(np.clip(np.abs(out["qw"]), 0.0, 1.0))) > 0.5  # tumbled through 0.7 rad


@pytest.mark.slow
@pytest.mark.parametrize("damping", ["modal", "distributed"])
def test_tumbling_wings_and_boom_sun_fixed_in_body(damping):
    """20 s of tumbling of two wings and the magnetometer boom (two directions, tip mass), sun fixed in B; the tip
    mass makes the two damping readings differ (the boom's first mode is damped at 0.11ζ under distributed)."""
    p = tumbling_params("body", [0.48, 0.6, 0.64], path="config/wings_and_boom.yaml",
                        modes={"wing_pos": 2, "wing_neg": 2, "mag_boom": 2})
    p = config.validate({f"appendages.{name}.damping": damping for name in p["appendages.names"]}, base=p)
    T = 20.0
    ref = PointMassReference(p)
    y0 = ref.initial()
    target = ref.targets(y0[-4:])
    assert np.all(np.abs(target) > 0.0)  # every direction heated, both of the boom's
    y0 = ref.jump(y0, target)
    sol = _integrate(ref, y0, 0.0, T, target, t_eval=np.arange(0.0, T + 0.5, 1.0))
    out = simulate(p, duration=T, dt=0.01)
    _compare(out, ref, sol.y.T, slice(None, None, 100), tol=1e-6, target=target)
    assert np.max(np.abs(out["mag_boom.dT_1"])) > 0.0 and np.max(np.abs(out["mag_boom.dT_2"])) > 0.0


@pytest.mark.slow
def test_tumbling_two_wing_sun_fixed_in_inertial_frame():
    """10 s of the same tumble with the sun fixed in N: the reference holds each step's target, as the engine does."""
    p = tumbling_params("inertial", [0.6, 0.0, 0.8])
    dt, T = 0.02, 10.0
    out = simulate(p, duration=T, dt=dt)
    ref = PointMassReference(p)
    y = ref.initial()
    held = np.zeros(ref.nd)
    Y = [y]
    for k in range(int(round(T / dt))):
        target = ref.targets(y[-4:])
        y = ref.jump(y, target - held)
        held = target
        y = _integrate(ref, y, k * dt, (k + 1) * dt, target).y[:, -1]
        Y.append(y)
    Y = np.array(Y)
    errs = _compare_states(out, ref, Y, slice(None))
    assert errs["quaternion"] < 1e-7 and errs["wing_pos"] < 1e-6 and errs["wing_neg"] < 1e-6, errs
    assert np.ptp(out["wing_pos.S"]) > 50.0  # the incidence follows the tumble


def _compare_states(out, ref, Y, idx):
    errs = {}
    quat = np.column_stack([out[c][idx] for c in ("qw", "qx", "qy", "qz")])
    errs["quaternion"] = np.max(np.abs(quat - Y[:, -4:]))
    for k, name in enumerate(ref.p["appendages.names"]):
        tip = np.column_stack([out[f"{name}.tip_{c}"][idx] for c in "xyz"])
        tip_ref = np.array([ref.tip(y, k) for y in Y])
        errs[name] = np.max(np.abs(tip - tip_ref)) / np.max(np.abs(tip_ref))
    return errs


def test_the_shared_rotation_matrix_is_scipys():
    """dcm (shared with the reference above) against SciPy's Rotation: v_N = C(q) v_B, q scalar first."""
    from scipy.spatial.transform import Rotation

    q = np.random.default_rng(7).normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    expected = Rotation.from_quat(q, scalar_first=True).as_matrix()
    assert np.max(np.abs(dcm(q) - expected)) < 1e-14
