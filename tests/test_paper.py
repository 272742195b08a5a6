"""vffasa.paper against the paper's own text (an independent source: the numbers as printed)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from vffasa import paper
from vffasa.controllers import pd, vf_mpc
from vffasa.fasa import PAPER_POLES
from vffasa.sim import noise

PAPER_TEXT = next(
    (
        p / "shared" / "paper" / "vf-fasa-paper.txt"
        for p in Path(__file__).resolve().parents
        if (p / "shared" / "paper" / "vf-fasa-paper.txt").is_file()
    ),
    None,
)


@pytest.fixture(scope="module")
def text() -> str:
    if PAPER_TEXT is None:
        pytest.skip(
            "the paper's text (shared/paper/vf-fasa-paper.txt) is not beside the repository"
        )
    return PAPER_TEXT.read_text()


def _numbers(s: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", s)]


def _vector(text: str, pattern: str) -> list[float]:
    m = re.search(pattern, text)
    assert m, pattern
    return _numbers(m.group(1))


def test_design_parameters_are_the_printed_ones(text: str) -> None:
    poles = _vector(text, r"\\mathbf\{F\} = -\\text\{diag\}\(([^)]*)\)")
    np.testing.assert_array_equal(paper.POLES, -np.array(poles))
    kps = re.findall(r"\\mathbf\{k\}_p = \[([^\]]*)\]", text)
    kds = re.findall(r"\\mathbf\{k\}_d = \[([^\]]*)\]", text)
    assert [tuple(_numbers(k)) for k in kps] == [paper.PD_KP, paper.PD_KP]
    assert [tuple(_numbers(k)) for k in kds] == [paper.MFPD_KD, paper.DCPD_KD]
    limits = re.search(r"\\mu = ([\d.]+),.*?max\}\s*= (\d+) \\text\{ N\}.*?max\} = (\d+)", text)
    assert limits
    assert tuple(float(x) for x in limits.groups()) == (
        paper.MU,
        paper.FOOT_FORCE_MAX,
        paper.TORSO_TORQUE_MAX,
    )
    horizons = re.search(r"N_p = (\d+), N_c = (\d+)", text)
    assert horizons
    assert tuple(int(x) for x in horizons.groups()) == (
        paper.MPC_HORIZON,
        paper.MPC_CONTROL_HORIZON,
    )
    step = re.search(r"fixed time step of ([\d.]+) s", text)
    assert step
    assert float(step.group(1)) == paper.DT
    crawl = re.search(r"([\d.]+) s gait period and ([\d.]+) ?m stride", text)
    assert crawl
    assert tuple(float(x) for x in crawl.groups()) == (paper.CRAWL_PERIOD, paper.CRAWL_STRIDE)


def test_noise_levels_are_the_printed_ones(text: str) -> None:
    m = re.search(r"standard deviations are ([^.]*(?:\.\d[^.]*)*)\. Two", text)
    assert m
    printed = _numbers(m.group(1))  # 5 mm, 2 N, 1 N·m, 1°, 10 mm, 0.1°
    si = [0.001 * printed[0], printed[1], printed[2], math.radians(printed[3])]
    si += [0.001 * printed[4], math.radians(printed[5])]
    assert list(paper.NOISE_STD.values()) == pytest.approx(si, rel=1e-12)
    assert "high and low, corresponding to 1 and 0.1 times" in text
    assert (paper.NOISE_LEVELS["high"], paper.NOISE_LEVELS["low"]) == (1.0, 0.1)


def test_table_iii_is_the_printed_one(text: str) -> None:
    rows = dict(re.findall(r"^(MF-PD|DC-PD|VF-MPC|VF-FASA)\t([^\n]*)$", text, re.M))
    assert len(rows) == 4
    for label, row in rows.items():
        mean, std, share = _numbers(row)
        name = label.lower()
        assert paper.RESULTS["step_mean_ms"][name] == paper.STEP_MEAN_MS[name] == mean
        assert paper.RESULTS["step_std_ms"][name] == std
        assert paper.RESULTS["within_4ms_pct"][name] == share
    assert paper.RESULTS["within_4ms_pct"]["vf-fasa"] == paper.VFFASA_WITHIN_4MS_PCT


def test_push_foot_forces_are_the_printed_ones(text: str) -> None:
    m = re.search(
        r"left front leg force rises to approximately (\d+) N, while the right front "
        r"leg force drops to about (\d+) N",
        text,
    )
    assert m
    assert {"lf_fz_max_n": float(m[1]), "rf_fz_min_n": float(m[2])} == paper.PUSH_FOOT_FORCES


def test_the_older_names_are_the_same_objects() -> None:
    assert PAPER_POLES is paper.POLES and not PAPER_POLES.flags.writeable
    assert pd.PAPER_KP is paper.PD_KP and pd.MFPD_KD is paper.MFPD_KD
    assert vf_mpc.PAPER_FOOT_FORCE_MAX == paper.FOOT_FORCE_MAX
    assert noise.PAPER_NOISE_STD is paper.NOISE_STD and noise.NOISE_LEVELS is paper.NOISE_LEVELS
