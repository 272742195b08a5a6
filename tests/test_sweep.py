"""Sweeps: grids, the table, failures as rows, dead workers, resume, and local vs Dask."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from vffasa.errors import UnknownNameError
from vffasa.experiment import RunSpec
from vffasa.sweep import (
    TIMING_COLUMNS,
    BackendError,
    LocalBackend,
    SweepError,
    execute_task,
    flatten_metrics,
    grid,
    make_backend,
    parse_ints,
    parse_param,
    read_rows,
    run_id,
    run_sweep,
    specs_from_file,
    summarize,
)

HAS_DASK = True
try:
    import distributed  # noqa: F401
except ImportError:
    HAS_DASK = False

needs_dask = pytest.mark.skipif(
    not HAS_DASK, reason='dask not installed: pip install "vffasa[dask]"'
)

# 2 controllers x 2 pushes (100 N is survived, 3000 N is not) x 2 seeds at high noise, 1.2 s each;
# plus a run whose poles are unstable: a PoleError inside execute.
BASE = RunSpec(scenario="push", duration=1.2, noise="high")
BAD = RunSpec(scenario="push", duration=1.2, noise="high", controller_params={"poles": [1.0] * 16})


def small_specs() -> list[RunSpec]:
    specs = grid(
        BASE,
        controllers=["vf-fasa", "mf-pd"],
        push=[100.0, 3000.0],
        seeds=[0, 1],
        controller_model="diagonal",
    )
    return [*specs, BAD]


def comparable(rows: list[dict]) -> list[dict]:
    return [
        {k: v for k, v in r.items() if k not in TIMING_COLUMNS and not k.startswith("step_time.")}
        for r in rows
    ]


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def comparable_csv(path: Path) -> list[dict]:
    return comparable(read_csv(path))


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return run_sweep(small_specs(), out, workers=2, progress=False)


@pytest.fixture(scope="module")
def dask_backend():
    if not HAS_DASK:
        pytest.skip('dask not installed: pip install "vffasa[dask]"')
    backend = make_backend("dask", workers=2)
    yield backend
    backend.close()


# --- grids and parsing -------------------------------------------------------------------------


def test_grid_is_the_product_in_order_and_validated():
    specs = grid(
        RunSpec(),
        controllers=["vf-fasa", "mf-pd"],
        noise=["low", "high"],
        push=[50, 150],
        seeds=[3, 4, 5],
        controller_model="diagonal",
        **{"allocator.f_max": [250.0]},
    )
    assert len(specs) == 2 * 2 * 2 * 3
    assert [s.seed for s in specs[:4]] == [3, 4, 5, 3]  # the seed varies fastest
    assert specs[0].push_force == (0.0, 50.0, 0.0) and specs[3].push_force == (0.0, 150.0, 0.0)
    assert specs[0].controller_params == {"diagonal_inertia": True}
    assert specs[-1].controller == "mf-pd" and specs[-1].controller_params == {}
    assert all(s.allocator_params == {"f_max": 250.0} for s in specs)
    # duplicates collapse
    assert len(grid(RunSpec(), seeds=[1, 1, 2])) == 2
    with pytest.raises(UnknownNameError, match="controller"):
        grid(RunSpec(), controllers=["vf-fasa", "lqr"])
    with pytest.raises(UnknownNameError, match="noise"):
        grid(RunSpec(), noise=["medium"])
    with pytest.raises(SweepError, match="unknown sweep field"):
        grid(RunSpec(), friction=[0.3])
    with pytest.raises(SweepError, match="no values"):
        grid(RunSpec(), seeds=[])
    with pytest.raises(SweepError, match="positive"):
        grid(RunSpec(), mu=[-0.5])
    with pytest.raises(SweepError, match="has no parameter 'kp'"):
        grid(RunSpec(), **{"controller.kp": [1.0]})
    with pytest.raises(SweepError, match="integer"):
        grid(RunSpec(), seeds=[1.5])


def test_parsers():
    assert parse_ints("0-3,7, 9-10") == [0, 1, 2, 3, 7, 9, 10]
    assert parse_ints("-2--1") == [-2, -1]
    assert parse_param("mu=0.3,0.5") == ("mu", [0.3, 0.5])
    assert parse_param("velocity=true,filtered") == ("velocity", [True, "filtered"])
    for bad in ("", "a-b", "5-2", "1,,x"):
        with pytest.raises(SweepError):
            parse_ints(bad)
    with pytest.raises(SweepError):
        parse_param("mu")


def test_run_id_is_stable_across_processes():
    spec = RunSpec(controller="mf-pd", seed=7, push_force=(0.0, 80.0, 0.0))
    code = (
        "from vffasa.experiment import RunSpec; from vffasa.sweep import run_id; "
        "print(run_id(RunSpec(controller='mf-pd', seed=7, push_force=(0.0, 80.0, 0.0))))"
    )
    other = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert other == run_id(spec)
    assert run_id(spec) != run_id(RunSpec(controller="mf-pd", seed=8))
    assert len(run_id(spec)) == 16


def test_flatten_metrics():
    flat = flatten_metrics({"status": "ok", "push": {"peak": 1}, "tracking": {"rmse": {"a": 2.5}}})
    assert flat == {"status": "ok", "push.peak": 1, "tracking.rmse.a": 2.5}


def test_importing_sweep_does_not_import_dask():
    code = (
        "import sys, vffasa.sweep; "
        "print(any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_dask_backend_without_dask_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(BackendError, match=r'pip install "vffasa\[dask\]"'):
        make_backend("dask")


@needs_dask
@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1", "nonsense-scheme://x:1", "tcp://127.0.0.1:1"]
)
def test_bad_scheduler_address(address):
    from vffasa.sweep import DaskBackend

    t0 = time.perf_counter()
    with pytest.raises(BackendError, match="scheduler"):
        DaskBackend(address, timeout=2.0)
    assert time.perf_counter() - t0 < 15


def test_bad_backend_arguments():
    with pytest.raises(UnknownNameError):
        make_backend("slurm")
    with pytest.raises(BackendError, match="dask"):
        make_backend("local", scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(BackendError):
        LocalBackend(0)


# --- failures as rows ------------------------------------------------------------------------


def test_exception_inside_a_run_is_a_failed_row():
    row = execute_task(BAD)
    assert row["status"] == "failed"
    assert row["message"].startswith("PoleError") and "unstable" not in row.get("status", "")
    assert row["wall_time_s"] >= 0.0 and ":" in row["worker"]


def test_local_sweep_table(local_sweep):
    rows = local_sweep.rows
    specs = small_specs()
    assert [r["run_id"] for r in rows] == [run_id(s) for s in specs]
    assert [r["index"] for r in rows] == list(range(len(specs)))
    by = {(r["controller"], r["push_n"], r["seed"], r["controller_params"]): r for r in rows}
    # a 100 N push on the standing robot is survived, a 3000 N one is not: falls are rows
    for ctrl in ("vf-fasa", "mf-pd"):
        for seed in (0, 1):
            params = '{"diagonal_inertia":true}' if ctrl == "vf-fasa" else "{}"
            assert by[(ctrl, 100.0, seed, params)]["status"] == "ok"
            fell = by[(ctrl, 3000.0, seed, params)]
            assert fell["status"] == "fell" and "tilted" in fell["message"]
    bad = rows[-1]
    assert bad["status"] == "failed" and "PoleError" in bad["message"]
    assert all(r["attempts"] == 1 for r in rows)
    # seeds give different runs at high noise; the metrics are real numbers
    ok = [r for r in rows if r["status"] == "ok"]
    assert len({r["standing.final_pz_mm"] for r in ok}) == len(ok)
    vf = [r for r in ok if r["controller"] == "vf-fasa"]
    assert all(abs(r["standing.final_pz_mm"] - 200.0) < 5.0 for r in vf)
    # the CSV holds the same rows in grid order
    table = read_csv(local_sweep.out / "runs.csv")
    assert [r["run_id"] for r in table] == [r["run_id"] for r in rows]
    for got, want in zip(table, rows, strict=True):
        v = want.get("standing.final_pz_mm")
        cell = got["standing.final_pz_mm"]
        assert cell == "" if v is None else float(cell) == v
    assert read_rows(local_sweep.out) == rows
    # summary: success rate per controller and per push magnitude
    s = json.loads((local_sweep.out / "summary.json").read_text())
    assert s["controllers"]["vf-fasa"]["runs"] == 5
    assert s["controllers"]["vf-fasa"]["success_rate"] == pytest.approx(2 / 5)
    assert s["controllers"]["mf-pd"]["success_rate"] == pytest.approx(0.5)
    assert s["by_parameter"]["push_n"]["mf-pd"] == {"100.0": 1.0, "3000.0": 0.0}
    dist = s["controllers"]["vf-fasa"]["metrics"]["standing.final_pz_mm"]
    assert dist["n"] == 2 and dist["min"] <= dist["median"] <= dist["max"]
    md = (local_sweep.out / "summary.md").read_text()
    assert "| vf-fasa | 5 | 40.0 % |" in md
    png = (local_sweep.out / "boxplots.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000
    if (local_sweep.out / "runs.parquet").exists():
        import pyarrow.parquet as pq

        t = pq.read_table(local_sweep.out / "runs.parquet")
        assert t.num_rows == len(rows)
        assert t.column("run_id").to_pylist() == [r["run_id"] for r in rows]


def test_summary_counts_statuses():
    rows = [
        {"controller": "a", "status": "ok", "m.x": 1.0, "noise": "low"},
        {"controller": "a", "status": "fell", "m.x": 9.0, "noise": "high"},
        {"controller": "b", "status": "ok", "m.x": None, "noise": "low"},
    ]
    s = summarize(rows)
    assert s["controllers"]["a"]["success_rate"] == 0.5
    assert s["controllers"]["a"]["metrics"]["m.x"]["mean"] == 1.0  # the fall is left out
    assert s["controllers"]["b"]["metrics"]["m.x"] == {"n": 0, "undefined": 1}
    assert s["by_parameter"]["noise"]["a"] == {"high": 0.0, "low": 1.0}


def test_existing_output_needs_resume_or_force(local_sweep):
    with pytest.raises(SweepError, match="resume"):
        run_sweep(small_specs(), local_sweep.out, progress=False)


def test_resume_of_a_complete_sweep_runs_nothing(local_sweep, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(local_sweep.out, out)
    again = run_sweep(small_specs(), out, resume=True, progress=False, plots=False)
    assert again.executed == 0 and again.skipped == len(small_specs())
    assert again.rows == local_sweep.rows


# --- interrupted and resumed -----------------------------------------------------------------

SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from test_sweep import small_specs
from vffasa.sweep import run_sweep
run_sweep(small_specs(), {out!r}, workers=1, progress=False)
"""


