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
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import io as sio
from scipy import signal

from .coupled import SCALAR_OUTPUTS, CoupledModel
from .presets import coupled_model, thermal_model
from .propagate import ExactPropagator
from .thermal import SIGMA_SB, HoneycombPanelThermal

INPUTS = ("S", "u")
"""Input names: sun flux (deviation from S_OP) and control torque on the hub."""
INPUT_UNITS = ("W/m^2", "N m")
OUTPUT_UNITS = {"theta": "rad", "theta_dot": "rad/s", "theta_qs": "rad", "T_TID": "N m", "tip": "m", "dT": "K",
                "M_T": "N m", "H": "N m s"}
"""Units of :data:`~thermal_attitude.model.coupled.SCALAR_OUTPUTS`."""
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
        """Every field as plain numpy arrays and floats (what :func:`save` writes)."""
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

    python-control is an optional dependency, imported here only.

    Parameters
    ----------
    lin : LinearPlant
        From :func:`linearize`.
    discrete : bool
        False: continuous; True: the zero-order-hold pair with ``dt``.

    Returns
    -------
    control.StateSpace
    """
    import control

    A, B = (lin.Ad, lin.Bd) if discrete else (lin.A, lin.B)
    return control.ss(A, B, lin.C, lin.D, lin.dt if discrete else 0, states=list(lin.states),
                      inputs=list(lin.inputs), outputs=list(lin.outputs), name="thermal_attitude")


def check_format(path: str | Path) -> Path:
    """The path if its suffix is one of :data:`FORMATS`, else ValueError."""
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
