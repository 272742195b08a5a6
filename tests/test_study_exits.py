"""A study in which every run failed exits non-zero (it is not a success)."""

from __future__ import annotations

import subprocess
import sys

import vffasa.reproduce as reproduce_module
from vffasa.cli import main


def test_tune_exits_1_when_every_candidate_falls(tmp_path):
    # A 5000-N push (24× the crocodile's weight) throws the robot over whatever the poles.
    out = tmp_path / "poles.json"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "vffasa.cli",
            "tune",
            "--out",
            str(out),
            "--scenario",
            "push",
            "--push",
            "5000",
            "--duration",
            "1.3",
            "--seeds",
            "0",
            "--heldout-seeds",
            "",
            "--budget",
            "18",
            "--workers",
            "1",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 1, res.stdout + res.stderr
    assert "every candidate's runs fell or failed" in res.stderr


def test_reproduce_exits_1_when_every_run_failed(tmp_path, monkeypatch, capsys):
    def failing_job(spec, log_path):
        return spec, {"status": "failed", "message": "forced failure"}

    monkeypatch.setattr(reproduce_module, "_run_job", failing_job)
    code = main(
        ["reproduce", "--quick", "--workers", "1", "--no-progress", "--out", str(tmp_path / "r")]
    )
    assert code == 1
    assert "runs failed" in capsys.readouterr().err
