"""A 3-axis batch run (:func:`thermal_attitude.model.spacecraft.simulate`) recorded as the node's telemetry.

The topics and the message mapping are the 3-axis node's own
(:mod:`thermal_attitude.topics.spacecraft`); the file layout is that of
:func:`~thermal_attitude.io.mcap_writer.log_simulation` (rosbag2-compatible MCAP).
"""

from __future__ import annotations

import numpy as np

from ..topics import spacecraft as SM
from .mcap_writer import DEFAULT_CHUNK_SIZE, DEFAULT_CHUNK_SPAN, select_topics, write_run
from .telemetry import encoded_rows, sample_row


def telemetry_fields(names, booms=()) -> dict[str, dict[str, str]]:
    """Per telemetry topic, message field → batch column: the fields of
    :func:`thermal_attitude.topics.spacecraft.to_messages` that vary from sample to sample.

    ``booms``: the appendages with two bending directions (``.dT_1``, ``.dT_2``); the others have ``.dT``.
    """
    fields = {
        "attitude": {f"quaternion.{a}": f"q{a}" for a in "wxyz"},
        "imu": {**{f"orientation.{a}": f"q{a}" for a in "wxyz"}, **{f"angular_velocity.{a}": f"w{a}" for a in "xyz"}},
        "disturbance_torque": {f"wrench.torque.{a}": f"T{a}" for a in "xyz"},
        "angular_momentum": {f"vector.{a}": f"H{a}" for a in "xyz"},
        "sun_flux_applied": {"vector.x": "S", "vector.y": "t_S"},
        "sun_vector_applied": {f"vector.{a}": f"sun_{a}" for a in "xyz"},
        "control_torque_applied": {f"wrench.torque.{a}": f"u{a}" for a in "xyz"},
        "angular_acceleration": {f"vector.{a}": f"dw{a}" for a in "xyz"},
    }
    for name in names:
        fields[f"tip_deflection/{name}"] = {f"vector.{a}": f"{name}.tip_{a}" for a in "xyz"}
        dT = {"vector.x": f"{name}.dT_1", "vector.y": f"{name}.dT_2"} if name in booms else {"vector.x": f"{name}.dT"}
        fields[f"delta_T/{name}"] = {**dT, "vector.z": f"{name}.S"}
        fields[f"angular_momentum/{name}"] = {f"vector.{a}": f"{name}.h{a}" for a in "xyz"}
        fields[f"thermal_moment/{name}"] = ({"vector.x": f"{name}.M_T_1", "vector.y": f"{name}.M_T_2"} if name in booms
                                            else {"vector.x": f"{name}.M_T"})
    return fields


def spacecraft_columns(out: dict[str, np.ndarray], names) -> dict[str, dict[str, np.ndarray]]:
    """Per telemetry topic, the varying message fields and their values (:func:`telemetry_fields` of ``out``).

    This is ``topics.spacecraft.to_messages`` for whole arrays (checked against it on sample rows by
    :func:`~thermal_attitude.io.telemetry.encoded_rows`).
    """
    booms = {n for n in names if f"{n}.dT_1" in out}
    return {topic: {f: out[c] for f, c in fields.items()} for topic, fields in telemetry_fields(names, booms).items()}


def sun_in_body(params: dict, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``sun_x``, ``sun_y``, ``sun_z``: the unit sun vector in B at every sample of a run with the config's sun.

    Fixed in B (``sun.frame`` body) it is ``sun.direction``; fixed in N it is C(q)ᵀ s_N, s_N from
    :func:`~thermal_attitude.model.spacecraft.config.sun_direction` (the orbit's sun in ``sun.mode: orbit``).
    """
    from ..model.spacecraft.config import sun_direction
    from ..model.spacecraft.incidence import dcm

    s = np.asarray(sun_direction(params), dtype=float)
    s = np.tile(s / np.linalg.norm(s), (len(out["t"]), 1))
    if params["sun.frame"] != "body":
        q = np.column_stack([np.asarray(out[c], dtype=float) for c in ("qw", "qx", "qy", "qz")])
        s = np.einsum("kji,kj->ki", dcm(q), s)
    return {f"sun_{a}": s[:, i] for i, a in enumerate("xyz")}


def log_spacecraft_simulation(out: dict, path, params: dict, topics=None, compression: str = "zstd", *,
                              chunk_size: int = DEFAULT_CHUNK_SIZE, chunk_span: float = DEFAULT_CHUNK_SPAN,
                              block: int = 4096) -> dict:
    """Write 3-axis samples as the node's telemetry; one message per topic per sample, stamped with its sim time.

    ``out`` holds the batch columns at the samples to record, the flux in use ``S`` (W/m²) and optionally
    ``t_S`` (default :func:`~thermal_attitude.io.telemetry.flux_since` of the samples) and ``sun_x|y|z``, the sun
    in B (default :func:`sun_in_body`, the config's sun); ω̇ and the thermal moments are
    :class:`~thermal_attitude.model.spacecraft.batch.DerivedColumns` of the columns.  ``topics`` selects
    names of ``topics.spacecraft.output_topics`` (default all).  Otherwise as
    :func:`~thermal_attitude.io.mcap_writer.log_simulation`; returns {"messages": n, "bytes": file size}.
    """
    appendages = list(params["appendages.names"])
    if "sun_x" not in out:
        out = {**out, **sun_in_body(params, out)}
    if "dwx" not in out:
        from ..model.spacecraft.batch import DerivedColumns
        from ..model.spacecraft.stepper import build_model

        arrays = {k: np.asarray(v, dtype=float) for k, v in out.items()}
        out = {**out, **DerivedColumns(build_model(params))(arrays)}
    names = select_topics(topics, list(SM.output_topics(appendages)))

    def rows_of(part, stamps, frame, reference):
        def messages_at(k):
            return SM.to_messages(sample_row(part, k), appendages, int(stamps[k]), frame, reference)
        return encoded_rows(messages_at, spacecraft_columns(part, appendages), stamps, names)

    return write_run(out, path, params, rows_of, compression, chunk_size=chunk_size, chunk_span=chunk_span,
                     block=block)
