"""Warnings on the command line are one line each and shown once per command."""

from __future__ import annotations

import io
import warnings

import pytest

from vffasa import robots
from vffasa.cli._warnings import one_line_warnings
from vffasa.errors import PhysicalInertiaWarning

# the project's pytest configuration ignores this warning; these tests are about its display
pytestmark = pytest.mark.filterwarnings("default::vffasa.errors.PhysicalInertiaWarning")


def test_inertia_warning_of_two_loads_is_one_line_once():
    err = io.StringIO()
    with one_line_warnings(err):
        robots.load("crocodile-published")  # Table II as printed: its b_f1 inertia is invalid
        robots.load("crocodile-published")  # another load, another warning call: not shown again
    lines = err.getvalue().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("vffasa: warning: link 'b_f1'") and "triangle" in lines[0]


def test_multi_line_warning_becomes_one_line_and_filters_still_apply():
    err = io.StringIO()
    with one_line_warnings(err):
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.warn("first line\n  second line", PhysicalInertiaWarning, stacklevel=1)
        warnings.warn("deprecated", DeprecationWarning, stacklevel=1)  # filtered: not shown
    assert err.getvalue() == "vffasa: warning: first line second line\n"


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # as Python's defaults, not pytest's
def test_view_shows_the_inertia_warning_once(tmp_path, capsys):
    from vffasa.cli import main

    log = tmp_path / "run.npz"
    argv = ["simulate", "--robot", "crocodile-published", "--duration", "0.05", "--noise", "none"]
    assert main([*argv, "--out", str(log)]) == 0
    capsys.readouterr()
    assert main(["view", str(log), "--html", str(tmp_path / "r.html")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "triangle inequality" in err[0], err
