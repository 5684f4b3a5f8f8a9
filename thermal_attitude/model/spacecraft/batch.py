"""Batch simulation of the 3-axis spacecraft: a whole input history through the compiled step.

:func:`simulate` holds the illumination ν(t_k), the sun vector s(t_k) and the
torque u(t_k) over step k, exactly as :class:`.plant.SpacecraftPlant` does
when they are set before the step, and returns the output columns of
:func:`columns` sampled at t_k = k dt.
"""

from __future__ import annotations

import numpy as np

from ..planar.presets import flux_history
from .config import sun_direction
from .dynamics import SpacecraftModel
from .stations import station_columns
from .stepper import Stepper, build_model
from .thermal_fd import FDDrive

STATE_COLUMNS = ("t", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "Tx", "Ty", "Tz", "ux", "uy", "uz",
                 "Hx", "Hy", "Hz")
"""The spacecraft columns, in order; the per-appendage ones follow (see :func:`appendage_columns`)."""


def _names_of(geo) -> list[str]:
    n = geo.name
    dT = [f"{n}.dT"] if geo.n_dir == 1 else [f"{n}.dT_1", f"{n}.dT_2"]
    return [f"{n}.tip_x", f"{n}.tip_y", f"{n}.tip_z", *dT, f"{n}.S", f"{n}.hx", f"{n}.hy", f"{n}.hz"]


def appendage_columns(model: SpacecraftModel) -> list[str]:
    """Per appendage: ``<name>.tip_x|y|z`` (m, B), ``<name>.dT`` or ``.dT_1|.dT_2`` (K), ``<name>.S`` (W/m²),
    ``<name>.hx|hy|hz`` (its angular momentum about the hub centre, N m s, B)."""
    return [c for geo in model.appendages for c in _names_of(geo)]


def columns(model: SpacecraftModel, t: np.ndarray, Z: np.ndarray, Q: np.ndarray, W: np.ndarray,
            S: np.ndarray) -> dict[str, np.ndarray]:
    """Output columns for recorded samples.

    Parameters
    ----------
    model : SpacecraftModel
    t : (K,) sample times, s.
    Z, Q, W, S : (K, ·) states z, quaternions (scalar first, B relative to N), held inputs
        w = (ΔT_target, u) and incident flux per appendage.

    Returns
    -------
    dict
        :data:`STATE_COLUMNS` (ω in B, rad/s; T = J_sc ω̇ + ω × J_sc ω − u in B, N m; u in B; H in N, N m s)
        then :func:`appendage_columns`, then the deflections at stations along each appendage
        (:func:`.stations.station_columns`: ``<name>.v_0.25L`` … ``<name>.v_L``, a boom's with ``_1``, ``_2``).
    """
    return {"t": t, **dict(zip(output_names(model), model.sample(Z, Q, W, S), strict=True)),
            **station_columns(model, Z)}


def output_names(model: SpacecraftModel) -> tuple[str, ...]:
    """The columns after ``t``, in the order of :meth:`.SpacecraftModel.sample`."""
    return (*STATE_COLUMNS[1:], *appendage_columns(model))


class DerivedColumns:
    """The body angular acceleration and each appendage's thermal moment from the output columns.

    Built once per model; calling it on columns (floats for one sample, or arrays) gives

    * ``dwx, dwy, dwz``: ω̇ = J_sc⁻¹ (T + u − ω × J_sc ω), rad/s², B (the definition of T inverted: the right
      limit, with the inputs held over the step that starts there);
    * ``<name>.M_T`` (panel) or ``.M_T_1, .M_T_2`` (boom): M_T = c_M ΔT per bending direction (Eq 14), N m.

    The arithmetic is written out element by element, so that one sample costs a few µs in plain floats.

    Parameters
    ----------
    model : SpacecraftModel
    """

    def __init__(self, model: SpacecraftModel):
        self.J = model.J_sc.tolist()
        self.J_inv = np.linalg.inv(model.J_sc).tolist()
        lay = model.layout
        self.moments = []
        for i, geo in enumerate(model.appendages):
            suffixes = [""] if geo.n_dir == 1 else ["_1", "_2"]
            for d, suffix in zip(range(lay.dirs[i].start, lay.dirs[i].stop), suffixes, strict=True):
                self.moments.append((f"{geo.name}.M_T{suffix}", f"{geo.name}.dT{suffix}", float(model.c_M[d])))

    def __call__(self, cols: dict) -> dict:
        """The derived columns of ``cols`` (at least ω, T, u and every ΔT column of :func:`columns`).

        Parameters
        ----------
        cols : dict
            Column name → float or array.

        Returns
        -------
        dict
            ``dwx|dwy|dwz`` and the thermal moments, as floats or arrays like ``cols``.
        """
        J, Ji = self.J, self.J_inv
        w = (cols["wx"], cols["wy"], cols["wz"])
        h = [J[i][0] * w[0] + J[i][1] * w[1] + J[i][2] * w[2] for i in range(3)]
        r = (cols["Tx"] + cols["ux"] - (w[1] * h[2] - w[2] * h[1]),
             cols["Ty"] + cols["uy"] - (w[2] * h[0] - w[0] * h[2]),
             cols["Tz"] + cols["uz"] - (w[0] * h[1] - w[1] * h[0]))
        out = {f"dw{a}": Ji[i][0] * r[0] + Ji[i][1] * r[1] + Ji[i][2] * r[2] for i, a in enumerate("xyz")}
        for name, dT, c_M in self.moments:
            out[name] = c_M * cols[dT]
        return out


