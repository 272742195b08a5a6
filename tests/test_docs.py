"""The porting guide's commands run as written."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GUIDE = ROOT / "docs" / "own-robot.md"


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", GUIDE.read_text(), flags=re.S)


def test_guide_shell_commands_run(tmp_path):
    script = "set -euo pipefail\ncd " + str(tmp_path) + "\n"
    script += "\n".join(_blocks("bash")).replace(
        "urdf/crocodile.urdf", str(ROOT / "urdf/crocodile.urdf")
    )
    assert script.count("vffasa ") >= 6
    res = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "rank 6 (full row rank)" in res.stdout
    assert "rank 8 (full row rank)" in res.stdout  # the crocodile with its torso
    assert res.stdout.count("status           ok") == 2
    assert (tmp_path / "solo_push.npz").is_file()
    assert (tmp_path / "solo_push.html").stat().st_size > 100_000
    assert list((tmp_path / "solo_plots").glob("*.png"))


def test_guide_python_runs():
    (code,) = _blocks("python")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    status, height = res.stdout.split()
    assert status == "ok"
    assert abs(float(height) - 0.2159) < 0.005


def test_readme_python_example_runs():
    (code,) = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["solved", "202.1"]


def test_readme_opens_with_the_two_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    block = lines[lines.index("```bash") + 1 : lines.index("```bash") + 3]
    assert block[0].startswith("pip install . && vffasa reproduce")
    assert block[1].startswith('pip install ".[dev]" && python -m pytest')
    assert block[1] in (ROOT / ".ci" / "run").read_text()
