"""The plant node's two engines: what each needs from ROS (schema, topics, message mapping) and how it is built.

A parameter file with an appendage list (``appendages.names``) selects the
3-axis engine (:mod:`thermal_attitude.model.spacecraft`); any other the
planar one (:mod:`thermal_attitude.model.planar.plant`, the paper's model).  The
node is written against :class:`Engine` only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from ..model import params as P
from ..runtime.planar import build_plant, check_carry, model_summary
from ..topics import planar as M

LOGGING_ONLY = frozenset(
    ["node.telemetry_reliability", "node.telemetry_depth", "log.mcap_path", "log.compression", "log.topics"]
    + [name for name in P.SCHEMA if name.startswith("rerun.")]
)
"""Parameters read at start-up only, by either engine."""


@dataclass(frozen=True)
class Engine:
    """One engine as the node uses it."""

    name: str
    schema: dict[str, P.Param]
    validate: Callable[..., dict]  # (changes, base=None) -> a complete validated set
    build: Callable[[dict], object]  # validated set -> the runtime's plant
    outputs: dict[str, type]  # telemetry topic -> message class
    inputs: dict[str, type]  # command topic -> message class
    setters: dict[str, str]  # command topic -> plant setter
    stamped: frozenset
    read_input: Callable  # (topic, msg, values) -> checked value
    to_messages: Callable  # (outputs, stamp_ns, values) -> {topic: message}
    summary: Callable  # plant -> one line for the log
    start_only: frozenset
    rebuild: frozenset  # names whose change rebuilds the model
    check_rebuild: Callable = lambda old, new: None  # (old values, new values): ValueError if the state cannot carry


def _planar_messages(out: dict, stamp_ns: int, values: dict) -> dict:
    return M.to_messages(out, stamp_ns, values["node.frame_id"], values["node.reference_frame_id"])


PLANAR = Engine(
    name="planar", schema=P.SCHEMA, validate=partial(P.validate, schema=P.SCHEMA), build=build_plant,
    outputs={name: M.TOPICS[name][0] for name in M.OUTPUT_TOPICS},
    inputs={name: M.TOPICS[name][0] for name in M.INPUT_TOPICS}, setters=M.INPUT_SETTERS,
    stamped=M.STAMPED_INPUTS, read_input=M.read_input, to_messages=_planar_messages, summary=model_summary,
    start_only=LOGGING_ONLY,
    rebuild=frozenset(n for n in P.SCHEMA if n.split(".")[0] in ("hub", "appendage", "thermal")) | {"sim.dt"},
    check_rebuild=check_carry,
)
"""The planar engine (the paper's model)."""


def spacecraft(names: list[str]) -> Engine:
    """The 3-axis engine for an appendage list."""
    from ..model.spacecraft import config
    from ..runtime.spacecraft import SpacecraftRuntimePlant
    from ..runtime.spacecraft import check_carry as check_carry_3axis
    from ..topics import spacecraft as SM

    schema = config.schema_for(names)

    def build(values: dict) -> SpacecraftRuntimePlant:
        from ..model.spacecraft.plant import SpacecraftPlant

        try:
            return SpacecraftRuntimePlant(SpacecraftPlant(values))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise ValueError(f"cannot build the model: {exc}") from None

    def summary(plant: SpacecraftRuntimePlant) -> str:
        m = plant.plant.model
        J = np.linalg.eigvalsh(m.J_sc)
        f = m.system_frequencies[:3]
        return (f"J_sc principal moments {', '.join(f'{j:.6g}' for j in J)} kg m^2; coupled (free) frequencies"
                f" {', '.join(f'{x:.6g}' for x in f)} Hz; appendages {', '.join(plant.names)}")

    def to_messages(out: dict, stamp_ns: int, values: dict) -> dict:
        return SM.to_messages(out, names, stamp_ns, values["node.frame_id"], values["node.reference_frame_id"])

    rebuilds = ("hub.", "appendages.", "sun.frame", "sun.direction", "sun.S0", "sim.dt")
    return Engine(
        name="3-axis", schema=schema, validate=config.validate, build=build, outputs=SM.output_topics(names),
        inputs=SM.INPUT_TYPES, setters=SM.INPUT_SETTERS, stamped=SM.STAMPED_INPUTS, read_input=SM.read_input,
        to_messages=to_messages, summary=summary, start_only=LOGGING_ONLY | {"appendages.names"},
        rebuild=frozenset(n for n in schema if n.startswith(rebuilds)), check_rebuild=check_carry_3axis,
    )


def select(overrides: dict) -> Engine:
    """The engine that the start-up parameters describe (ValueError for a bad appendage list)."""
    from ..model.spacecraft import config

    if not config.is_spacecraft(overrides):
        return PLANAR
    return spacecraft(config.validate(overrides)["appendages.names"])