def _per_sample(f, t: np.ndarray, shape: tuple) -> np.ndarray:
    v = np.broadcast_to(np.asarray(f(t), dtype=float), (t.size, *shape))
    if not np.all(np.isfinite(v)):
        raise ValueError("input history has non-finite values")
    return np.ascontiguousarray(v)


def simulate(params: dict, duration: float | None = None, dt: float | None = None, illumination=None, sun=None,
             torque=None) -> dict[str, np.ndarray]:
    """Run a validated 3-axis parameter set; one array per output column, sampled at t_k = k dt.

    Parameters
    ----------
    params : dict
        Validated parameters (:func:`thermal_attitude.model.spacecraft.config.validate`).
    duration, dt : float, optional
        Horizon and step, s (defaults ``sim.duration``, ``sim.dt``).
    illumination : callable, optional
        ν(t) for an array of times (default: the ``sun.mode`` history, as a fraction of S0).
    sun : callable, optional
        Unit sun vectors (len(t), 3) in ``sun.frame`` (default: :func:`.config.sun_direction` throughout).
    torque : callable, optional
        Control torques (len(t), 3), N m, in B (default zero).

    Returns
    -------
    dict
        The columns of :func:`columns`.
    """
    duration = params["sim.duration"] if duration is None else float(duration)
    dt = params["sim.dt"] if dt is None else float(dt)
    if not (np.isfinite(duration) and duration > 0 and np.isfinite(dt) and dt > 0):
        raise ValueError(f"duration and dt must be finite and > 0, got {duration}, {dt}")
    model = build_model(params)
    K = int(round(duration / dt))
    t = np.arange(K + 1) * dt
    nu_of_t = flux_history({**params, "thermal.S0": 1.0}) if illumination is None else illumination
    nu = _per_sample(nu_of_t, t, ())
    s = np.asarray(sun_direction(params), dtype=float)
    sun_k = _per_sample(lambda _t: s, t[:1], (3,)) if sun is None else _per_sample(sun, t, (3,))
    u = np.zeros((1, 3)) if torque is None else _per_sample(torque, t, (3,))
    stepper = Stepper(model, dt, params["sun.S0"], params["sun.frame"] == "body")
    z = model.initial_state(params["initial.omega"])
    q = np.array(params["initial.quaternion"], dtype=float)
    rec = (np.empty((K + 1, model.n_state)), np.empty((K + 1, 4)), np.empty((K + 1, model.n_input)),
           np.empty((K + 1, len(model.appendages))))
    if FDDrive.needed(model):
        _run_fd(FDDrive(model, params, dt), stepper, z, q, K, nu, sun_k, u, rec)
    else:
        stepper.advance(z, q, K, nu, sun_k, u, rec)
    return columns(model, t, *rec)


def _run_fd(drive: FDDrive, stepper: Stepper, z, q, K: int, nu, sun, u, rec) -> None:
    """The run with FD appendages: one thermal step per m physics steps, as :class:`.plant.SpacecraftPlant` does."""
    z[drive.model.layout.dT] += drive.delta_T()

    def at(a, k, count):  # the rows of a per-step input over steps k … k + count (a held input stays one row)
        return a if a.shape[0] == 1 else a[k : k + count + 1]

    for k in range(0, K, drive.m):
        count = min(drive.m, K - k)
        held = drive.plan(q, sun[k if sun.shape[0] > 1 else 0], nu[k] * stepper.S0, stepper.body_frame)
        stepper.advance(z, q, count, at(nu, k, count), at(sun, k, count), at(u, k, count),
                        tuple(r[k : k + count + 1] for r in rec), held)
