"""Comparing floating-point results across CPUs: the container exactly, the decoded values to round-off.

Floating-point results depend on the CPU's BLAS kernels (OpenBLAS picks one per CPU: Haswell, SkylakeX,
Sandybridge, ...) and on vector width, so the same inputs give the same bytes only on the same machine.
Across machines (a shipped file against a regeneration, or a child process under another
``OPENBLAS_CORETYPE``) the tests compare:

* the structure exactly: topics, schemas, message encodings, channel (QoS) metadata, counts, log and
  publish times, sequence numbers, header stamps, frame ids and every other non-float field;
* every float series to ``ROUNDOFF`` relative to that series' largest magnitude, |a − b| ≤ ROUNDOFF·max|b|
  (a relative error per sample would be meaningless where a signal crosses zero).

``ROUNDOFF`` = 1e-10.  Measured on an AMD EPYC (OpenBLAS Haswell kernels): the shipped bags against their
regeneration 2.6e-14 (the worst series, the disturbance torque); the default kernel against Sandybridge,
Nehalem and Katmai (``OPENBLAS_CORETYPE=Prescott``) at most 5.4e-14 on the planar bag and 1.1e-13 on a
60 s two-wing 3-axis run.  The bound leaves a factor of about 1000 for other CPUs and vector widths; a
wrong physics parameter moves the series by far more (an absorptivity off by 1e-6 moves them by ~1e-6).
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from types import SimpleNamespace

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

ROUNDOFF = 1e-10
"""Largest round-off gap allowed between two CPUs, relative to each float series' largest magnitude."""


def openblas_cores() -> list[str]:
    """The kernel (core) name each OpenBLAS library bundled with numpy and SciPy uses in this process."""
    import numpy
    import scipy

    names = []
    for package, pattern, function in ((numpy, "numpy.libs/libscipy_openblas64_*.so", "scipy_openblas_get_corename64_"),
                                       (scipy, "scipy.libs/libscipy_openblas-*.so", "scipy_openblas_get_corename")):
        (path,) = glob.glob(os.path.join(os.path.dirname(package.__file__), os.pardir, pattern))
        get = getattr(ctypes.CDLL(path), function)
        get.restype = ctypes.c_char_p
        names.append(get().decode())
    return names


def _leaves(value, prefix: str, out: dict) -> None:
    if isinstance(value, SimpleNamespace):
        for key in type(value).__slots__:  # mcap_ros2's message classes keep their fields in slots
            _leaves(getattr(value, key), f"{prefix}.{key}" if prefix else key, out)
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            _leaves(item, f"{prefix}[{i}]", out)
    else:
        out[prefix] = value


def decoded(path) -> tuple[list[tuple], dict[tuple[str, str], list]]:
    """(structure, values) of an MCAP file.

    ``structure``: one tuple per message (topic, schema name/encoding/text, message encoding, channel
    metadata, log time, publish time, sequence, and every non-float field: stamps, frame ids, ...).
    ``values``: (topic, field) → the list of that float field's values, message by message.
    """
    structure, values = [], {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            leaves = {}
            _leaves(msg, "", leaves)
            exact = tuple((k, v) for k, v in leaves.items() if not isinstance(v, float))
            structure.append((channel.topic, schema.name, schema.encoding, schema.data, channel.message_encoding,
                              tuple(sorted(channel.metadata.items())), message.log_time, message.publish_time,
                              message.sequence, exact))
            for k, v in leaves.items():
                if isinstance(v, float):
                    values.setdefault((channel.topic, k), []).append(v)
    return structure, values


def series_gap(a, b, floor: float = 0.0) -> float:
    """max|a − b| / max(max|b|, floor) of two float series (0 when equal; inf when NaN appears in one only)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
        return math.inf
    a, b = np.nan_to_num(a), np.nan_to_num(b)
    scale = max(np.abs(b).max(initial=0.0), floor)
    diff = np.abs(a - b).max(initial=0.0)
    return 0.0 if diff == 0.0 else (diff / scale if scale > 0 else math.inf)


def worst_gap(values_a: dict, values_b: dict, floors: dict[str, float] | None = None) -> tuple[float, object]:
    """The largest :func:`series_gap` over the series of two ``decoded`` value maps, and its (topic, field).

    ``floors``: topic → the smallest scale its series are measured against.  A quantity that is zero in
    exact arithmetic (H with no external torque in the planar bags) is round-off only, and is measured
    against its physical scale (e.g. I_hub·max|ω|), not against its own size.
    """
    assert values_a.keys() == values_b.keys()
    floors = floors or {}
    gaps = {k: series_gap(values_a[k], values_b[k], floors.get(k[0], 0.0)) for k in values_b}
    key = max(gaps, key=gaps.get)
    return gaps[key], key
