"""The sweep's table: ``runs.csv`` and ``rows.jsonl`` as rows finish, then ``runs.parquet``."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from vffasa.sim.log import atomic_write
from vffasa.sweep.rows import Row, jsonable, order_columns

__all__ = ["Table", "cell", "read_rows", "write_parquet"]


def cell(value: Any) -> str:
    """A value as CSV text: None empty, floats round-tripping, booleans lower case."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _csv_bytes(columns: Sequence[str], rows: Iterable[Row]) -> bytes:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([cell(row.get(c)) for c in columns])
    return buf.getvalue().encode()


class Table:
    """``runs.csv`` (append per row, header extended by an atomic rewrite) and ``rows.jsonl``."""

    def __init__(self, out: Path, rows: Mapping[int, Row]) -> None:
        self.csv_path = out / "runs.csv"
        self.jsonl_path = out / "rows.jsonl"
        self.rows: dict[int, Row] = dict(rows)
        self.columns = order_columns(k for r in self.rows.values() for k in r)
        atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))
        self._csv = open(self.csv_path, "a", newline="")  # noqa: SIM115 - closed in close()
        self._jsonl = open(self.jsonl_path, "a")  # noqa: SIM115

    def _ordered(self) -> list[Row]:
        return [self.rows[i] for i in sorted(self.rows)]

    def add(self, row: Row) -> None:
        """Record one finished row (fsynced in the row log, appended to the CSV)."""
        self.rows[int(row["index"])] = row
        self._jsonl.write(json.dumps(row, default=jsonable, allow_nan=True) + "\n")
        self._jsonl.flush()
        os.fsync(self._jsonl.fileno())
        if set(row) - set(self.columns):
            self.columns = order_columns([*self.columns, *row])
            self._csv.close()
            atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))
            self._csv = open(self.csv_path, "a", newline="")  # noqa: SIM115
        else:
            csv.writer(self._csv, lineterminator="\n").writerow(
                [cell(row.get(c)) for c in self.columns]
            )
            self._csv.flush()

    def close(self) -> None:
        """Close the files and rewrite the CSV in grid order."""
        self._csv.close()
        self._jsonl.close()
        atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))


def read_rows(path: str | Path) -> list[Row]:
    """The rows of a sweep, from its ``rows.jsonl`` (or the directory holding it).

    A line cut short by an interruption is skipped; a run recorded twice keeps its last row.
    Rows are returned in grid order.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "rows.jsonl"
    rows: dict[str, Row] = {}
    if not path.exists():
        return []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "run_id" in row:
            rows[row["run_id"]] = row
    return sorted(rows.values(), key=lambda r: int(r.get("index", 0)))


def write_parquet(path: Path, columns: Sequence[str], rows: Sequence[Row]) -> bool:
    """Write the table as Parquet (atomically); False when pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    data = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else cell(v) for v in values]
        data[c] = values
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(data), buf)
    atomic_write(path, buf.getvalue().to_pybytes())
    return True


# ---------------------------------------------------------------------------------------------
# Summary and plots
# ---------------------------------------------------------------------------------------------
