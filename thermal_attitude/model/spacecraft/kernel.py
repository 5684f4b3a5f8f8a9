"""The compiled step: Strang splitting of the linear sub-flow and the rotation sub-flow.

One step of length dt from (z, q) with the inputs w = (ΔT_target, u) held
(ΔT_target from the attitude and the sun at the step's start, :mod:`.incidence`):

1. rotation sub-flow for dt/2: Ḣ = −ω × H with P_q, q, ΔT frozen and
   ω = A_ωH H + A_ωP P_q + A_ωT Ṁ_T.  Solved by the implicit midpoint rule,
   written as the Cayley rotation H⁺ = cay(h ω̄/2) H with ω̄ the body rate at
   the midpoint, iterated to round-off.  It conserves |H| and the kinetic
   energy exactly (both are quadratic invariants of this sub-flow);
2. linear sub-flow for dt, exactly (zero-order hold, :meth:`.SpacecraftModel.discretise`):
   the flexible and thermal states, Ḣ = u, and the rotation vector
   φ = ∫ω dt; the attitude becomes q ⊗ exp(φ/2) (the coning term of a
   rotation axis that moves within the step, O(|ω| |ω̇| dt³), is dropped);
3. rotation sub-flow for dt/2 again.

The composition is symmetric, so second order in the rotation; the flexible
and thermal parts are exact for held inputs.  About a fixed axis (the planar
case) ω × H = 0 and the step reduces to the planar engine's exact propagator.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .incidence import incidence
from .slope import deviation_targets

FASTMATH = {"reassoc", "contract"}
"""LLVM flags of the step's matrix-vector products: reassociated (vectorised) sums and fused multiply-adds."""
ROTATION_ITERATIONS = 30
"""Cap on the fixed-point iterations of the implicit midpoint rule (it converges in 3–5 at h|ω| ~ 1e-4)."""


@njit(cache=True)
def rotate_momentum(z, h, c, R):
    """Rotation sub-flow over h: H (z[:3]) ← cay(g) H, g = h ω̄/2, ω̄ = A_ωH H̄ + c at the midpoint H̄ = (H + H⁺)/2.

    A_ωH = R[:, :3].
    cay(g) H = H + 2(−g × H + g × (g × H))/(1 + |g|²) solves H⁺ − H = −g × (H + H⁺) (the implicit midpoint rule).
    """
    h0, h1, h2 = z[0], z[1], z[2]
    n0, n1, n2 = h0, h1, h2
    g0 = g1 = g2 = 0.0
    for _ in range(ROTATION_ITERATIONS):
        m0, m1, m2 = 0.5 * (h0 + n0), 0.5 * (h1 + n1), 0.5 * (h2 + n2)
        k0 = 0.5 * h * (c[0] + R[0, 0] * m0 + R[0, 1] * m1 + R[0, 2] * m2)
        k1 = 0.5 * h * (c[1] + R[1, 0] * m0 + R[1, 1] * m1 + R[1, 2] * m2)
        k2 = 0.5 * h * (c[2] + R[2, 0] * m0 + R[2, 1] * m1 + R[2, 2] * m2)
        change = max(abs(k0 - g0), abs(k1 - g1), abs(k2 - g2))
        scale = max(abs(k0), abs(k1), abs(k2))
        g0, g1, g2 = k0, k1, k2
        x0, x1, x2 = g1 * h2 - g2 * h1, g2 * h0 - g0 * h2, g0 * h1 - g1 * h0  # g × H
        y0, y1, y2 = g1 * x2 - g2 * x1, g2 * x0 - g0 * x2, g0 * x1 - g1 * x0  # g × (g × H)
        f = 2.0 / (1.0 + g0 * g0 + g1 * g1 + g2 * g2)
        n0, n1, n2 = h0 + f * (y0 - x0), h1 + f * (y1 - x1), h2 + f * (y2 - x2)
        if change <= 1e-15 * scale:  # a few ulp: the iteration contracts by ~h|ω| per pass
            break
    z[0], z[1], z[2] = n0, n1, n2


@njit(cache=True)
def _rate_offset(z, w, n_q, n_dir, R, c):
    """c = A_ωP P_q + A_ωT κ (ΔT_target − ΔT), the part of ω that the rotation sub-flow holds fixed."""
    n_v = 3 + n_q
    for i in range(3):
        s = 0.0
        for j in range(n_q):
            s += R[i, 3 + j] * z[3 + j]
        for d in range(n_dir):
            s += R[i, n_v + d] * (w[d] - z[n_v + n_q + d])
        c[i] = s


