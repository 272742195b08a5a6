"""Hostile and careless command lines: each must end with one line on stderr and exit status 2.

The table :data:`CASES` is both a test (run in this process through :func:`vffasa.cli.main`, fast)
and a script that runs every case in a fresh interpreter and prints the table the reliability
issue asks for (case, exit status, wall time, first line of stderr, number of stderr lines)::

    PYTHONPATH=$PWD python tests/test_hostile_cli.py            # this tree
    PYTHONPATH=$PWD python tests/test_hostile_cli.py --root DIR # another checkout of vffasa

Bad input must be refused *before* work starts: the cases that would otherwise run for a long
time carry a small time budget, and none may leave a file or directory behind.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"


def _croc(tmp: Path, name: str, edit: Callable[[str], str]) -> str:
    """The crocodile URDF with one edit, written to ``tmp/name``; returns its path."""
    text = (URDF_DIR / "crocodile.urdf").read_text()
    new = edit(text)
    assert new != text, f"edit for {name} changed nothing"
    path = tmp / name
    path.write_text(new)
    return str(path)


def _link_mass(link: str, value: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        pattern = rf'(<link name="{link}">.*?<mass value=")[^"]*(")'
        return re.sub(pattern, rf"\g<1>{value}\g<2>", text, count=1, flags=re.S)

    return edit


def _link_ixx(link: str, value: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        pattern = rf'(<link name="{link}">.*?ixx=")[^"]*(")'
        return re.sub(pattern, rf"\g<1>{value}\g<2>", text, count=1, flags=re.S)

    return edit


def _joint_axis(joint: str, value: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        pattern = rf'(<joint name="{joint}".*?<axis xyz=")[^"]*(")'
        return re.sub(pattern, rf"\g<1>{value}\g<2>", text, count=1, flags=re.S)

    return edit


def _duplicate_link(text: str) -> str:
    return text.replace('<link name="rf_hip"/>', '<link name="rf_hip"/>\n  <link name="rf_hip"/>')


def _srdf(tmp: Path, value: str) -> str:
    path = tmp / "bad.srdf"
    path.write_text(
        '<?xml version="1.0"?>\n<robot name="crocodile">\n'
        '  <group_state name="standing" group="all_legs">\n'
        f'    <joint name="q_f1" value="{value}"/>\n'
        "  </group_state>\n</robot>\n"
    )
    return str(path)


def _busy_port() -> tuple[socket.socket, int]:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    return s, int(s.getsockname()[1])


@dataclass
class Case:
    """One hostile invocation.

    Attributes:
        name: What is hostile about it.
        argv: Arguments after ``vffasa``; ``{tmp}`` is the case's scratch directory, ``{urdf}``
            the URDF made by ``urdf`` and ``{srdf}`` the SRDF made by ``srdf``, ``{port}`` a
            port another socket holds.
        expect: A regular expression the one stderr line must match.
        urdf: Builds the URDF file from the scratch directory.
        srdf: The value of the SRDF's only joint.
        budget_s: Wall time allowed in this process (the refusal must come before any work).
        slow: Run only with ``-m slow``.
    """

    name: str
    argv: list[str]
    expect: str
    urdf: Callable[[Path], str] | None = None
    srdf: str | None = None
    budget_s: float = 5.0
    slow: bool = False
    notes: list[str] = field(default_factory=list)


def _u(name: str, edit: Callable[[str], str]) -> Callable[[Path], str]:
    return lambda tmp: _croc(tmp, name, edit)


CROC_FEET = "rf=rf_foot,lf=lf_foot,rh=rh_foot,lh=lh_foot"

CASES: list[Case] = [
    # robot files (item 4)
    Case(
        "NaN mass",
        ["info", "{urdf}"],
        r"link 'b_f1'.*mass",
        _u("nan.urdf", _link_mass("b_f1", "nan")),
    ),
    Case(
        "inf mass",
        ["info", "{urdf}"],
        r"link 'b_f1'.*mass",
        _u("inf.urdf", _link_mass("b_f1", "inf")),
    ),
    Case(
        "negative mass",
        ["info", "{urdf}"],
        r"link 'b_f1'.*mass",
        _u("neg.urdf", _link_mass("b_f1", "-5.2")),
    ),
    Case(
        "NaN inertia",
        ["info", "{urdf}"],
        r"link 'b_f1'.*inertia",
        _u("nani.urdf", _link_ixx("b_f1", "nan")),
    ),
    Case(
        "inertia not positive definite",
        ["info", "{urdf}"],
        r"link 'b_f1'.*positive definite",
        _u("npd.urdf", _link_ixx("b_f1", "-1")),
    ),
    Case(
        "zero joint axis",
        ["info", "{urdf}"],
        r"joint 'q_f1'.*axis",
        _u("axis.urdf", _joint_axis("q_f1", "0 0 0")),
    ),
    Case(
        "NaN joint axis",
        ["info", "{urdf}"],
        r"joint 'q_f1'.*axis",
        _u("axisnan.urdf", _joint_axis("q_f1", "nan 0 1")),
    ),
    Case("duplicate link name", ["info", "{urdf}"], r"rf_hip", _u("dup.urdf", _duplicate_link)),
    Case(
        "two feet with one name",
        ["info", "--robot", str(URDF_DIR / "crocodile.urdf"), "--feet", "rf=rf_foot,rf=lf_foot"],
        r"foot name 'rf'",
    ),
    Case("not XML", ["info", "{urdf}"], r"cannot|URDF", lambda tmp: _write(tmp / "x.urdf", "{")),
    Case(
        "SRDF value that does not parse",
        ["info", "--robot", str(URDF_DIR / "crocodile.urdf"), "--srdf", "{srdf}"],
        r"q_f1.*abc",
        srdf="abc",
    ),
    Case(
        "SRDF value NaN",
        ["info", "--robot", str(URDF_DIR / "crocodile.urdf"), "--srdf", "{srdf}"],
        r"q_f1.*nan",
        srdf="nan",
    ),
    # numbers (item 5)
    Case("negative seed", ["simulate", "--seed", "-1"], r"--seed"),
    Case("seed beyond 2**32", ["simulate", "--seed", str(2**40)], r"--seed"),
    Case("NaN duration", ["simulate", "--duration", "nan"], r"--duration"),
    Case("zero duration", ["simulate", "--duration", "0"], r"--duration"),
    Case("duration too long for memory", ["simulate", "--duration", "1e9"], r"duration"),
    Case("infinite push", ["simulate", "--push", "inf"], r"--push"),
    Case("NaN mu", ["simulate", "--mu", "nan"], r"--mu"),
    Case("negative mu", ["simulate", "--mu", "-0.5"], r"--mu"),
    Case("log under a file", ["simulate", "--out", "{tmp}/file.txt/run.npz"], r"not a directory"),
    Case("CSV under a file", ["simulate", "--csv", "{tmp}/file.txt/run.csv"], r"--csv"),
    Case("log onto a directory", ["simulate", "--out", "{tmp}"], r"is a directory"),
    Case("sweep with zero workers", ["sweep", "--out", "{tmp}/s", "--workers", "0"], r"--workers"),
    Case("sweep with negative seeds", ["sweep", "--out", "{tmp}/s", "--seeds", "-3"], r"seed"),
    Case("sweep with a NaN mu axis", ["sweep", "--out", "{tmp}/s", "--param", "mu=nan"], r"mu"),
    Case("sweep under a file", ["sweep", "--out", "{tmp}/file.txt/s"], r"not a directory"),
    Case(
        "sweep with NaN duration", ["sweep", "--out", "{tmp}/s", "--duration", "nan"], r"--duration"
    ),
    Case("sweep onto a file", ["sweep", "--out", "{tmp}/file.txt"], r"not a directory"),
    Case(
        "reproduce with zero workers",
        ["reproduce", "--out", "{tmp}/r", "--workers", "0", "--no-progress"],
        r"--workers",
    ),
    Case(
        "reproduce with a negative seed",
        ["reproduce", "--out", "{tmp}/r", "--seed", "-4", "--no-progress"],
        r"--seed",
    ),
    Case(
        "reproduce with a missing poles file",
        ["reproduce", "--out", "{tmp}/r", "--poles", "{tmp}/none.json", "--no-progress"],
        r"poles",
    ),
    Case("tune with zero budget", ["tune", "--out", "{tmp}/t", "--budget", "0"], r"--budget"),
    Case("tune with zero workers", ["tune", "--out", "{tmp}/t", "--workers", "0"], r"--workers"),
    Case("bench with a negative seed", ["bench", "--seed", "-1"], r"--seed"),
    Case("view a missing log", ["view", "{tmp}/none.npz"], r"none\.npz"),
    Case("view on port 70000", ["view", "{tmp}/none.npz", "--port", "70000"], r"--port"),
    Case("view on port 0", ["view", "{tmp}/none.npz", "--port", "0"], r"--port"),
    Case("view with zero fps", ["view", "{tmp}/none.npz", "--fps", "0"], r"--fps"),
    Case("plot a missing log", ["plot", "{tmp}/none.npz", "--out", "{tmp}/p"], r"none\.npz"),
]


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


def _prepare(case: Case, tmp: Path) -> list[str]:
    (tmp / "file.txt").write_text("not a directory\n")
    subs = {"tmp": str(tmp)}
    if case.urdf is not None:
        subs["urdf"] = case.urdf(tmp)
    if case.srdf is not None:
        subs["srdf"] = _srdf(tmp, case.srdf)
    return [a.format(**subs) for a in case.argv]


def _files(tmp: Path) -> set[str]:
    return {str(p.relative_to(tmp)) for p in tmp.rglob("*")}


@pytest.mark.parametrize(
    "case",
    [pytest.param(c, id=c.name, marks=[pytest.mark.slow] if c.slow else []) for c in CASES],
)
def test_hostile_invocation_is_one_line_exit_2(case: Case, tmp_path: Path) -> None:
    from vffasa.cli import main

    argv = _prepare(case, tmp_path)
    before = _files(tmp_path)
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = int(exc.code or 0)
    elapsed = time.perf_counter() - start
    lines = err.getvalue().splitlines()
    assert code == 2, f"exit {code}; stderr {lines}"
    assert len(lines) == 1, lines
    assert re.search(case.expect, lines[0]), lines[0]
    assert elapsed < case.budget_s, f"took {elapsed:.1f} s before refusing"
    assert _files(tmp_path) == before, "left files behind"


# ------------------------------------------------------------------------------------------------
# The script: every case in a fresh interpreter, as a Markdown table.
# ------------------------------------------------------------------------------------------------


def _limit_memory() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))  # a runaway case cannot take the box


def _run_subprocess(case: Case, root: Path, tmp: Path) -> tuple[int, float, str, int, bool]:
    argv = _prepare(case, tmp)
    before = _files(tmp)
    env = {**os.environ, "PYTHONPATH": str(root), "MPLBACKEND": "Agg"}
    start = time.perf_counter()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "vffasa.cli", *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
            cwd=tmp,
            preexec_fn=_limit_memory,
        )
        code, err = proc.returncode, proc.stderr
    except subprocess.TimeoutExpired:
        code, err = -9, "timeout after 120 s (killed)"
    elapsed = time.perf_counter() - start
    lines = [line for line in err.splitlines() if line.strip()]
    first = lines[0] if lines else "(nothing on stderr)"
    return code, elapsed, first, len(lines), _files(tmp) != before


def _script(argv: list[str]) -> int:
    import argparse
    import tempfile

    p = argparse.ArgumentParser(description="run the hostile CLI table in fresh interpreters")
    p.add_argument("--root", default=str(Path(__file__).resolve().parent.parent))
    p.add_argument("--only", default=None, help="regex on the case names")
    args = p.parse_args(argv)
    print("| case | exit | time [s] | stderr lines | left files | first stderr line |")
    print("|---|---|---|---|---|---|")
    bad = 0
    for case in CASES:
        if args.only and not re.search(args.only, case.name):
            continue
        tmp = Path(tempfile.mkdtemp(prefix="hostile-"))
        try:
            code, t, first, n, left = _run_subprocess(case, Path(args.root), tmp)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        first = first.replace("|", "\\|")[:160]
        ok = code == 2 and n == 1 and not left
        bad += not ok
        print(f"| {case.name} | {code} | {t:.1f} | {n} | {'yes' if left else 'no'} | {first} |")
    print(f"\n{bad} of the cases did not end with one line and exit 2 and nothing left behind")
    return 0


if __name__ == "__main__":
    sys.exit(_script(sys.argv[1:]))