def test_killed_sweep_resumes_to_the_same_table(local_sweep, tmp_path):
    out = tmp_path / "killed"
    script = SCRIPT.format(tests=str(Path(__file__).parent), out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    journal = out / "rows.jsonl"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            if journal.exists() and len(journal.read_text().splitlines()) >= 3:
                break
            if proc.poll() is not None:
                pytest.fail("the sweep finished before it could be killed")
            time.sleep(0.05)
        else:
            pytest.fail("no rows within 60 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker process
        proc.wait()
    kept = read_rows(out)
    assert 3 <= len(kept) < len(small_specs())
    # the CSV of the killed sweep is a readable table of what it finished
    assert {r["run_id"] for r in read_csv(out / "runs.csv")} <= {r["run_id"] for r in kept}
    resumed = run_sweep(small_specs(), out, resume=True, workers=2, progress=False, plots=False)
    assert resumed.skipped == len(kept) and resumed.executed == len(small_specs()) - len(kept)
    assert comparable(resumed.rows) == comparable(local_sweep.rows)
    assert comparable_csv(out / "runs.csv") == comparable_csv(local_sweep.out / "runs.csv")


# --- workers that die ------------------------------------------------------------------------


class Killer:
    """A runner whose process dies on ``die_seed`` always, and on ``flaky_seed`` the first time.

    The other runs take 0.1 s, so the flaky run starts long after the killer's death.
    """

    def __init__(self, marker: str, die_seed: int = 1, flaky_seed: int = 4) -> None:
        self.marker = marker
        self.die_seed = die_seed
        self.flaky_seed = flaky_seed

    def __call__(self, spec: RunSpec) -> dict:
        if spec.seed == self.die_seed:
            os._exit(3)
        if spec.seed == self.flaky_seed and not os.path.exists(self.marker):
            Path(self.marker).write_text("died once")
            os._exit(3)
        time.sleep(0.1)
        return {"status": "ok", "seed_echo": spec.seed}


def check_deaths(result) -> None:
    by_seed = {r["seed"]: r for r in result.rows}
    assert by_seed[1]["status"] == "failed" and by_seed[1]["attempts"] == 2
    assert "died" in by_seed[1]["message"]
    assert by_seed[4]["status"] == "ok" and by_seed[4]["attempts"] == 2
    for seed in (0, 2, 3, 5):
        assert by_seed[seed]["status"] == "ok" and by_seed[seed]["seed_echo"] == seed


def test_dead_local_worker_is_retried_once_then_failed(tmp_path):
    specs = grid(RunSpec(), seeds=range(6))
    runner = Killer(str(tmp_path / "marker"))
    result = run_sweep(specs, tmp_path / "out", workers=2, runner=runner, progress=False)
    check_deaths(result)
    innocents = [r for r in result.rows if r["seed"] not in (1, 4)]
    assert sum(r["attempts"] for r in innocents) <= len(innocents) + 2  # at most the bystanders


@needs_dask
def test_dead_dask_worker_is_retried_once_then_failed(tmp_path):
    import cloudpickle

    # A cluster of its own: the killed worker must not leave the shared cluster recovering
    # (retrying) while the next test compares its rows with the local backend's.
    backend = make_backend("dask", workers=2)
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        specs = grid(RunSpec(), seeds=range(6))
        runner = Killer(str(tmp_path / "marker"))
        result = run_sweep(specs, tmp_path / "out", backend=backend, runner=runner, progress=False)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
        backend.close()
    check_deaths(result)


# --- local vs Dask ---------------------------------------------------------------------------


@needs_dask
def test_dask_gives_the_same_rows_as_local(local_sweep, tmp_path, dask_backend):
    result = run_sweep(small_specs(), tmp_path / "dask", backend=dask_backend, progress=False)
    assert result.backend == "dask" and result.workers == 2
    assert comparable(result.rows) == comparable(local_sweep.rows)
    assert comparable_csv(tmp_path / "dask" / "runs.csv") == comparable_csv(
        local_sweep.out / "runs.csv"
    )
    # the timing columns are there, and really differ between the two executions
    assert all(math.isfinite(r["wall_time_s"]) for r in result.rows)
    assert [r["worker"] for r in result.rows] != [r["worker"] for r in local_sweep.rows]


# --- command line ----------------------------------------------------------------------------


def test_cli_sweep(tmp_path, capsys):
    from vffasa.cli.sweep import main

    args = ["--out", str(tmp_path / "cli"), "--scenario", "standing", "--duration", "0.3"]
    args += ["--controllers", "vf-fasa,mf-pd", "--seeds", "0-1", "--param", "mu=0.4,0.6"]
    assert main([*args, "--workers", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "8 rows (8 run, 0 resumed)" in out and "success rate by mu" in out
    specs = specs_from_file(tmp_path / "cli" / "sweep.json")
    assert len(specs) == 8 and {s.mu for s in specs} == {0.4, 0.6}
    assert main([*args, "--resume", "--no-progress"]) == 0
    assert "8 rows (0 run, 8 resumed)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controllers", "lqr"], "unknown controller 'lqr'"),
        (["--seeds", "3-1"], "bad integer list"),
        (["--push", "x"], "bad number list"),
        (["--param", "gravity=1"], "unknown sweep field 'gravity'"),
        (["--backend", "dask", "--scheduler", "tcp://127.0.0.1"], "scheduler"),
    ],
)
def test_cli_bad_input_is_one_line_and_status_2(tmp_path, capsys, args, message):
    from vffasa.cli.sweep import main

    if "dask" in args and not HAS_DASK:
        pytest.skip('dask not installed: pip install "vffasa[dask]"')
    assert main(["--out", str(tmp_path / "x"), "--duration", "0.2", *args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vffasa: error:") and message in err and err.count("\n") == 1


def test_cli_dry_run_lists_the_grid(tmp_path, capsys):
    from vffasa.cli.sweep import main

    args = ["--out", str(tmp_path), "--controllers", "vf-fasa,mf-pd,dc-pd,vf-mpc"]
    args += ["--noise", "low,high", "--seeds", "0-24", "--push", "50,100,150", "--dry-run"]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 600
    assert not (tmp_path / "rows.jsonl").exists()


def test_specs_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"controller": "vf-fasa", "gravity": 1}]))
    with pytest.raises(SweepError, match="unknown fields"):
        specs_from_file(bad)
    with pytest.raises(SweepError, match="cannot read"):
        specs_from_file(tmp_path / "missing.json")
    (tmp_path / "runs.json").write_text(textwrap.dedent('[{"controller": "mf-pd", "seed": 3}]'))
    assert specs_from_file(tmp_path / "runs.json") == [RunSpec(controller="mf-pd", seed=3)]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("false", False),
        ("False", False),
        ("no", False),
        ("0", False),
        ("true", True),
        ("YES", True),
        ("1", True),
    ],
)
def test_cli_boolean_axis_is_a_boolean(tmp_path, capsys, text, expected):
    """``--param ideal_contacts=false`` is False (it was the truthy string "false")."""
    from vffasa.cli.sweep import main

    args = ["--out", str(tmp_path), "--controllers", "vf-fasa", "--seeds", "0"]
    assert main([*args, "--param", f"ideal_contacts={text}", "--dry-run"]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    spec = json.loads(line.split(" ", 2)[2])
    assert spec["ideal_contacts"] is expected


def test_cli_boolean_axis_runs_both_plants_and_refuses_other_words(tmp_path, capsys):
    from vffasa.cli.sweep import main

    out = tmp_path / "s"
    args = ["--out", str(out), "--controllers", "vf-fasa", "--seeds", "0", "--duration", "0.2"]
    args += ["--param", "ideal_contacts=false,true", "--no-progress", "--no-plots"]
    assert main(args) == 0
    rows = {r["ideal_contacts"]: r for r in read_rows(out)}
    assert set(rows) == {False, True}  # two runs, one on each plant, not one truthy string twice
    capsys.readouterr()
    bad = ["--out", str(tmp_path / "b"), "--param", "ideal_contacts=maybe", "--no-progress"]
    assert main(bad) == 2
    err = capsys.readouterr().err
    assert err.startswith("vffasa: error:") and err.count("\n") == 1
    assert "ideal_contacts" in err and "true, false, yes, no, 1, 0" in err and "'maybe'" in err
    assert not (tmp_path / "b").exists()