@njit(cache=True)
def _quat_step(q, phi):
    """q ← q ⊗ exp(φ/2), renormalised."""
    angle = np.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    cw = np.cos(0.5 * angle)
    s = np.sin(0.5 * angle) / angle if angle > 1e-10 else 0.5 - angle * angle / 48.0
    x, y, zz = s * phi[0], s * phi[1], s * phi[2]
    a0, a1, a2, a3 = q[0], q[1], q[2], q[3]
    q[0] = a0 * cw - a1 * x - a2 * y - a3 * zz
    q[1] = a0 * x + a1 * cw + a2 * zz - a3 * y
    q[2] = a0 * y - a1 * zz + a2 * cw + a3 * x
    q[3] = a0 * zz + a1 * y - a2 * x + a3 * cw
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@njit(cache=True)
def _sun_body(q, s, body_frame, out):
    """s_B = C(q)ᵀ s (or s itself when the sun is fixed in B)."""
    if body_frame:
        out[0], out[1], out[2] = s[0], s[1], s[2]
        return
    w, x, y, zz = q[0], q[1], q[2], q[3]
    out[0] = (1 - 2 * (y * y + zz * zz)) * s[0] + 2 * (x * y + w * zz) * s[1] + 2 * (x * zz - w * y) * s[2]
    out[1] = 2 * (x * y - w * zz) * s[0] + (1 - 2 * (x * x + zz * zz)) * s[1] + 2 * (y * zz + w * x) * s[2]
    out[2] = 2 * (x * zz + w * y) * s[0] + 2 * (y * zz - w * x) * s[1] + (1 - 2 * (x * x + y * y)) * s[2]


@njit(cache=True)
def _inputs(k, z, q, nu, sun, u, body_frame, S0, n_dir, itab, ftab, dirs, slope, targets, mask, w, S, s_B):
    """w = (ΔT_target, u, δe_target) and S per appendage for step k (inputs of length 1 are held for every k).

    The directions where ``mask`` is True take row k of ``targets`` (the finite-difference appendages,
    :mod:`.thermal_fd`) instead of the incidence's target; ``targets`` with no rows: none.  δe_target is the
    slope feedback beyond its reference gain (:func:`.slope.deviation_targets`), from z at the step's start.
    """
    _sun_body(q, sun[k if sun.shape[0] > 1 else 0], body_frame, s_B)
    nu_k = nu[k if nu.shape[0] > 1 else 0]
    incidence(s_B, nu_k, S0, itab, ftab, dirs, w[:n_dir], S)
    if w.shape[0] > n_dir + 3:  # in the dark the step without feedback (advance) and no deviation
        (enabled, e0, per_dir, nd_app, src, scale, G_ref, s_itab, s_ftab, s_dirs, G) = slope
        if nu_k > 0.0:
            deviation_targets(z, s_B, nu_k, S0, enabled, e0, per_dir, nd_app, src, scale, G_ref, s_itab, s_ftab,
                              s_dirs, G, w[n_dir + 3 :])
        else:
            w[n_dir + 3 :] = 0.0
    if targets.shape[0] > 0:
        row = min(k, targets.shape[0] - 1)
        for d in range(n_dir):
            if mask[d]:
                w[d] = targets[row, d]
    ku = k if u.shape[0] > 1 else 0
    w[n_dir], w[n_dir + 1], w[n_dir + 2] = u[ku, 0], u[ku, 1], u[ku, 2]


@njit(cache=True, fastmath=FASTMATH)
def _trapezoid_deviation(z, w, F, n, n_dir, slope, y_end):
    """δe_target ← ½(δe_target(z_k) + δe_target(z_pred)): the slope feedback beyond its reference gain averaged
    over the step (second order), z_pred the step's end predicted with the start value held.

    Only the slope sources (q and ΔT̄, rows ``src`` of F) are predicted; nothing is done when the deviation is zero
    (the reference gain, or no slope states).
    """
    m = w.shape[0]
    if m == n_dir + 3:
        return
    (enabled, e0, per_dir, nd_app, src, scale, G_ref, s_itab, s_ftab, s_dirs, G) = slope
    zero = True
    for r in range(n_dir + 3, m):
        if w[r] != 0.0:
            zero = False
    if zero:
        return
    for c in range(src.shape[0]):
        i = src[c]
        acc = 0.0
        for j in range(n):
            acc += F[i, j] * z[j]
        for j in range(m):
            acc += F[i, n + j] * w[j]
        y_end[c] = scale[c] * acc
    base = n_dir + 3
    for a in range(enabled.shape[0]):
        if not enabled[a]:
            continue
        for j in range(nd_app[a]):
            for k in range(per_dir[a]):
                acc = 0.0
                for l_ in range(nd_app[a]):
                    acc += (G[a, j, l_] - G_ref[a, j, l_]) * y_end[e0[a] + l_ * per_dir[a] + k]
                r = base + e0[a] + j * per_dir[a] + k
                w[r] = 0.5 * (w[r] + acc)


