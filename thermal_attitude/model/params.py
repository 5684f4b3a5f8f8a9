"""The parameter schema: one place for names, units, ranges and defaults.

The node declares its ROS parameters from :data:`SCHEMA` (descriptions and
ranges become ParameterDescriptors); the CLI reads the same YAML files.  Names
are dotted (``appendage.EI``); YAML files nest them under
``<node_name>: ros__parameters:`` as ROS 2 expects.  No ROS import here.

This is the planar schema and the machinery of every schema; the 3-axis schema
(:mod:`thermal_attitude.model.spacecraft.config`) extends it, and the one config
loader, :func:`thermal_attitude.model.loader.load_config`, stands above both.
It imports nothing else of the model.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import yaml


@dataclass(frozen=True)
class Param:
    """One parameter: default, unit, description and allowed values.

    ``lo``/``hi`` bound numbers (``lo_open`` excludes lo); ``choices`` lists
    allowed strings.  The type is the default's type (float, int, str, list);
    ``items`` is the element type of a list (float or str).
    """

    default: object
    unit: str
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] | None = None
    items: type = float

    @property
    def kind(self) -> type:
        """Python type of the value."""
        return type(self.default)

    def allowed(self) -> str:
        """Human-readable allowed range.

        Returns
        -------
        str
            E.g. ``(0, 1e+09]``, ``one of 'eq2', 'tube'`` or ``a list of strings``.
        """
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "a string"
        if self.kind is list:
            return "a list of strings" if self.items is str else "a list of finite numbers"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open else '['}{lo}, {hi}]"

    def check(self, name: str, value):
        """Check one value against the type and the allowed range.

        Parameters
        ----------
        name : str
            The parameter's dotted name, for the message.
        value : object
            The value to check.

        Returns
        -------
        object
            The value coerced to the parameter's type.  ValueError naming the parameter and its allowed
            range otherwise.
        """
        kind = self.kind
        bad = ValueError(f"parameter {name!r}: got {value!r}; allowed: {self.allowed()} {self.unit}".rstrip())
        if kind is str:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise bad
            return value
        if kind is bool:
            if not isinstance(value, bool):
                raise bad
            return value
        if kind is list:
            if not isinstance(value, (list, tuple)):
                raise bad
            if self.items is str:
                if not all(isinstance(v, str) and v for v in value):
                    raise bad
                return list(value)
            vals = [_number(v, bad) for v in value]
            return vals
        if kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                if not (isinstance(value, float) and value.is_integer()):
                    raise bad
            value = int(value)
        else:
            value = _number(value, bad)
        too_low = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        too_high = self.hi is not None and value > self.hi
        if too_low or too_high:
            raise bad
        return value


def _number(value, bad: ValueError) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise bad
    value = float(value)
    if not math.isfinite(value):
        raise bad
    return value


def _p(default, unit, description, lo=None, hi=None, lo_open=False, choices=None, items=float) -> Param:
    return Param(default, unit, description, lo, hi, lo_open, choices, items)


SCHEMA: dict[str, Param] = {
    # hub
    "hub.I_hub": _p(1250.0, "kg m^2", "rigid-hub moment of inertia about B3", 0.0, 1e9, True),
    "hub.R_sc": _p(1.0, "m", "hub radius (appendage root offset)", 0.0, 1e3),
    # appendage structure
    "appendage.L": _p(7.5, "m", "appendage length", 0.0, 1e3, True),
    "appendage.rhoA": _p(0.087, "kg/m", "mass per unit length rho*A", 0.0, 1e5, True),
    "appendage.EI": _p(84.0, "N m^2", "bending stiffness", 0.0, 1e12, True),
    "appendage.m_tip": _p(1.5, "kg", "tip mass (no rotatory inertia)", 0.0, 1e6),
    "appendage.zeta": _p(0.001, "", "damping ratio of every fixed-base mode, read as appendage.damping says", 0.0,
                         1.0),
    "appendage.zeta_modes": _p([], "", "per-mode damping ratios zeta_1..zeta_N, each in [0, 1] (empty = zeta for "
                               "every mode; otherwise exactly N_modes values)"),
    "appendage.damping": _p("modal", "", "reading of zeta: 'modal' = C = diag(2 zeta_n omega_n) on the "
                            "mass-normalised fixed-base modes, acting on the whole body-frame velocity (zeta_n is "
                            "each mode's damping ratio, tip mass included); 'distributed' = Eq 7 and Eq 19 as "
                            "printed, c_damp = 2 zeta omega_n rhoA on the beam only (with a tip mass, mode n rings "
                            "down at zeta_n times the beam's share of its modal mass)",
                            choices=("modal", "distributed")),
    "appendage.N_modes": _p(5, "", "number of fixed-base modes N", 1, 100),
    # thermal
    "thermal.model": _p("boom_tube", "", "thermal model", choices=("boom_tube", "honeycomb_panel", "generic",
                                                                    "honeycomb_panel_fd", "boom_tube_fd")),
    "thermal.tau_model": _p("eq2", "", "boom time constant: Eq 2 or Eq 24", choices=("eq2", "tube")),
    "thermal.S0": _p(1367.0, "W/m^2", "solar flux at full sun", 0.0, 1e5, True),
    "thermal.alpha_cte": _p(1.69e-5, "1/K", "coefficient of thermal expansion", 0.0, 1e-2, True),
    "thermal.absorptivity": _p(0.30, "", "solar absorptivity (upper face)", 0.0, 1.0, True),
    "thermal.emissivity": _p(0.13, "", "emissivity (tube, or upper face)", 0.0, 1.0, True),
    "thermal.emissivity_lower": _p(0.86, "", "emissivity of the lower face (panel)", 0.0, 1.0, True),
    "thermal.rho": _p(8026.0, "kg/m^3", "density of the conducting material", 0.0, 1e5, True),
    "thermal.k": _p(16.6, "W/(m K)", "thermal conductivity", 0.0, 1e4, True),
    "thermal.c": _p(502.0, "J/(kg K)", "specific heat", 0.0, 1e5, True),
    "thermal.R_tube": _p(9.53e-3, "m", "boom tube radius", 0.0, 10.0, True),
    "thermal.h_wall": _p(2.03e-4, "m", "boom wall thickness", 0.0, 1.0, True),
    "thermal.t_core": _p(9.525e-3, "m", "panel honeycomb core thickness", 0.0, 1.0, True),
    "thermal.t_face": _p(2.54e-4, "m", "panel facesheet thickness", 0.0, 1.0),
    "thermal.L_char": _p(0.01, "m", "generic model: characteristic length of Eq 2", 0.0, 10.0, True),
    "thermal.dT_ss": _p(10.0, "K", "generic model: steady dT at S0", 0.0, 1e4, True),
    "thermal.M_Tss": _p(1.0, "N m", "generic model: steady M_T at S0", 0.0, 1e7, True),
    # finite-difference thermal models (honeycomb_panel_fd, boom_tube_fd)
    "thermal.rho_face": _p(2700.0, "kg/m^3", "FD panel: facesheet density (6061-T6)", 0.0, 1e5),
    "thermal.c_face": _p(896.0, "J/(kg K)", "FD panel: facesheet specific heat (6061-T6)", 0.0, 1e5),
    "thermal.emissivity_inner": _p(0.0, "", "FD boom: inner-wall emissivity (0 = adiabatic inside)", 0.0, 1.0),
    "thermal.fd_cells": _p(0, "", "FD: core cells (panel) or nodes around the tube (boom); 0 = 16 / 32", 0, 4096),
    "thermal.fd_dt": _p(0.0, "s", "FD: thermal step, a whole multiple of sim.dt (0 = tau/25 rounded down)",
                        0.0, 1e4),
    "thermal.fd_initial": _p("uniform", "", "FD: initial temperatures: uniform fd_T0, or the periodic state of"
                             " the sun.* orbit", choices=("uniform", "periodic_orbit")),
    "thermal.fd_T0": _p(200.0, "K", "FD: uniform initial temperature", 0.0, 1e4, True),
    # sun-flux history (batch runs and the live 3-axis plant until a flux input; the live planar plant ignores it)
    "sun.mode": _p("sunrise", "", "flux history", choices=("sunrise", "eclipses", "orbit", "dark")),
    "sun.sunrise_time": _p(0.0, "s", "sunrise mode: time of the step 0 -> S0", -1e9, 1e9),
    "sun.events": _p([0.0], "s", "eclipses mode: alternating sunrise/sunset ramp start times", None, None),
    "sun.ramp": _p(0.0, "s", "eclipses mode: penumbra ramp duration", 0.0, 1e5),
    "sun.altitude": _p(500e3, "m", "orbit mode: circular-orbit altitude", 0.0, 1e9, True),
    "sun.beta_deg": _p(0.0, "deg", "orbit mode: beta angle", -90.0, 90.0),
    "sun.start_phase_deg": _p(180.0, "deg", "orbit mode: orbit angle from orbit noon at t = 0", -360.0, 360.0),
    "sun.shadow": _p("conical", "", "orbit mode: shadow model", choices=("cylindrical", "conical")),
    # integration
    "sim.dt": _p(0.01, "s", "physics step (exact propagator: any size is stable)", 0.0, 100.0, True),
    "sim.duration": _p(600.0, "s", "batch run duration", 0.0, 1e9, True),
    # ROS node (thermal_attitude.ros.plant_node); batch runs ignore these
    "node.publish_rate": _p(50.0, "Hz", "telemetry rate; 1/(rate dt) must be a whole number of steps", 0.0, 1e4, True),
    "node.real_time_factor": _p(1.0, "", "sim seconds per wall second; 1 = real time, 0 = unlimited", 0.0, 1e6),
    "node.publish_clock": _p("auto", "", "publish /clock: 'auto' = unless real_time_factor is 1",
                             choices=("auto", "always", "never")),
    "node.max_lag": _p(0.0, "s", "wall-clock lag after which pacing restarts from now (0 = always catch up)",
                       0.0, 3600.0),
    "node.autostart": _p(True, "", "step from start-up; false = wait for ~/run"),
    "node.lockstep": _p(False, "", "after each sample, wait for the control_torque stamped with it"),
    "node.lockstep_timeout": _p(1.0, "s", "lockstep: wall time to wait before stepping on without it",
                                0.0, 3600.0, True),
    "node.stop_time": _p(0.0, "s", "sim time at which stepping holds (0 = run for ever)", 0.0, 1e9),
    "node.frame_id": _p("body", "", "body frame B (B1 along the undeformed appendage, rotation about B3)"),
    "node.reference_frame_id": _p("inertial", "", "inertial frame N the attitude is given in"),
    "node.max_flux": _p(2e4, "W/m^2", "largest accepted sun_flux input", 0.0, 1e6, True),
    "node.max_torque": _p(1e3, "N m", "largest accepted control torque component", 0.0, 1e9, True),
    "node.max_stamp_lead": _p(1.0, "s", "largest accepted lead of a control_torque stamp over the plant's sim time",
                              0.0, 1e12),
    "node.torque_timeout": _p(0.0, "s", "sim time after which a control torque not refreshed is zeroed (0 = off)",
                              0.0, 1e9),
    "node.telemetry_reliability": _p("best_effort", "", "telemetry QoS reliability (start-up only)",
                                     choices=("best_effort", "reliable")),
    "node.telemetry_depth": _p(5, "", "telemetry QoS history depth (start-up only)", 1, 100000),
    "node.diagnostics_period": _p(1.0, "s", "wall-clock period of /diagnostics", 0.0, 3600.0, True),
    # logging and visualisation (start-up only)
    "log.mcap_path": _p("", "", "MCAP file the plant records its topics to ('' = off)"),
    "log.compression": _p("zstd", "", "MCAP chunk compression", choices=("zstd", "lz4", "none")),
    "log.topics": _p([], "", "topics the plant records (relative names, /clock, /diagnostics; empty = all)",
                     items=str),
    "rerun.mode": _p("off", "", "Rerun mirror", choices=("off", "spawn", "connect", "serve", "save")),
    "rerun.url": _p("", "", "connect mode: gRPC URL of a running viewer ('' = Rerun's default)"),
    "rerun.path": _p("", "", "save mode: .rrd output path"),
    "rerun.grpc_port": _p(9876, "", "serve mode: gRPC port", 1, 65535),
    "rerun.web_port": _p(9090, "", "serve mode: web viewer port", 1, 65535),
    "rerun.bind": _p("127.0.0.1", "", "serve mode: address the servers bind to"),
}


def validate(values: dict, base: dict | None = None, *, schema: dict[str, Param] | None = None) -> dict:
    """Complete and check a parameter set.

    Unknown names are rejected (typos must not be silently ignored).

    Parameters
    ----------
    values : dict
        Dotted names → values to check.
    base : dict, optional
        A validated set that ``values`` update (default: the schema defaults).
    schema : dict, optional
        Name → :class:`Param`; :data:`SCHEMA` (the plant's) unless another node passes its own.

    Returns
    -------
    dict
        Every name of the schema, checked and coerced.  ValueError naming the parameter and its allowed
        range otherwise.
    """
    schema = SCHEMA if schema is None else schema
    unknown = sorted(set(values) - set(schema))
    if unknown:
        raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
    out = {k: p.default for k, p in schema.items()} if base is None else dict(base)
    for name, value in values.items():
        out[name] = schema[name].check(name, value)
    _check_zeta_modes(out)
    return out


def _check_zeta_modes(out: dict) -> None:
    """Each ``…zeta_modes`` is empty or N_modes ratios in [0, 1] (one line naming it otherwise)."""
    for name, value in out.items():
        if not name.endswith(".zeta_modes") or not value:
            continue
        n_modes = out[name[: -len("zeta_modes")] + "N_modes"]
        if len(value) != n_modes or not all(0.0 <= z <= 1.0 for z in value):
            raise ValueError(f"parameter {name!r}: got {value!r}; allowed: empty, or N_modes = {n_modes} damping "
                             "ratios, each in [0, 1]")


class _YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e5`` and ``1.0e5`` as floats, as ROS 2's parameter-file parser does.

    PyYAML follows YAML 1.1, whose floats need a dot and a signed exponent: it reads ``1e5`` as a string,
    so a file the plant node reads as 100000.0 would be rejected by the CLI.
    """


_YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def parse_value(text: str) -> object:
    """A parameter value written as YAML (``--set``, ``--vary`` lists, parameter files).

    Parameters
    ----------
    text : str
        The YAML text.

    Returns
    -------
    object
        The value; numbers with an exponent (``1e5``) are floats, as ROS 2 reads them.
    """
    return yaml.load(text, Loader=_YamlLoader)


def flatten(tree: dict, prefix: str = "") -> dict:
    """Nested mapping → dotted names.

    Parameters
    ----------
    tree : dict
        Groups as nested mappings.
    prefix : str
        Prepended to every name.

    Returns
    -------
    dict
        Dotted names → leaf values.
    """
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def load_yaml(path: str | Path) -> tuple[str, dict]:
    """Read and validate a planar ``node_name: ros__parameters:`` file.

    Parameters
    ----------
    path : str or Path
        The planar parameter file (:func:`read_yaml`), checked against :data:`SCHEMA`.

    Returns
    -------
    tuple[str, dict]
        (node_name, validated parameters).  Every failure (missing file, broken YAML, wrong layout, bad
        value) is a ValueError with one clear line.
    """
    node_name, flat = read_yaml(path)
    try:
        return node_name, validate(flat)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def read_yaml(path: str | Path) -> tuple[str, dict]:
    """Read a ``node_name: ros__parameters:`` file without validating it.

    Parameters
    ----------
    path : str or Path
        A YAML file with one top-level key (the node name) and ``ros__parameters:`` under it.

    Returns
    -------
    tuple[str, dict]
        (node_name, dotted names → raw values).  A missing file, broken YAML or a wrong layout is a
        ValueError with one clear line.
    """
    path = Path(path)
    try:
        doc = parse_value(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read parameter file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ValueError(f"{path}: invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(doc, dict) or len(doc) != 1:
        raise ValueError(f"{path}: expected one top-level key '<node_name>: ros__parameters:'")
    (node_name, body), = doc.items()
    if not isinstance(body, dict) or set(body) != {"ros__parameters"} or not isinstance(body["ros__parameters"], dict):
        raise ValueError(f"{path}: expected '{node_name}: ros__parameters:' with a mapping under it")
    return str(node_name), flatten(body["ros__parameters"])


def parse_override(text: str) -> tuple[str, object]:
    """One ``--set`` override.

    Parameters
    ----------
    text : str
        ``key=value``, the value parsed as YAML.

    Returns
    -------
    tuple[str, object]
        (key, value); ValueError without an ``=``.
    """
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, raw = text.split("=", 1)
    return key.strip(), parse_value(raw)


def nest(flat: dict) -> dict:
    """Dotted names → nested mapping (the inverse of :func:`flatten`).

    Parameters
    ----------
    flat : dict
        Dotted names → values.

    Returns
    -------
    dict
        Groups as nested mappings.
    """
    tree: dict = {}
    for name, value in flat.items():
        *groups, leaf = name.split(".")
        node = tree
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    return tree


def dump_yaml(values: dict, node_name: str = "/**/plant", header: str = "") -> str:
    """A complete parameter set as a ``node_name: ros__parameters:`` file, every schema key in schema order.

    Parameters
    ----------
    values : dict
        A complete planar parameter set.
    node_name : str
        The top-level key.
    header : str
        Comment lines put above the YAML.

    Returns
    -------
    str
        The file's text.
    """
    ordered = {name: values[name] for name in SCHEMA}
    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return comment + yaml.safe_dump({node_name: {"ros__parameters": nest(ordered)}}, sort_keys=False)


DOCS_INTRO = """\
The plant's parameters, one row per entry of the schema (`SCHEMA` in `thermal_attitude/model/params.py`).
This file is generated from it: `python -m thermal_attitude.model.loader docs` rewrites it, and
`test/test_docs.py` fails when it is stale.

The YAML files use the ROS 2 layout `plant: ros__parameters:` with the groups nested (`hub:`, `appendage:`, …);
the CLI reads the same files (`config/boom.yaml` and `config/solar_panel.yaml` are complete examples, regenerated
with `python -m thermal_attitude.model.loader config`). Every value outside its range, and every unknown name, is
rejected with a one-line error naming the parameter and its range (at start-up: exit status 2; at run time: the
whole set is rejected with the reason and the plant keeps running). Physics keys (`hub.*`, `appendage.*`,
`thermal.*`, `sim.dt`) can be set at run time: the model is rebuilt and the state carries over (θ, θ̇ and ΔT,
and the modal state where the modes are unchanged; where `L`, `rhoA`, `EI` or `m_tip` change the modes, the
appendage restarts at its quasistatic shape), and sim time carries on; another `appendage.N_modes` (3-axis:
`N_modes` or `kind`), or any physics change to a finite-difference thermal model, is refused at run time with the
reason (docs/ros_node.md). `sim.duration` is
for batch runs. The `sun.*` history is the batch run's flux, and the live plant (planar and 3-axis) follows it too,
sample for sample, from t = 0 and after every `~/reset`, until a `sun_flux` or `illumination` input or
`~/set_sunlight` replaces it (`eclipse` holds the flux at 0 meanwhile; a 3-axis `sun_vector` input replaces
`sun.direction` only; docs/spacecraft.md). A run-time `sun.*` change applies from that instant. For a plant that
takes its flux from its topics only, start it dark: `sun.mode: dark`. A namespaced plant needs a `/**/plant:` (or
`/ns/plant:`) key.
"""
"""The prose above the table of docs/parameters.md."""


def _type_name(param: Param) -> str:
    names = {float: "float", int: "int", str: "string", bool: "bool"}
    return f"{names[param.items]} list" if param.kind is list else names[param.kind]


def _default_text(param: Param) -> str:
    value = param.default
    if param.kind is str:
        return f"`{value!r}`" if value == "" else f"`{value}`"
    if param.kind is float:
        return f"{value:g}"
    return str(value)


def parameters_markdown() -> str:
    """The text of ``docs/parameters.md``.

    Returns
    -------
    str
        :data:`DOCS_INTRO` and one table row per :data:`SCHEMA` entry.
    """
    rows = ["| name | type | default | unit | allowed | description |", "| --- | --- | --- | --- | --- | --- |"]
    for name, param in SCHEMA.items():
        cells = (f"`{name}`", _type_name(param), _default_text(param), param.unit or "–", param.allowed(),
                 param.description)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "# Plant parameters\n\n" + DOCS_INTRO + "\n" + "\n".join(rows) + "\n"
