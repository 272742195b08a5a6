"""A sweep owns its directory: one sweep at a time, a row log that survives a torn tail, resume
only of the same grid, derived tables rebuilt from the log, files that honour the umask, and no
worker that outlives a killed sweep.

The runs here use a cheap runner (no simulation): what is tested is the bookkeeping.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

from vffasa.experiment import RunSpec
from vffasa.sweep import SweepError, grid, read_rows, run_sweep
from vffasa.sweep.lock import DirectoryLock

TESTS = str(Path(__file__).resolve().parent)


def echo_runner(spec: RunSpec) -> dict:
    """A run that finishes at once and reports its seed (module level: picklable)."""
    return {"status": "ok", "seed_echo": spec.seed, "metric": spec.seed * 0.5}


def sleepy_runner(spec: RunSpec) -> dict:
    time.sleep(60.0)
    return {"status": "ok"}


def specs(seeds: range) -> list[RunSpec]:
    return grid(RunSpec(duration=0.1), seeds=list(seeds))


def sweep(out: Path, seeds: range = range(4), **kw) -> object:
    kw.setdefault("workers", 1)
    return run_sweep(specs(seeds), out, runner=echo_runner, progress=False, plots=False, **kw)


def csv_seeds(path: Path) -> list[int]:
    with open(path, newline="") as fh:
        return [int(r["seed"]) for r in csv.DictReader(fh)]


# --- the lock ---------------------------------------------------------------------------------

HOLDER = """
import sys, time
sys.path.insert(0, {src!r})
from pathlib import Path
from vffasa.sweep.lock import DirectoryLock
lock = DirectoryLock(Path({out!r})).acquire()
print("locked", flush=True)
time.sleep(60)
"""


def test_second_sweep_on_a_held_directory_exits_2_naming_the_holder(tmp_path, capsys):
    from vffasa.cli import main

    out = tmp_path / "s"
    src = str(Path(__file__).resolve().parent.parent)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER.format(src=src, out=str(out))],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        code = main(["sweep", "--out", str(out), "--duration", "0.1", "--no-progress"])
        err = capsys.readouterr().err.splitlines()
        assert code == 2 and len(err) == 1, err
        assert f"pid {holder.pid}" in err[0] and "in use by another sweep" in err[0]
        assert not (out / "rows.jsonl").exists() and not (out / "sweep.json").exists()
    finally:
        holder.kill()
        holder.wait()
    # the kernel released the lock with its holder: the directory is usable at once
    result = sweep(out)
    assert [r["seed_echo"] for r in result.rows] == [0, 1, 2, 3]


def test_lock_is_exclusive_within_one_process_too(tmp_path):
    with DirectoryLock(tmp_path), pytest.raises(SweepError, match=f"pid {os.getpid()}"):
        sweep(tmp_path)
    sweep(tmp_path)  # released


# --- the row log and the derived tables -------------------------------------------------------


def test_torn_tail_of_the_row_log_is_cut_and_the_run_redone(tmp_path):
    out = tmp_path / "s"
    sweep(out)
    log = out / "rows.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    # a crash in the middle of writing the last record: half a line, no newline
    log.write_bytes(b"".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])
    result = sweep(out, resume=True)
    assert result.executed == 1 and result.skipped == 3
    text = log.read_text()
    assert text.endswith("\n")
    records = [json.loads(line) for line in text.splitlines()]  # every line is whole JSON
    assert sorted(r["seed_echo"] for r in records) == [0, 1, 2, 3]
    assert csv_seeds(out / "runs.csv") == [0, 1, 2, 3]


def test_resume_with_another_grid_is_refused_unless_asked(tmp_path):
    out = tmp_path / "s"
    sweep(out, seeds=range(4))
    with pytest.raises(SweepError, match=r"another grid.*4 runs, 2 of them in this grid of 2"):
        sweep(out, seeds=range(2), resume=True)
    assert csv_seeds(out / "runs.csv") == [0, 1, 2, 3]  # untouched
    result = sweep(out, seeds=range(2, 6), resume=True, allow_grid_change=True)
    assert result.executed == 2 and result.skipped == 2
    assert csv_seeds(out / "runs.csv") == [2, 3, 4, 5]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 4
    # the log keeps every record ever written; the tables show the grid
    assert sorted(r["seed_echo"] for r in read_rows(out)) == [0, 1, 2, 3, 4, 5]


def test_every_table_agrees_with_the_row_log(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "s"
    sweep(out, seeds=range(5))
    logged = {r["run_id"]: r for r in read_rows(out)}
    with open(out / "runs.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [r["run_id"] for r in table] == list(logged)
    assert [float(r["metric"]) for r in table] == [r["metric"] for r in logged.values()]
    parquet = pq.read_table(out / "runs.parquet").to_pylist()
    assert [r["run_id"] for r in parquet] == list(logged)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == len(logged) and summary["status"] == {"ok": 5}


def test_force_removes_every_file_of_the_previous_sweep(tmp_path):
    out = tmp_path / "s"
    run_sweep(specs(range(3)), out, runner=echo_runner, workers=1, progress=False)
    (out / "boxplots.png").write_bytes(b"stale")
    sweep(out, seeds=range(2), overwrite=True)
    assert csv_seeds(out / "runs.csv") == [0, 1]
    assert not (out / "boxplots.png").exists()
    assert len(json.loads((out / "sweep.json").read_text())["runs"]) == 2


# --- file modes ----------------------------------------------------------------------------------


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_outputs_honour_the_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        out = tmp_path / "s"
        sweep(out, seeds=range(2))
        for name in ("runs.csv", "rows.jsonl", "sweep.json", "summary.json", "summary.md"):
            assert (out / name).stat().st_mode & 0o777 == mode, name
    finally:
        os.umask(old)


def test_unwritable_output_is_refused_before_any_run(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(Exception, match="not a directory"):
        sweep(tmp_path / "file" / "s")


# --- orphans -----------------------------------------------------------------------------------

PARENT = """
import sys
sys.path.insert(0, {tests!r}); sys.path.insert(0, {src!r})
from test_sweep_ownership import sleepy_runner, specs
from vffasa.sweep import run_sweep
run_sweep(specs(range(4)), {out!r}, backend={backend!r}, workers=2, runner=sleepy_runner,
          progress=False, plots=False)
