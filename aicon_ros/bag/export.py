"""`aicon-bag export`: one topic to CSV (or Parquet when pyarrow is installed), for pandas.

Each message becomes one row of scalars: nested fields joined with '.', sequence elements by
index (`measurements.0.bearing`, `mean.2`), plus `log_time_ns`. Rows of variable-length
messages get the union of columns; missing cells are empty. Pure Python, no rclpy.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path

import numpy as np

from .reader import iter_messages


def flatten(msg: object, prefix: str = '') -> dict[str, object]:
    """Decoded rosbags message -> {dotted.name: scalar}."""
    out: dict[str, object] = {}

    def walk(value: object, name: str) -> None:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            for f in dataclasses.fields(value):
                walk(getattr(value, f.name), f'{name}.{f.name}' if name else f.name)
        elif isinstance(value, np.ndarray):
            for i, v in enumerate(value.reshape(-1).tolist()):
                out[f'{name}.{i}'] = v
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                walk(v, f'{name}.{i}')
        elif isinstance(value, np.generic):
            out[name] = value.item()
        else:
            out[name] = value

    walk(msg, prefix)
    return out


def topic_rows(bag: str | os.PathLike[str], topic: str) -> tuple[list[str], list[dict]]:
    columns: dict[str, None] = {'log_time_ns': None}
    rows = []
    found = False
    for _, _, stamp, msg in iter_messages(bag, [topic]):
        found = True
        row = {'log_time_ns': stamp, **flatten(msg)}
        columns.update(dict.fromkeys(row))
        rows.append(row)
    if not found:
        raise KeyError(f'topic {topic} has no messages in {bag}')
    return list(columns), rows


def have_parquet() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def export_topic(
    bag: str | os.PathLike[str], topic: str, output: str | os.PathLike[str]
) -> Path:
    """Write `topic` of `bag` to `output` (.csv, or .parquet with pyarrow); returns the path."""
    output = Path(output)
    columns, rows = topic_rows(bag, topic)
    if output.suffix == '.parquet':
        if not have_parquet():
            raise RuntimeError('Parquet export needs pyarrow (not installed); use .csv')
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: [r.get(c) for r in rows] for c in columns})
        pq.write_table(table, output)
        return output
    with open(output, 'w', newline='', encoding='utf8') as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval='')
        writer.writeheader()
        writer.writerows(rows)
    return output
