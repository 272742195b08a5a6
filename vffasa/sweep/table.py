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

__all__ = ["Table", "cell", "grid_rows", "read_rows", "repair_torn_tail", "write_parquet"]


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
    """``rows.jsonl`` (the row log) and ``runs.csv`` (a view of it) while a sweep runs.

    The row log is the record: each row is appended as one line and fsynced before the sweep
    goes on. A line cut short by a crash (a torn tail) is cut off when the log is opened again,
    so the next record starts on a line of its own. ``runs.csv`` gets each row appended as it
    finishes (the header is extended by an atomic rewrite when a row brings a new column) and is
    rebuilt from the log by :meth:`close`.

    Args:
        out: The sweep's directory.
        rows: The rows already done, by grid index (from the log, on resume).
        index_of: Grid index of each run id: which logged rows belong to this sweep.
    """

    def __init__(self, out: Path, rows: Mapping[int, Row], index_of: Mapping[str, int]) -> None:
        self.csv_path = out / "runs.csv"
        self.jsonl_path = out / "rows.jsonl"
        self.index_of = dict(index_of)
        self.rows: dict[int, Row] = dict(rows)
        self.columns = order_columns(k for r in self.rows.values() for k in r)
        self.torn = repair_torn_tail(self.jsonl_path)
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

    def close(self) -> list[Row]:
        """Close the files; rebuild ``runs.csv`` from the row log, in grid order.

        Returns:
            The grid's rows as the log has them (the last record of each run), in grid order.
        """
        self._csv.close()
        self._jsonl.close()
        self.rows = grid_rows(read_rows(self.jsonl_path), self.index_of)
        self.columns = order_columns(k for r in self.rows.values() for k in r)
        atomic_write(self.csv_path, _csv_bytes(self.columns, self._ordered()))
        return self._ordered()


def grid_rows(logged: Sequence[Row], index_of: Mapping[str, int]) -> dict[int, Row]:
    """The logged rows of the runs in a grid, re-indexed by their grid position."""
    out: dict[int, Row] = {}
    for row in logged:
        i = index_of.get(str(row.get("run_id")))
        if i is not None:
            out[i] = {**row, "index": i}
    return out


def repair_torn_tail(path: Path) -> int:
    """Cut a last line that has no newline (a record torn by a crash) off a row log.

    Returns:
        The number of bytes cut (0 when the log ends cleanly or does not exist).
    """
    try:
        fh = open(path, "r+b")  # noqa: SIM115 - closed below
    except FileNotFoundError:
        return 0
    with fh:
        size = fh.seek(0, os.SEEK_END)
        if size == 0:
            return 0
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return 0
        block = 1 << 16
        pos = size
        while pos > 0:
            start = max(0, pos - block)
            fh.seek(start)
            chunk = fh.read(pos - start)
            nl = chunk.rfind(b"\n")
            if nl >= 0:
                keep = start + nl + 1
                break
            pos = start
        else:
            keep = 0
        fh.truncate(keep)
        fh.flush()
        os.fsync(fh.fileno())
        return size - keep


def read_rows(path: str | Path) -> list[Row]:
    """The rows of a sweep, from its ``rows.jsonl`` (or the directory holding it).

    A line that is not a complete record (torn by an interruption) is skipped; a run recorded
    twice keeps its last row. Rows are returned in grid order.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "rows.jsonl"
    rows: dict[str, Row] = {}
    if not path.exists():
        return []
    for line in path.read_text(errors="replace").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "run_id" in row:
            rows[str(row["run_id"])] = row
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
