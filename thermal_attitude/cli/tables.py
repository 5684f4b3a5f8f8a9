"""The one table writer of the command line: columns or rows to CSV or Parquet (by suffix), with pyarrow.

``simulate --out`` writes one column per output, ``sweep --out`` one row per point.  CSV has a header of
bare column names and the shortest text that reads back to the same double; Parquet keeps the types.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SUFFIXES = (".csv", ".parquet")


def table_path(out: str) -> Path:
    """The output path, checked before any work: .csv or .parquet, in an existing directory."""
    path = Path(out)
    if path.suffix not in SUFFIXES:
        raise ValueError(f"--out must end in .csv or .parquet, got {out!r}")
    if not path.parent.is_dir():
        raise ValueError(f"--out: directory {str(path.parent)!r} does not exist")
    return path


def write_table(data: dict[str, np.ndarray] | list[dict], out: str | Path) -> Path:
    """Write equal-length columns (a dict) or rows (a list of dicts) to ``out``; returns the path."""
    import pyarrow as pa

    path = table_path(str(out))
    if isinstance(data, dict):
        table = pa.table({k: np.asarray(v) for k, v in data.items()})
    else:
        table = pa.Table.from_pylist(data)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
        return path
    import pyarrow.csv as pacsv

    with open(path, "wb") as f:
        f.write((",".join(table.column_names) + "\n").encode())
        pacsv.write_csv(table, f, pacsv.WriteOptions(include_header=False))
    return path
