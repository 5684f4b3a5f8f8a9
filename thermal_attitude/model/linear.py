"""The planar plant as a linear state space, for control design.

The coupled model (Eq 18–20) is linear in its state z = (X, P, ΔT) and in the
held inputs w = (ΔT_target, u) (:meth:`CoupledModel.state_space`).  The only
nonlinearity between the physical inputs and the plant is the steady
temperature difference ΔT_target = ΔT_ss(S):

* boom tube (Eq 23) and generic model (Eq 3): ΔT_ss is proportional to S, so
  the export is exact for any flux;
* honeycomb panel (Eq 26–27): ΔT_ss(S) is nonlinear; the export uses its
  derivative at the operating flux S_OP (:func:`dT_steady_slope`).

The export is in deviations about the operating point (flux S_OP held for
ever, no torque, at rest):

    x = z − x_op,   (δS, u) = (S − S_OP, u),   y = y_op + C x + D (δS, u)
    ẋ = A x + B (δS, u)

with x_op = (0, 0, ΔT_ss(S_OP)).  For the boom x_op and y_op are
proportional to S_OP, so the same matrices hold in absolute variables too
(start from x = 0 for a sunrise).  Ẋ jumps when the flux steps (the M̈_T
impulse); with the momentum-like states P the system stays proper and the
jump appears through the feedthrough D of ``theta_dot``.  The discrete pair
(Ad, Bd) is the exact zero-order hold at ``sim.dt``, the same matrices the
exact propagator steps.

:func:`linearize_spacecraft` does the same for the 3-axis engine
(:mod:`thermal_attitude.model.spacecraft`, imported there only) about rest.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import io as sio
from scipy import signal
from scipy.linalg import expm

from .planar.coupled import SCALAR_OUTPUTS, CoupledModel
from .planar.presets import coupled_model, thermal_model
from .planar.propagate import ExactPropagator
from .thermal.lag import SIGMA_SB, HoneycombPanelThermal

INPUTS = ("S", "u")
"""Input names: sun flux (deviation from S_OP) and control torque on the hub."""
INPUT_UNITS = ("W/m^2", "N m")
OUTPUT_UNITS = {"theta": "rad", "theta_dot": "rad/s", "theta_qs": "rad", "T_TID": "N m", "tip": "m", "dT": "K",
                "M_T": "N m", "H": "N m s"}
"""Units of :data:`~thermal_attitude.model.planar.coupled.SCALAR_OUTPUTS`."""
FORMATS = (".npz", ".mat", ".json")
"""File formats :func:`save` writes, by suffix."""


@dataclass(frozen=True)
class LinearPlant:
    """Continuous (A, B, C, D) and discrete (Ad, Bd) matrices of the plant about an operating point.

    Names and units of the states, inputs and outputs come with the matrices;
    ``x_op``, ``u_op``, ``y_op`` are the operating point in absolute values,
    ``dT_target_slope`` ∂ΔT_target/∂S per bending direction (K per W/m²), ``inertia``
    the composite inertia (planar: [[I_sc]], Eq 9; 3-axis: J_sc, kg m²), ``f_system``
    the coupled and ``f_fixed_base`` the cantilever frequencies (Hz).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    dt: float
    states: tuple[str, ...]
    state_units: tuple[str, ...]
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]
    x_op: np.ndarray
    u_op: np.ndarray
    y_op: np.ndarray
    dT_target_slope: np.ndarray
    inertia: np.ndarray
    f_system: np.ndarray
    f_fixed_base: np.ndarray

    @property
    def I_sc(self) -> float:
        """Composite inertia about B3, the axis of the planar θ (Eq 9), kg m²."""
        return float(self.inertia[-1, -1])

    def channel(self, inp: str, out: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the single-input single-output channel ``inp`` → ``out``.

        Parameters
        ----------
        inp : str
            Input name (``"S"`` or ``"u"``).
        out : str
            Output name (one of :attr:`outputs`).

        Returns
        -------
        tuple of numpy.ndarray
            A (n, n), B (n, 1), C (1, n), D (1, 1).
        """
        j, i = _index(self.inputs, inp, "input"), _index(self.outputs, out, "output")
        return self.A, self.B[:, [j]], self.C[[i]], self.D[[i]][:, [j]]

    def frequency_response(self, inp: str, out: str, f: np.ndarray) -> np.ndarray:
        """G(2πi f) = C (sI − A)⁻¹ B + D of the channel ``inp`` → ``out``.

        Parameters
        ----------
        inp, out : str
            Input and output names.
        f : numpy.ndarray
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            Complex gains (output unit per input unit), one per frequency.
        """
        A, B, C, D = self.channel(inp, out)
        s = 2j * math.pi * np.asarray(f, dtype=float)
        X = np.linalg.solve(s[:, None, None] * np.eye(A.shape[0]) - A, np.broadcast_to(B, (s.size, *B.shape)))
        return (C @ X)[:, 0, 0] + D[0, 0]

    def arrays(self) -> dict[str, object]:
        """Every field as plain numpy arrays and floats.

        Returns
        -------
        dict
            Field name → array or float (what :func:`save` writes).
        """
        return {name: (np.array(value) if isinstance(value, tuple) else value)
                for name, value in self.__dict__.items()}


def _index(names: tuple[str, ...], name: str, kind: str) -> int:
    if name not in names:
        raise ValueError(f"unknown {kind} {name!r}; one of {', '.join(names)}")
    return names.index(name)


def dT_steady_slope(thermal, S: float) -> float:
    """dΔT_ss/dS at flux S, K/(W/m²).

    Boom (Eq 23) and generic model (Eq 3): ΔT_ss ∝ S, the slope is ΔT_ss(1).
    Honeycomb panel (Eq 26–27): implicit differentiation of the steady face
    balance (:func:`_panel_slope`).

    Parameters
    ----------
    thermal : BoomTubeThermal, HoneycombPanelThermal or GenericThermal
        The appendage's thermal model.
    S : float
        Operating flux, W/m² (finite, ≥ 0).

    Returns
    -------
    float
        The slope, K per W/m².
    """
    thermal.dT_steady(S)  # validates S
    if isinstance(thermal, HoneycombPanelThermal):
        return _panel_slope(thermal, float(S))
    return thermal.dT_steady(1.0)


def _panel_slope(th: HoneycombPanelThermal, S: float) -> float:
    """dΔT_ss/dS of Eq 26–27.

    With T_u = T_l (1 + r), r = ε_l σ T_l³/k_c (Eq 27, k_c = k/t_core), the
    balance ε_u σ T_u⁴ + ε_l σ T_l⁴ = α S (Eq 26) and ΔT = r T_l give

        dΔT/dS = α r_l / (ε_u σ (1 + r)³ (1 + 4r) + ε_l σ),   r_l = ε_l σ/k_c,

    which stays finite at S = 0 (T_l = 0, r = 0).
    """
    cond = th.k / th.t_core
    eu, el = SIGMA_SB * th.emissivity, SIGMA_SB * th.emissivity_lower
    _, T_l = th.face_temperatures(S)
    r = el * T_l**3 / cond
    return th.absorptivity * (el / cond) / (eu * (1.0 + r) ** 3 * (1.0 + 4.0 * r) + el)


def _names(model: CoupledModel) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """State names and units of z = (θ, q_1…q_N, P_θ, P_q1…P_qN, ΔT)."""
    N = model.app.N
    names = ("theta", *(f"q_{i}" for i in range(1, N + 1)), "P_theta", *(f"P_q{i}" for i in range(1, N + 1)), "dT")
    units = ("rad", *("m",) * N, "N m s", *("kg m/s",) * N, "K")
    return names, units


def linearize(params: dict, S_op: float | None = None, dt: float | None = None) -> LinearPlant:
    """Linearise the planar plant about a held flux S_OP.

    Parameters
    ----------
    params : dict
        A validated parameter set (:func:`thermal_attitude.model.params.validate`).
    S_op : float, optional
        Operating flux, W/m²; default ``thermal.S0``.
    dt : float, optional
        Step of the discrete pair (Ad, Bd), s; default ``sim.dt``.

    Returns
    -------
    LinearPlant
        Matrices, names, units and the operating point.
    """
    S_op = float(params["thermal.S0"] if S_op is None else S_op)
    if not (math.isfinite(S_op) and S_op >= 0.0):
        raise ValueError(f"operating flux S_OP must be finite and >= 0 W/m^2, got {S_op!r}")
    dt = float(params["sim.dt"] if dt is None else dt)
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    slope = dT_steady_slope(thermal, S_op)
    A, Bw = model.state_space()
    to_w = np.diag([slope, 1.0])  # (δS, u) → (δΔT_target, u)
    n = model.n_state
    Y = model.output_map
    prop = ExactPropagator(model, dt)
    dT_op = thermal.dT_steady(S_op)
    x_op = np.zeros(n)
    x_op[-1] = dT_op
    w_op = np.array([dT_op, 0.0])
    states, state_units = _names(model)
    return LinearPlant(
        A=A, B=Bw @ to_w, C=Y[:, :n].copy(), D=Y[:, n:] @ to_w, Ad=prop.Phi.copy(), Bd=prop.Gamma @ to_w, dt=dt,
        states=states, state_units=state_units, inputs=INPUTS, input_units=INPUT_UNITS,
        outputs=SCALAR_OUTPUTS, output_units=tuple(OUTPUT_UNITS[o] for o in SCALAR_OUTPUTS),
        x_op=x_op, u_op=np.array([S_op, 0.0]), y_op=Y @ np.concatenate((x_op, w_op)),
        dT_target_slope=np.array([slope]), inertia=np.array([[model.I_sc]]), f_system=model.system_frequencies,
        f_fixed_base=model.modes.omega / (2.0 * math.pi),
    )


# --- the 3-axis engine ------------------------------------------------------------------------------------------


def _skew(v: np.ndarray) -> np.ndarray:
    """[v×], with [v×] w = v × w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _target_jacobians(model, s_B: np.ndarray, S: float) -> tuple[np.ndarray, np.ndarray]:
    """∂ΔT_target/∂S (n_dir,) and ∂ΔT_target/∂s_B (n_dir, 3) of the incidence law at sun s_B, flux S.

    Panel, normal n, c = n·s: ΔT_target = sign(c) ΔT_ss(S|c|), so ∂/∂S = c ΔT_ss' and ∂/∂s = S ΔT_ss' n.
    Boom, axis a, s_⊥ = s − (a·s)a = m û: ΔT_target,j = ΔT_ss(S m) û·b_j, so ∂/∂S = ΔT_ss' s_⊥·b_j and
    ∂/∂s = S ΔT_ss' (û·b_j) û + ΔT_ss(S m)/m (b_j − (û·b_j) û), → S ΔT_ss'(0) b_j as m → 0.
    """
    n_dir = model.layout.n_dir
    dS, ds = np.zeros(n_dir), np.zeros((n_dir, 3))
    for i, (geo, th) in enumerate(zip(model.appendages, model.thermals, strict=True)):
        d = model.layout.dirs[i].start
        if geo.kind == "panel":
            n = geo.directions[0]
            c = float(n @ s_B)
            slope = dT_steady_slope(th, S * abs(c))
            dS[d], ds[d] = c * slope, S * slope * n
            continue
        a = geo.axis
        perp = s_B - (a @ s_B) * a
        m = float(np.linalg.norm(perp))
        slope = dT_steady_slope(th, S * m)
        for j, b in enumerate(geo.directions):
            dS[d + j] = slope * float(perp @ b)
            if m == 0.0:
                ds[d + j] = S * slope * b
            else:
                u = perp / m
                ub = float(u @ b)
                ds[d + j] = S * slope * ub * u + th.dT_steady(S * m) / m * (b - ub * u)
    return dS, ds


def _spacecraft_names(model) -> tuple[tuple[str, ...], tuple[str, ...], list[str]]:
    """State names and units of (z, φ) = (H, P_q, q, ΔT, e, φ), and the ΔT names (the engine's columns)."""
    modes, dT_names, slope = [], [], []
    for i, geo in enumerate(model.appendages):
        for suffix in ([""] if geo.n_dir == 1 else ["1", "2"]):
            modes += [(geo.name, suffix, n) for n in range(1, geo.app.N + 1)]
            dT_names.append(f"{geo.name}.dT" + (f"_{suffix}" if suffix else ""))
            if model.slope.enabled[i]:
                slope += [f"{geo.name}.e{suffix}_{n}" for n in range(1, geo.app.N + 1)] + [f"{geo.name}.e{suffix}_qs"]
    states = ("H_x", "H_y", "H_z", *(f"{a}.Pq{s}_{n}" for a, s, n in modes), *(f"{a}.q{s}_{n}" for a, s, n in modes),
              *dT_names, *slope, "phi_x", "phi_y", "phi_z")
    units = (*("N m s",) * 3, *("kg m/s",) * len(modes), *("m",) * len(modes), *("K",) * len(dT_names),
             *("K",) * len(slope), *("rad",) * 3)
    return states, units, dT_names


def linearize_spacecraft(params: dict, S_op: float | None = None, dt: float | None = None) -> LinearPlant:
    """Linearise the 3-axis engine about rest, with the flux S_OP held and the configured sun direction.

    At rest ω × H is of second order, so the linear sub-flow (:meth:`SpacecraftModel.linear_flow`) with the
    small-angle rotation vector φ (q = q₀ ⊗ (1, φ/2), φ̇ = ω) is the whole first-order dynamics, plus one term:
    with the sun fixed in N, s_B = C(q)ᵀ s_N ≈ s_B0 + s_B0 × φ changes the thermal targets with the attitude
    (zero when the sun is fixed in B).  The flux input S is the flux at normal incidence, ν S0.

    Slope feedback (:mod:`thermal_attitude.model.spacecraft.slope`) enters with its gain at the operating point
    (the configured sun direction, flux S_OP), and the operating point is the static equilibrium it bends the
    appendages to.  The change of that gain with the attitude and the flux, times the static slope, is not
    included: its effect on the targets is of the static slope's order against the incidence's own.

    Parameters
    ----------
    params : dict
        A validated 3-axis parameter set (:func:`thermal_attitude.model.spacecraft.config.validate`).
    S_op : float, optional
        Operating flux, W/m²; default ``sun.S0``.
    dt : float, optional
        Step of the discrete pair, s; default ``sim.dt``.

    Returns
    -------
    LinearPlant
        States (H, P_q, q, ΔT, φ); inputs S, u_x, u_y, u_z; outputs φ, ω, the disturbance torque T, H (in N)
        and per appendage the tip deflection and ΔT.
    """
    from .spacecraft.incidence import dcm
    from .spacecraft.plant import build_model

    S_op = float(params["sun.S0"] if S_op is None else S_op)
    if not (math.isfinite(S_op) and S_op >= 0.0):
        raise ValueError(f"operating flux S_OP must be finite and >= 0 W/m^2, got {S_op!r}")
    dt = float(params["sim.dt"] if dt is None else dt)
    model = build_model(params)
    lay = model.layout
    n, nd = lay.n_state, lay.n_dir
    C0 = dcm(np.asarray(params["initial.quaternion"], dtype=float))
    s = np.asarray(params["sun.direction"], dtype=float)
    s_B = s if params["sun.frame"] == "body" else C0.T @ s
    model = model.with_slope_gain(model.slope.gains(s_B, 1.0, S_op))
    dS, ds = _target_jacobians(model, s_B, S_op)
    A_f, B_f = model.linear_flow()  # on (z, φ), inputs w = (ΔT_target, u, δe_target = 0: the gain is in A_f)
    couple = ds @ _skew(s_B) if params["sun.frame"] == "inertial" else np.zeros((nd, 3))  # ∂ΔT_target/∂φ
    to_w = np.zeros((model.n_input, n + 3 + 4))  # (x, S, u) → w
    to_w[:nd, n : n + 3], to_w[:nd, n + 3], to_w[nd : nd + 3, n + 4 :] = couple, dS, np.eye(3)
    A = A_f + B_f @ to_w[:, : n + 3]
    B = B_f @ to_w[:, n + 3 :]
    # outputs as Y_x (x) + Y_w (w), then w through to_w
    maps = model.output_maps
    rows_x, rows_w, names, units = [], [], [], []

    def add(label, unit, Yz, Yw, Yphi=None):
        rows_x.append(np.concatenate((Yz, np.zeros(3) if Yphi is None else Yphi)))
        rows_w.append(Yw)
        names.append(label)
        units.append(unit)

    for k, ax in enumerate("xyz"):
        add(f"phi_{ax}", "rad", np.zeros(n), np.zeros(model.n_input), np.eye(3)[k])
    V_z, V_w = maps["V"]
    Vd_z, Vd_w = maps["V_dot"]
    for k, ax in enumerate("xyz"):
        add(f"w{ax}", "rad/s", V_z[k], V_w[k])
    T_z, T_w = model.J_sc @ Vd_z[:3], model.J_sc @ Vd_w[:3] - np.eye(model.n_input)[nd : nd + 3]
    for k, ax in enumerate("xyz"):
        add(f"T{ax}", "N m", T_z[k], T_w[k])
    for k, ax in enumerate("xyz"):
        add(f"H{ax}", "N m s", np.concatenate((C0[k], np.zeros(n - 3))), np.zeros(model.n_input))
    _, _, dT_names = _spacecraft_names(model)
    for i, geo in enumerate(model.appendages):
        tip = model.deflection_map(i, [geo.app.L])[0]
        for k, ax in enumerate("xyz"):
            add(f"{geo.name}.tip_{ax}", "m", tip[k], np.zeros(model.n_input))
        for d in range(lay.dirs[i].start, lay.dirs[i].stop):
            add(dT_names[d], "K", np.eye(n)[lay.dT.start + d], np.zeros(model.n_input))
    Y_x, Y_w = np.array(rows_x), np.array(rows_w)
    C = Y_x + Y_w @ to_w[:, : n + 3]
    D = Y_w @ to_w[:, n + 3 :]
    target_op, _ = model.table.targets(s_B, 1.0, S_op)
    x_op = np.zeros(n + 3)
    x_op[lay.dT] = target_op
    w_op = np.concatenate((target_op, np.zeros(3 + lay.n_e)))
    if lay.n_e:
        x_op = _slope_equilibrium(A, B_f @ w_op, x_op, lay)
    Ad, Bd = _zero_order_hold(A, B, dt)
    states, state_units, _ = _spacecraft_names(model)
    f_fixed = np.unique(np.concatenate([geo.modes.omega for geo in model.appendages])) / (2.0 * math.pi)
    return LinearPlant(
        A=A, B=B, C=C, D=D, Ad=Ad, Bd=Bd, dt=dt, states=states, state_units=state_units,
        inputs=("S", "u_x", "u_y", "u_z"), input_units=("W/m^2", "N m", "N m", "N m"), outputs=tuple(names),
        output_units=tuple(units), x_op=x_op, u_op=np.array([S_op, 0.0, 0.0, 0.0]), y_op=Y_x @ x_op + Y_w @ w_op,
        dT_target_slope=dS, inertia=model.J_sc.copy(), f_system=model.system_frequencies, f_fixed_base=f_fixed,
    )


def _slope_equilibrium(A: np.ndarray, forcing: np.ndarray, x_op: np.ndarray, lay) -> np.ndarray:
    """x_op with the static q and slope lag states e of the equilibrium at rest (A x + forcing = 0 in their rows)."""
    unknown = np.r_[np.arange(lay.q.start, lay.q.stop), np.arange(lay.e.start, lay.e.stop)]
    rows = np.r_[np.arange(3, lay.n_v), np.arange(lay.e.start, lay.e.stop)]
    x = x_op.copy()
    x[unknown] = np.linalg.solve(A[np.ix_(rows, unknown)], -(A[rows] @ x_op + forcing[rows]))
    return x


def _zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) with [Ad Bd; 0 I] = expm([A B; 0 0] dt)."""
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = expm(aug * dt)
    return E[:n, :n], E[:n, n:]


def to_scipy(lin: LinearPlant, discrete: bool = False) -> signal.StateSpace:
    """The plant as a ``scipy.signal.StateSpace``.

    Parameters
    ----------
    lin : LinearPlant
        From :func:`linearize`.
    discrete : bool
        False: continuous (A, B, C, D); True: (Ad, Bd, C, D) with ``dt``.

    Returns
    -------
    scipy.signal.StateSpace
    """
    if discrete:
        return signal.StateSpace(lin.Ad, lin.Bd, lin.C, lin.D, dt=lin.dt)
    return signal.StateSpace(lin.A, lin.B, lin.C, lin.D)


def to_control(lin: LinearPlant, discrete: bool = False):
    """The plant as a python-control ``control.StateSpace`` with named states, inputs and outputs.

    python-control is an optional dependency, imported here only.  It allows no ``.`` in signal names, so
    the 3-axis ``<name>.tip_x`` is ``<name>_tip_x`` there.

    Parameters
    ----------
    lin : LinearPlant
        From :func:`linearize` or :func:`linearize_spacecraft`.
    discrete : bool
        False: continuous; True: the zero-order-hold pair with ``dt``.

    Returns
    -------
    control.StateSpace
    """
    import control

    def names(labels):
        return [label.replace(".", "_") for label in labels]

    A, B = (lin.Ad, lin.Bd) if discrete else (lin.A, lin.B)
    return control.ss(A, B, lin.C, lin.D, lin.dt if discrete else 0, states=names(lin.states),
                      inputs=names(lin.inputs), outputs=names(lin.outputs), name="thermal_attitude")


def check_format(path: str | Path) -> Path:
    """Check an output path's suffix.

    Parameters
    ----------
    path : str or Path
        The output file.

    Returns
    -------
    Path
        The path if its suffix is one of :data:`FORMATS`; ValueError otherwise.
    """
    path = Path(path)
    if path.suffix not in FORMATS:
        raise ValueError(f"--out must end in {', '.join(FORMATS)}, got {str(path)!r}")
    return path


def save(lin: LinearPlant, path: str | Path) -> Path:
    """Write the plant as .npz (numpy.load), .mat (scipy.io.loadmat, MATLAB) or .json (plain lists).

    Parameters
    ----------
    lin : LinearPlant
        From :func:`linearize`.
    path : str or pathlib.Path
        Output file; its suffix selects the format.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = check_format(path)
    data = lin.arrays()
    if path.suffix == ".npz":
        np.savez(path, **data)
    elif path.suffix == ".mat":
        sio.savemat(path, {k: (np.array(v, dtype=object) if np.asarray(v).dtype.kind == "U" else v)
                           for k, v in data.items()})
    else:
        path.write_text(json.dumps({k: np.asarray(v).tolist() for k, v in data.items()}, indent=1) + "\n")
    return path
