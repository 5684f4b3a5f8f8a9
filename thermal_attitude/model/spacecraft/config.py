"""Parameter schema of the 3-axis spacecraft: the hub, a named appendage list, the sun and the initial state.

The same ``node_name: ros__parameters:`` YAML as the planar plant, with every
value a ROS-representable scalar or flat list::

    hub:        {J_hub: [Jxx, Jxy, Jxz, Jyx, Jyy, Jyz, Jzx, Jzy, Jzz]}     # kg m², about the hub centre, in B
    appendages:
      names: [wing_pos, wing_neg]
      wing_pos: {kind: panel, root: [..], axis: [..], normal: [..], L: .., rhoA: .., EI: .., m_tip: ..,
                 zeta: .., zeta_modes: [], damping: modal, N_modes: ..,
                 thermal: {model: honeycomb_panel, ...}}
    sun:        {frame: inertial, direction: [..], S0: 1367.0, mode: sunrise, ...}
    initial:    {omega: [..], quaternion: [qw, qx, qy, qz]}
    sim: …  node: …  log: …  rerun: …  (as for the planar plant)

Each appendage's keys are the planar ``appendage.*`` and ``thermal.*`` ones
(same units, ranges and defaults; S0 is the sun's, ``sun.S0``).  A panel bends
along ``normal``; a boom along ``normal`` (b_1) and ``axis × normal`` (b_2).
:func:`validate` rejects unknown names, bad values and inconsistent geometry
(non-unit or non-orthogonal vectors, an inertia that is not symmetric positive
definite or violates the triangle inequality) with one line naming the parameter.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import params as P

UNIT_TOL = 1e-9
"""Tolerance on |v| = 1 and on a · n = 0 for the axis, normal and sun vectors."""
QUATERNION_TOL = 1e-6
"""Tolerance on |q| = 1 for every attitude quaternion (``initial.quaternion``, the pd_controller's ``q_ref`` and the
attitude it measures): within it q is normalised (a quaternion typed to 6 decimals is within 3e-7), beyond it
rejected."""

_FLAT_KEYS = ("appendage.L", "appendage.rhoA", "appendage.EI", "appendage.m_tip", "appendage.zeta",
              "appendage.zeta_modes", "appendage.damping", "appendage.N_modes")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_RESERVED = {"names"}

SPACECRAFT_SCHEMA: dict[str, P.Param] = {
    "hub.J_hub": P.Param([1000.0, 0.0, 0.0, 0.0, 1000.0, 0.0, 0.0, 0.0, 1250.0], "kg m^2",
                         "hub inertia about its centre in B, 3x3 row-major (symmetric positive definite)"),
    "appendages.names": P.Param(["boom"], "", "appendage names, in order (each has its own appendages.<name>.* group)",
                                items=str),
    "sun.frame": P.Param("inertial", "", "frame of sun.direction: 'inertial' (N) or 'body' (fixed in B)",
                         choices=("inertial", "body")),
    "sun.direction": P.Param([0.0, 1.0, 0.0], "", "unit vector towards the sun, in sun.frame (sun.mode orbit with"
                             " sun.frame inertial: not used, the orbit's sun (cos beta, 0, sin beta) in N is)"),
    "sun.S0": P.Param(1367.0, "W/m^2", "solar flux at full sun (illumination 1, normal incidence)", 0.0, 1e5, True),
    "initial.omega": P.Param([0.0, 0.0, 0.0], "rad/s", "initial body rate in B (appendages at rest in B)"),
    "initial.quaternion": P.Param([1.0, 0.0, 0.0, 0.0], "", "initial attitude of B relative to N, scalar first"),
    **{k: v for k, v in P.SCHEMA.items() if k.split(".")[0] in ("sun", "sim", "node", "log", "rerun")
       and k != "sun.S0"},
}
"""Names that do not depend on the appendage list."""

APPENDAGE_SCHEMA: dict[str, P.Param] = {
    "kind": P.Param("boom", "", "panel (bends along normal) or boom (bends along normal and axis x normal)",
                    choices=("panel", "boom")),
    "root": P.Param([1.0, 0.0, 0.0], "m", "root position r in B"),
    "axis": P.Param([1.0, 0.0, 0.0], "", "unit axis a in B (undeformed appendage along it)"),
    "normal": P.Param([0.0, 1.0, 0.0], "", "unit bending direction n in B, perpendicular to axis (heated face +n)"),
    **{k.split(".", 1)[1]: P.SCHEMA[k] for k in _FLAT_KEYS},
    **{k: v for k, v in P.SCHEMA.items() if k.startswith("thermal.") and k != "thermal.S0"},
    "thermal.slope_feedback": P.Param(True, "", "heating follows the appendage's own slope (thermal flutter, "
                                      "docs/flutter.md); false: the heating depends on the sun and the attitude only"),
}
"""The keys of one ``appendages.<name>`` group (relative names)."""

VECTOR_SIZES = {"hub.J_hub": 9, "sun.direction": 3, "initial.omega": 3, "initial.quaternion": 4, "root": 3,
                "axis": 3, "normal": 3}


def is_spacecraft(flat: dict) -> bool:
    """True when a flat parameter dict (raw or validated) describes a 3-axis spacecraft (has an appendage list)."""
    return any(k == "appendages" or k.startswith("appendages.") for k in flat)


def schema_for(names: list[str]) -> dict[str, P.Param]:
    """The full schema for an appendage list: the fixed names plus ``appendages.<name>.<key>`` for each."""
    schema = dict(SPACECRAFT_SCHEMA)
    for name in names:
        for key, param in APPENDAGE_SCHEMA.items():
            schema[f"appendages.{name}.{key}"] = param
    return schema


def _names(values: dict) -> list[str]:
    raw = values.get("appendages.names", SPACECRAFT_SCHEMA["appendages.names"].default)
    names = SPACECRAFT_SCHEMA["appendages.names"].check("appendages.names", raw)
    if not names:
        raise ValueError("parameter 'appendages.names': the list is empty; give at least one appendage")
    for name in names:
        if not _NAME.match(name) or name in _RESERVED:
            raise ValueError(f"parameter 'appendages.names': {name!r} is not a valid name "
                             "(a letter, then letters, digits or _; not 'names')")
    if len(set(names)) != len(names):
        raise ValueError(f"parameter 'appendages.names': duplicate names in {names}")
    return names


def _vector(p: dict, name: str, size: int) -> np.ndarray:
    v = np.asarray(p[name], dtype=float)
    if v.shape != (size,):
        raise ValueError(f"parameter {name!r}: got {p[name]!r}; expected {size} numbers")
    return v


def _unit(p: dict, name: str, size: int = 3) -> np.ndarray:
    v = _vector(p, name, size)
    if abs(np.linalg.norm(v) - 1.0) > UNIT_TOL:
        raise ValueError(f"parameter {name!r}: got {p[name]!r} of norm {np.linalg.norm(v):.12g}; must be a unit "
                         f"vector (|v| = 1 within {UNIT_TOL:g})")
    return v


@dataclass(frozen=True)
class ReferenceTorque:
    """A control torque given in the reference frame N (``node.reference_frame_id``), N m."""

    u_N: np.ndarray


def unit_quaternion(name: str, q) -> np.ndarray:
    """q / |q| for a quaternion of 4 finite numbers within :data:`QUATERNION_TOL` of unit norm.

    Parameters
    ----------
    name : str
        What the quaternion is, for the message.
    q : sequence of 4 floats
        Scalar first.

    Returns
    -------
    numpy.ndarray
        The normalised quaternion.

    Raises
    ------
    ValueError
        One line naming ``name``: not 4 finite numbers, or | |q| − 1 | > QUATERNION_TOL.
    """
    v = np.asarray(q, dtype=float)
    if v.shape != (4,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: got {list(np.ravel(q))!r}; expected 4 finite numbers (w, x, y, z)")
    norm = float(np.linalg.norm(v))
    if abs(norm - 1.0) > QUATERNION_TOL:
        raise ValueError(f"{name}: got {v.tolist()!r} of norm {norm:.12g}; must be a unit quaternion "
                         f"(|q| = 1 within {QUATERNION_TOL:g}, then normalised)")
    return v / norm


def sun_direction(p: dict) -> list[float]:
    """The sun direction of a validated set, in ``sun.frame``: the orbit's sun (:meth:`.OrbitSun.sun_vector`,
    (cos β, 0, sin β) in N) with ``sun.mode: orbit`` and ``sun.frame: inertial``, else ``sun.direction``."""
    if p["sun.mode"] == "orbit" and p["sun.frame"] == "inertial":
        from ..flux import OrbitSun

        orbit = OrbitSun(p["sun.altitude"], p["sun.beta_deg"], p["sun.S0"], p["sun.start_phase_deg"], p["sun.shadow"])
        return list(orbit.sun_vector())
    return list(p["sun.direction"])


def hub_inertia(p: dict) -> np.ndarray:
    """J_hub as a 3×3 array; raises ValueError unless symmetric, positive definite and physical."""
    J = _vector(p, "hub.J_hub", 9).reshape(3, 3)
    scale = np.abs(J).max()
    if not np.allclose(J, J.T, rtol=0.0, atol=1e-12 * scale):
        raise ValueError(f"parameter 'hub.J_hub': got {p['hub.J_hub']!r}; must be symmetric")
    eig = np.linalg.eigvalsh(J)
    if eig[0] <= 0.0:
        raise ValueError(f"parameter 'hub.J_hub': principal moments {eig.tolist()}; must all be > 0 kg m^2")
    if eig[2] > eig[0] + eig[1] * (1.0 + 1e-12):
        raise ValueError(f"parameter 'hub.J_hub': principal moments {eig.tolist()} violate the triangle inequality "
                         "(J3 <= J1 + J2) of a physical body")
    return J


def _check_geometry(p: dict, names: list[str]) -> None:
    hub_inertia(p)
    _unit(p, "sun.direction")
    _vector(p, "initial.omega", 3)
    p["initial.quaternion"] = unit_quaternion("parameter 'initial.quaternion'", p["initial.quaternion"]).tolist()
    for name in names:
        g = f"appendages.{name}."
        _vector(p, g + "root", 3)
        a = _unit(p, g + "axis")
        n = _unit(p, g + "normal")
        if abs(float(a @ n)) > UNIT_TOL:
            raise ValueError(f"parameter {g + 'normal'!r}: got {p[g + 'normal']!r}; must be perpendicular to "
                             f"{g + 'axis'} (a . n = {float(a @ n):.3g})")


def validate(values: dict, base: dict | None = None) -> dict:
    """Complete and check a 3-axis parameter set (dotted names).

    Parameters
    ----------
    values : dict
        Dotted names → values, e.g. from a YAML file or ``--set`` overrides.
    base : dict, optional
        A validated set that ``values`` update (defaults: the schema's).

    Returns
    -------
    dict
        Every name of :func:`schema_for` the appendage list, checked and coerced.

    Raises
    ------
    ValueError
        One line naming the offending parameter.
    """
    merged = dict(base or {}, **values)
    names = _names(merged)
    schema = schema_for(names)
    stale = [k for k in merged if k.startswith("appendages.") and k not in schema and k not in values]
    for k in stale:  # groups of appendages dropped from the list by an override
        del merged[k]
    out = P.validate(merged, schema=schema)
    for name, size in VECTOR_SIZES.items():
        keys = [name] if "." in name else [f"appendages.{n}.{name}" for n in names]
        for key in keys:
            _vector(out, key, size)
    _check_geometry(out, names)
    return out


def load_yaml(path: str | Path) -> tuple[str, dict]:
    """Read and validate a 3-axis ``node_name: ros__parameters:`` file → (node_name, parameters).

    Every failure is a ValueError with one line, prefixed by the path.
    """
    node_name, flat = P.read_yaml(path)
    try:
        return node_name, validate(flat)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def appendage_params(p: dict, name: str) -> dict:
    """One appendage's validated keys as a planar-style dict (``appendage.L``, ``thermal.model`` …, ``thermal.S0``)."""
    g = f"appendages.{name}."
    flat = {("appendage." + k if f"appendage.{k}" in _FLAT_KEYS else k): p[g + k] for k in APPENDAGE_SCHEMA}
    flat["thermal.S0"] = p["sun.S0"]
    return flat
