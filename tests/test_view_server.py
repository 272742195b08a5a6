"""``vffasa view``'s meshcat server: it ends with the viewer, even a killed one, and a port that
cannot be bound is an error rather than a silent move to another port."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import psutil
import pytest

pytest.importorskip("meshcat")

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def tiny_log(tmp_path_factory) -> Path:
    from vffasa.experiment import RunSpec, execute

    out = tmp_path_factory.mktemp("view") / "run.npz"
    execute(RunSpec(duration=0.05, noise="none"), out)
    return out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _port_is_free(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def test_server_exits_when_the_viewer_is_killed(tiny_log):
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    viewer = subprocess.Popen(
        [sys.executable, "-m", "vffasa.cli", "view", str(tiny_log), "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    try:
        assert viewer.stdout is not None
        line = viewer.stdout.readline()
        assert f":{port}/" in line, line
        servers = psutil.Process(viewer.pid).children(recursive=True)
        assert servers, "no server process"
        assert not _port_is_free(port)
    finally:
        os.kill(viewer.pid, signal.SIGKILL)  # no atexit, no finally: only the child can notice
        viewer.wait()
    _gone, alive = psutil.wait_procs(servers, timeout=10.0)
    for p in alive:
        p.kill()
    assert not alive, f"the meshcat server outlived its killed viewer: {alive}"
    assert _port_is_free(port)


def test_port_held_by_another_process_is_an_error(tiny_log, capsys):
    from vffasa.cli import main

    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen(1)
        port = holder.getsockname()[1]
        code = main(["view", str(tiny_log), "--port", str(port)])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"127.0.0.1:{port}" in err[0] and "in use" in err[0], err[0]
