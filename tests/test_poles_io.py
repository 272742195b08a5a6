"""Poles files: one reader, one writer, both validating (vffasa.poles_io)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vffasa import paper
from vffasa.cli import main as cli_main
from vffasa.errors import PoleError
from vffasa.poles_io import check_pole_list, read_poles, write_poles


def test_round_trip_keeps_the_poles_and_the_record(tmp_path: Path) -> None:
    path = write_poles(tmp_path / "sub" / "p.json", paper.POLES, {"method": "x", "poles": [1.0]})
    data = json.loads(path.read_text())
    assert list(data) == ["poles", "method"]  # poles first; a record's own "poles" is ignored
    assert data["poles"] == [float(p) for p in paper.POLES]
    assert read_poles(path) == data["poles"]
    assert [p.name for p in path.parent.iterdir()] == ["p.json"]  # no temporary file left


def test_a_bare_list_reads_too(tmp_path: Path) -> None:
    (tmp_path / "p.json").write_text("[-1, -2.5]")
    assert read_poles(tmp_path / "p.json") == [-1.0, -2.5]


@pytest.mark.parametrize(
    ("text", "match", "index"),
    [
        ('{"poles": "fast"}', "list of numbers", -1),
        ("[-1, true]", "list of numbers", -1),
        ("[]", "even number", -1),
        ("[-1, -2, -3]", "even number", -1),
        ("[-1, 2.5]", "pole 1 is 2.5", 1),
        ("[0, -1]", "pole 0 is 0.0", 0),
        ("[-1, NaN]", "pole 1 is nan", 1),
        ("[-Infinity, -1]", "pole 0 is -inf", 0),
        ("{not json", "cannot read", -1),
    ],
)
def test_bad_files_raise_pole_error(tmp_path: Path, text: str, match: str, index: int) -> None:
    (tmp_path / "p.json").write_text(text)
    with pytest.raises(PoleError, match=match) as info:
        read_poles(tmp_path / "p.json")
    assert info.value.index == index
    assert str(tmp_path / "p.json") in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(PoleError, match="cannot read poles file"):
        read_poles(tmp_path / "missing.json")


def test_writer_refuses_bad_poles_and_keeps_the_old_file(tmp_path: Path) -> None:
    path = write_poles(tmp_path / "p.json", [-1.0, -2.0])
    before = path.read_bytes()
    for bad in ([-1.0, math.nan], [-1.0, 1.0], [-1.0]):
        with pytest.raises(PoleError):
            write_poles(path, bad)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_numpy_input_is_accepted() -> None:
    assert check_pole_list(np.array([-1.0, -2.0], dtype=np.float32)) == [-1.0, -2.0]


def test_cli_reports_a_bad_poles_file_on_one_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "p.json").write_text("[-1, 3]")
    args = ["simulate", "--scenario", "standing", "--duration", "0.1"]
    assert cli_main([*args, "--poles", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pole 1 is 3.0" in err[0] and err[0].startswith("vffasa: error:")