"""


def _children_once_started(parent: psutil.Process, n: int, timeout: float) -> list[psutil.Process]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kids = parent.children(recursive=True)
        workers = [k for k in kids if _is_python(k)]
        if len(workers) >= n:
            time.sleep(1.0)  # let them pick their tasks up
            return parent.children(recursive=True)
        time.sleep(0.1)
    raise AssertionError(f"fewer than {n} workers started in {timeout} s")


def _is_python(p: psutil.Process) -> bool:
    try:
        return "python" in p.name().lower()
    except psutil.Error:
        return False


def _kill_parent_and_wait_for_children(backend: str, tmp_path: Path, n: int) -> None:
    src = str(Path(TESTS).parent)
    script = PARENT.format(tests=TESTS, src=src, out=str(tmp_path / "s"), backend=backend)
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(script)],
        stderr=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
    )
    try:
        kids = _children_once_started(psutil.Process(proc.pid), n, timeout=60.0)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    _gone, alive = psutil.wait_procs(kids, timeout=10.0)
    for p in alive:
        p.kill()
    assert not alive, f"{len(alive)} children outlived their killed parent: {alive}"


def test_local_workers_exit_when_the_sweep_is_killed(tmp_path):
    _kill_parent_and_wait_for_children("local", tmp_path, 2)


@pytest.mark.slow  # distributed already ends its workers with their nanny; this keeps it so
def test_dask_workers_exit_when_the_sweep_is_killed(tmp_path):
    pytest.importorskip("distributed")
    _kill_parent_and_wait_for_children("dask", tmp_path, 2)