@njit(cache=True, fastmath=FASTMATH)
def advance(z, q, n_steps, every, dt, S0, body_frame, n_q, n_dir, F, R, itab, ftab, dirs, slope, nu, sun, u,
            targets, mask, Z, Q, W, S):
    """Advance (z, q) in place by n_steps; record the samples 0, every, 2 every, … into rows 0, 1, … of Z, Q, W, S.

    Parameters
    ----------
    z, q : state (n,) and quaternion (4,), updated in place.
    every : steps between recorded samples (n_steps a multiple of it when recording).
    dt, S0, body_frame : step (s), full-sun flux (W/m²), whether the sun vector is in B rather than N.
    n_q, n_dir : numbers of modal coordinates and of bending directions.
    F : (1 or 2, n+3, n+m) the linear sub-flow's step [[Φ, Γ], [Φ_φ, Γ_φ]] on (z, w), m inputs; F[1] (when
        given) is the step without slope feedback, taken in the dark (ν = 0), F[0] the one at its reference gain.
    R : (3, 3 + n_q + n_dir) the rotation terms [A_ωH | A_ωP | A_ωT κ].
    itab, ftab, dirs : the :class:`.ThermalTable` arrays.
    slope : the :meth:`.slope.SlopeFeedback.kernel_arrays` and a (K, 2, 2) scratch gain (no slope states: unused).
    nu, sun, u : illumination (k,), sun vector (k, 3), torque (k, 3) per step; k = 1 holds one value.
    targets, mask : held targets (n_steps+1, n_dir) of the FD directions where mask (n_dir,) is True; no rows: none.
    Z, Q, W, S : (n_steps/every + 1, ·) records of z, q, the held w and the incident S; zero rows to record
        nothing.  The step's arithmetic is the same whether or not it records.
    """
    n = z.shape[0]
    m = F.shape[2] - n
    w = np.empty(m)
    S_k = np.empty(itab.shape[0])
    c = np.empty(3)
    z_new = np.empty(n + 3)
    s_B = np.empty(3)
    record = Z.shape[0] > 0
    y_end = np.empty(m - n_dir - 3)
    for k in range(n_steps):
        _inputs(k, z, q, nu, sun, u, body_frame, S0, n_dir, itab, ftab, dirs, slope, targets, mask, w, S_k, s_B)
        if record and k % every == 0:
            j = k // every
            Z[j] = z
            Q[j] = q
            W[j] = w
            S[j] = S_k
        _rate_offset(z, w, n_q, n_dir, R, c)
        rotate_momentum(z, 0.5 * dt, c, R)
        Fk = F[1] if F.shape[0] > 1 and nu[k if nu.shape[0] > 1 else 0] <= 0.0 else F[0]
        _trapezoid_deviation(z, w, Fk, n, n_dir, slope, y_end)
        for i in range(n + 3):
            s = 0.0
            for j in range(n):
                s += Fk[i, j] * z[j]
            for j in range(m):
                s += Fk[i, n + j] * w[j]
            z_new[i] = s
        z[:] = z_new[:n]
        _quat_step(q, z_new[n:])
        _rate_offset(z, w, n_q, n_dir, R, c)
        rotate_momentum(z, 0.5 * dt, c, R)
    if record:
        _inputs(n_steps, z, q, nu, sun, u, body_frame, S0, n_dir, itab, ftab, dirs, slope, targets, mask, w, S_k,
                s_B)
        j = n_steps // every
        Z[j] = z
        Q[j] = q
        W[j] = w
        S[j] = S_k


