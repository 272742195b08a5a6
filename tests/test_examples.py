"""Every example runs to completion on a short horizon."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))
#: Extra arguments that keep an example short in the test.
EXTRA = {"monte_carlo.py": ["--seeds", "1", "--out", "{tmp}/mc"]}


def test_examples_are_listed_in_their_readme():
    readme = (EXAMPLES / "README.md").read_text()
    for name in SCRIPTS:
        assert f"`{name}`" in readme, name


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_runs(name, tmp_path):
    text = (EXAMPLES / name).read_text()
    assert text.startswith('"""') and 'if __name__ == "__main__":' in text
    res = subprocess.run(
        [
            sys.executable,
            str(EXAMPLES / name),
            "--duration",
            "0.3",
            *(a.format(tmp=tmp_path) for a in EXTRA.get(name, [])),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stdout.strip()
