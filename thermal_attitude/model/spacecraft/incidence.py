"""Sun incidence on each appendage and the steady temperature difference of each bending direction.

The sun is a unit vector s (in N, or fixed in B) with an illumination factor
ν ≥ 0 (eclipse, penumbra).  In B it is s_B = C(q)ᵀ s_N, with C(q) the
rotation of the scalar-first quaternion q of B relative to N (v_N = C v_B).

* A **panel** with normal n sees S = ν S0 |n·s_B|.  Its heated face is the
  one towards the sun, so the target gradient along n is
  ΔT_target = sign(n·s_B) ΔT_ss(S): with the sun behind it (n·s_B < 0) the
  gradient and M_T change sign.
* A **boom** with axis a sees the perpendicular component
  s_⊥ = s_B − (a·s_B) a, S = ν S0 |s_⊥|, and its gradient is the vector
  ΔT_ss(S) s_⊥/|s_⊥|: the hot side faces the sun, the boom bends away from
  it.  Its components along b_1, b_2 are the targets of the two directions,
  each of which lags with τ (τ dΔT_i/dt = ΔT_target,i − ΔT_i).

ΔT_ss(S) is the appendage's thermal model (:mod:`thermal_attitude.model.thermal.lag`):
linear in S for the boom tube (Eq 23) and the generic model (Eq 1), and the
root of Eq 26–27 for the honeycomb panel, solved here by Newton's method from
above (the residual is increasing and convex in T_lower, so the iterates fall
monotonically onto the root) so that the stepping kernel can call it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..thermal.fd import FDThermal
from ..thermal.lag import SIGMA_SB, HoneycombPanelThermal

PANEL, BOOM = 0, 1
"""Appendage kind codes of :class:`ThermalTable`."""
LINEAR, HONEYCOMB = 0, 1
"""Thermal model codes: ΔT_ss = lin · S, or Eq 26–27."""


def dcm(q: np.ndarray) -> np.ndarray:
    """C(q) for quaternions q (..., 4), scalar first: v_N = C v_B; shape (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    C = np.empty(q.shape[:-1] + (3, 3))
    C[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    C[..., 0, 1] = 2.0 * (x * y - w * z)
    C[..., 0, 2] = 2.0 * (x * z + w * y)
    C[..., 1, 0] = 2.0 * (x * y + w * z)
    C[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    C[..., 1, 2] = 2.0 * (y * z - w * x)
    C[..., 2, 0] = 2.0 * (x * z - w * y)
    C[..., 2, 1] = 2.0 * (y * z + w * x)
    C[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return C


@dataclass(frozen=True)
class ThermalTable:
    """The appendages' incidence geometry and thermal models as flat arrays for the stepping kernel.

    ``kind`` (K,) PANEL/BOOM, ``dir0`` (K,) index of the first bending direction, ``axis`` (K, 3),
    ``dirs`` (n_dir, 3) all bending directions, ``code`` (K,) LINEAR/HONEYCOMB, ``lin`` (K,) K per W/m²,
    ``hc`` (K, 4) honeycomb (α, σε_upper, σε_lower, k/t_core).
    """

    kind: np.ndarray
    dir0: np.ndarray
    axis: np.ndarray
    dirs: np.ndarray
    code: np.ndarray
    lin: np.ndarray
    hc: np.ndarray

    @classmethod
    def build(cls, geometries, thermals) -> ThermalTable:
        """From the appendages' :class:`~.geometry.AppendageGeometry` and thermal models, in order."""
        kind, dir0, code, lin, hc = [], [], [], [], []
        start = 0
        for geo, th in zip(geometries, thermals, strict=True):
            kind.append(PANEL if geo.kind == "panel" else BOOM)
            dir0.append(start)
            start += geo.n_dir
            if isinstance(th, HoneycombPanelThermal):
                code.append(HONEYCOMB)
                lin.append(0.0)
                hc.append((th.absorptivity, SIGMA_SB * th.emissivity, SIGMA_SB * th.emissivity_lower,
                           th.k / th.t_core))
            else:  # a finite-difference model's targets come from its own steps (.thermal_fd): 0 here
                code.append(LINEAR)
                lin.append(0.0 if isinstance(th, FDThermal) else th.dT_steady(1.0))
                hc.append((0.0, 0.0, 0.0, 1.0))
        return cls(np.array(kind, dtype=np.int64), np.array(dir0, dtype=np.int64),
                   np.array([g.axis for g in geometries]), np.vstack([g.directions for g in geometries]),
                   np.array(code, dtype=np.int64), np.array(lin), np.array(hc))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The kernel's packed form: itab (K, 3) = (kind, dir0, code), ftab (K, 8) = (axis, lin, hc), dirs."""
        itab = np.ascontiguousarray(np.column_stack((self.kind, self.dir0, self.code)), dtype=np.int64)
        ftab = np.ascontiguousarray(np.column_stack((self.axis, self.lin, self.hc)))
        return itab, ftab, np.ascontiguousarray(self.dirs)

    def targets(self, s_B: np.ndarray, nu: float, S0: float) -> tuple[np.ndarray, np.ndarray]:
        """(ΔT_target per direction, S per appendage) for a body-frame sun s_B and illumination ν."""
        target = np.empty(self.dirs.shape[0])
        S = np.empty(self.kind.size)
        incidence(np.asarray(s_B, dtype=float), float(nu), float(S0), *self.arrays(), target, S)
        return target, S


@njit(cache=True)
def dT_honeycomb(S, absorptivity, eu, el, cond):
    """Steady ΔT = T_upper − T_lower of Eq 26–27 at flux S (K); Newton on T_lower from (αS/σε_l)^¼."""
    if S <= 0.0:
        return 0.0
    absorbed = absorptivity * S
    T = (absorbed / el) ** 0.25
    for _ in range(100):
        T3 = T * T * T
        Tu = T + el * T3 * T / cond
        Tu3 = Tu * Tu * Tu
        r = eu * Tu3 * Tu + el * T3 * T - absorbed
        dr = 4.0 * eu * Tu3 * (1.0 + 4.0 * el * T3 / cond) + 4.0 * el * T3
        step = r / dr
        T -= step
        if step <= 4e-16 * T:
            break
    return el * T**4 / cond


@njit(cache=True)
def _dT_steady(i, S, itab, ftab):
    if itab[i, 2] == HONEYCOMB:
        return dT_honeycomb(S, ftab[i, 4], ftab[i, 5], ftab[i, 6], ftab[i, 7])
    return ftab[i, 3] * S


@njit(cache=True)
def incidence(s_B, nu, S0, itab, ftab, dirs, target, S_out):
    """Fill target (per direction) and S_out (per appendage) for the body-frame sun s_B (see module docstring)."""
    for i in range(itab.shape[0]):
        d = itab[i, 1]
        if itab[i, 0] == PANEL:
            c = dirs[d, 0] * s_B[0] + dirs[d, 1] * s_B[1] + dirs[d, 2] * s_B[2]
            S = nu * S0 * abs(c)
            dT = _dT_steady(i, S, itab, ftab)
            target[d] = dT if c > 0.0 else (-dT if c < 0.0 else 0.0)
        else:
            ca = ftab[i, 0] * s_B[0] + ftab[i, 1] * s_B[1] + ftab[i, 2] * s_B[2]
            p0 = s_B[0] - ca * ftab[i, 0]
            p1 = s_B[1] - ca * ftab[i, 1]
            p2 = s_B[2] - ca * ftab[i, 2]
            m = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            S = nu * S0 * m
            dT = _dT_steady(i, S, itab, ftab)
            for j in range(2):
                if m > 0.0:
                    target[d + j] = dT * (p0 * dirs[d + j, 0] + p1 * dirs[d + j, 1] + p2 * dirs[d + j, 2]) / m
                else:
                    target[d + j] = 0.0
        S_out[i] = S