@njit(cache=True)
def output_rows(Z, Q, W, S, Y_lin, Minv_HH, J_sc, dT0, n_dir, app_dirs, out):
    """The output columns after ``t`` (:func:`.batch.columns`, in order) of each recorded sample: out[c, k].

    Y_lin (r, n + m) maps (z, w) (n_dir bending directions: u = w[n_dir : n_dir + 3]) to ω (rows 0–2), the
    linear part of ω̇ (3–5), then per appendage its tip deflection and its angular momentum h (6 rows each)
    (:attr:`.SpacecraftModel.sample_map`).  Added here:
    ω̇ = Y_lin[3:6] (z, w) − 𝕄⁻¹_ωH (ω × H), T = J_sc ω̇ + ω × J_sc ω − u and H_N = C(q) H (H = z[:3]); the
    ΔT of appendage a are z[dT0 + d] for d in app_dirs[a] … app_dirs[a+1] − 1.
    """
    n, m, r = Z.shape[1], W.shape[1], Y_lin.shape[0]
    y = np.empty(r)
    for k in range(Z.shape[0]):
        for i in range(r):
            s = 0.0
            for j in range(n):
                s += Y_lin[i, j] * Z[k, j]
            for j in range(m):
                s += Y_lin[i, n + j] * W[k, j]
            y[i] = s
        w0, w1, w2 = y[0], y[1], y[2]
        h0, h1, h2 = Z[k, 0], Z[k, 1], Z[k, 2]
        c0, c1, c2 = w1 * h2 - w2 * h1, w2 * h0 - w0 * h2, w0 * h1 - w1 * h0  # ω × H
        d0 = y[3] - (Minv_HH[0, 0] * c0 + Minv_HH[0, 1] * c1 + Minv_HH[0, 2] * c2)
        d1 = y[4] - (Minv_HH[1, 0] * c0 + Minv_HH[1, 1] * c1 + Minv_HH[1, 2] * c2)
        d2 = y[5] - (Minv_HH[2, 0] * c0 + Minv_HH[2, 1] * c1 + Minv_HH[2, 2] * c2)
        j0 = J_sc[0, 0] * w0 + J_sc[0, 1] * w1 + J_sc[0, 2] * w2
        j1 = J_sc[1, 0] * w0 + J_sc[1, 1] * w1 + J_sc[1, 2] * w2
        j2 = J_sc[2, 0] * w0 + J_sc[2, 1] * w1 + J_sc[2, 2] * w2
        g0, g1, g2 = w1 * j2 - w2 * j1, w2 * j0 - w0 * j2, w0 * j1 - w1 * j0  # ω × J_sc ω
        u0, u1, u2 = W[k, n_dir], W[k, n_dir + 1], W[k, n_dir + 2]
        qw, qx, qy, qz = Q[k, 0], Q[k, 1], Q[k, 2], Q[k, 3]
        a0, a1, a2 = qy * h2 - qz * h1, qz * h0 - qx * h2, qx * h1 - qy * h0  # q_v × H
        b0, b1, b2 = qy * a2 - qz * a1, qz * a0 - qx * a2, qx * a1 - qy * a0  # q_v × (q_v × H)
        out[0, k], out[1, k], out[2, k], out[3, k] = qw, qx, qy, qz
        out[4, k], out[5, k], out[6, k] = w0, w1, w2
        out[7, k] = J_sc[0, 0] * d0 + J_sc[0, 1] * d1 + J_sc[0, 2] * d2 + g0 - u0
        out[8, k] = J_sc[1, 0] * d0 + J_sc[1, 1] * d1 + J_sc[1, 2] * d2 + g1 - u1
        out[9, k] = J_sc[2, 0] * d0 + J_sc[2, 1] * d1 + J_sc[2, 2] * d2 + g2 - u2
        out[10, k], out[11, k], out[12, k] = u0, u1, u2
        out[13, k] = h0 + 2.0 * (qw * a0 + b0)
        out[14, k] = h1 + 2.0 * (qw * a1 + b1)
        out[15, k] = h2 + 2.0 * (qw * a2 + b2)
        c = 16
        for a in range(app_dirs.shape[0] - 1):
            base = 6 + 6 * a
            out[c, k], out[c + 1, k], out[c + 2, k] = y[base], y[base + 1], y[base + 2]
            c += 3
            for d in range(app_dirs[a], app_dirs[a + 1]):
                out[c, k] = Z[k, dT0 + d]
                c += 1
            out[c, k] = S[k, a]
            out[c + 1, k], out[c + 2, k], out[c + 3, k] = y[base + 3], y[base + 4], y[base + 5]
            c += 4
