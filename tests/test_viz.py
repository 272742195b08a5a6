"""The viewer and the plots: frames, IK, offline HTML, a real browser, figures, commands."""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from vffasa import robots
from vffasa.errors import LogError, VFFASAError
from vffasa.sim.log import Run

meshcat = pytest.importorskip("meshcat")
pytest.importorskip("matplotlib")

from vffasa.cli.view import register  # noqa: E402
from vffasa.geometry import convex_hull  # noqa: E402
from vffasa.viz import frames as vf  # noqa: E402
from vffasa.viz import meshcat_viewer as mv  # noqa: E402
from vffasa.viz import plots  # noqa: E402


def _simulate(name: str, scenario: str, duration: float) -> Run:
    from vffasa.allocation import QPAllocator
    from vffasa.controllers import VFFASA
    from vffasa.sim.scenarios import make_scenario
    from vffasa.sim.simulate import simulate

    robot = robots.load(name)
    scen = make_scenario(scenario, robot, duration=duration)
    return simulate(robot, VFFASA(robot), QPAllocator(robot, mu=0.5), scen)


@pytest.fixture(scope="module")
def full_run() -> Run:
    """crocodile-full standing up and pushed: 1.2 s."""
    return _simulate("crocodile-full", "push", 1.2)


@pytest.fixture(scope="module")
def small_run() -> Run:
    """The paper's 3-link crocodile, 0.6 s."""
    return _simulate("crocodile", "paper", 0.6)


@pytest.fixture(scope="module")
def html_export(full_run: Run, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("html") / "replay.html"
    mv.export_html(full_run, path, fps=20.0)
    return path


# ----------------------------------------------------------------------------- imports
def test_importing_viz_loads_neither_meshcat_nor_matplotlib() -> None:
    code = (
        "import sys, vffasa.viz, vffasa.cli.view\n"
        "bad = [m for m in ('meshcat', 'matplotlib') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_missing_package_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    from vffasa.viz._deps import MissingDependencyError, require

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "matplotlib" else real(n, *a)
    )
    with pytest.raises(MissingDependencyError, match="pip install matplotlib") as err:
        require("matplotlib")
    assert isinstance(err.value, VFFASAError)


# ----------------------------------------------------------------------------- frames
def test_leg_ik_puts_reachable_feet_within_1mm_and_reports_the_others(full_run: Run) -> None:
    robot = vf.robot_for_run(full_run)
    fr = vf.compute_frames(full_run, robot, fps=20.0)
    assert fr.q_full.shape == (len(fr), robot.full_model.nq)
    # Independent check: forward kinematics of the drawn configuration against the log.
    legs = vf.LegPoser(robot).legs
    assert legs is not None
    for i in range(len(fr)):
        for j, foot in enumerate(fr.foot_names):
            drawn = legs.foot_position(fr.q_full[i], foot)
            err = float(np.linalg.norm(drawn - fr.feet[i, j]))
            assert err == pytest.approx(fr.ik_residual[i, j], abs=1e-9)
            if fr.reachable[i, j]:
                assert err <= 1e-3
    # After standing up every foot is reached.
    assert fr.reachable[fr.times > 0.5].all()
    # A point 1 m below the ground cannot be reached: stretched, residual reported, others fine.
    bad = Run({k: v.copy() for k, v in full_run.arrays.items()}, dict(full_run.metadata))
    bad.arrays["anchors"][:, 0, 2] = -1.0
    fr_bad = vf.compute_frames(bad, robot, samples=[len(bad.t) - 1])
    assert not fr_bad.reachable[0, 0]
    assert fr_bad.ik_residual[0, 0] > 0.5
    assert fr_bad.reachable[0, 1:].all()
    assert np.all(fr_bad.ik_residual[0, 1:] <= 1e-3)


def test_frames_force_ratio_support_polygon_and_com() -> None:
    f = np.array([[0.0, 0.0, 100.0], [30.0, 40.0, 100.0], [0.0, 0.0, 0.0], [1.0, 0.0, -5.0]])
    np.testing.assert_allclose(vf.friction_ratio(f, 0.5)[:3], [0.0, 1.0, 0.0])
    assert np.isinf(vf.friction_ratio(f, 0.5)[3])
    assert vf.ratio_color(0.0)[0] < 0.1 and vf.ratio_color(1.0) == vf.ratio_color(5.0)
    square = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [0, 0]], dtype=float)
    hull = convex_hull(square)
    assert sorted(hull.tolist()) == [0, 1, 2, 3]


def test_frames_of_the_three_link_model(small_run: Run) -> None:
    robot = vf.robot_for_run(small_run)
    fr = vf.compute_frames(small_run, robot, fps=10.0)
    assert len(fr) == 6
    assert not vf.LegPoser(robot).has_legs
    assert fr.com_inside[-1]  # standing: the CoM above the support polygon
    assert len(fr.support[-1]) == 4


def test_robot_for_run_rejects_a_mismatched_log(small_run: Run) -> None:
    with pytest.raises(LogError, match="nq"):
        vf.robot_for_run(small_run, robots.load("solo12"))


# ----------------------------------------------------------------------------- HTML
def test_html_export_needs_no_network(html_export: Path) -> None:
    text = html_export.read_text("utf-8")
    assert text.startswith("<!DOCTYPE html>")
    urls = set(re.findall(r"(?:https?:)?//[A-Za-z0-9.-]+\.[A-Za-z]{2,}[^\s\"'<>)]*", text))
    # The only URLs are XML namespace names inside three.js, which browsers never fetch.
    inert = {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg"}
    assert {u for u in urls if u.startswith("http")} <= inert, urls - inert
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", text)
    assert "fetch(" not in text.split("MeshCat.Viewer(")[-1]  # the scene is inline


def test_html_export_animates_the_robot(full_run: Run) -> None:
    window = mv.RecordingWindow()
    rep = mv.build_replay(meshcat.Visualizer(window=window), full_run, fps=10.0)
    assert window.animation is not None
    tracks = mv.ReplayScene.animate(rep.scene, rep.frames, 10.0)
    base = [p for p in tracks if p.startswith("robot/visuals/")]
    assert base, "no robot geometry in the scene"
    positions = np.array(tracks[base[0]]["position"][1])
    assert positions.shape == (len(rep.frames), 3)
    assert np.ptp(positions[:, 2]) > 0.1  # the body rises as the robot stands up
    assert {"forces/rf/shaft", "support/edge0", "reference/frame", "feet/rf/slip"} <= set(tracks)
    # Colors animate the material of the object meshcat puts under each node's group.
    import umsgpack

    clips = {a["path"]: a["clip"] for a in umsgpack.unpackb(window.animation)["animations"]}
    color = clips["/meshcat/forces/rf/shaft/<object>"]["tracks"]
    assert [t["name"] for t in color] == [".material.color"]
    assert ".material.color" not in {t["name"] for t in clips["/meshcat/forces/rf/shaft"]["tracks"]}


# ----------------------------------------------------------------------------- browser
def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _screenshot(browser: str, url: str, out: Path, profile: Path) -> np.ndarray:
    from PIL import Image

    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        f"--user-data-dir={profile}",
        "--virtual-time-budget=6000",
        "--window-size=800,600",
        f"--screenshot={out}",
        url,
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=90)
    return np.asarray(Image.open(out).convert("RGB"), dtype=float)


@pytest.mark.skipif(
    _chromium() is None, reason="chromium is not installed (apt-get install chromium)"
)
def test_browser_draws_the_robot_and_the_animation_moves(
    html_export: Path, full_run: Run, tmp_path: Path
) -> None:
    browser = _chromium()
    assert browser is not None
    url = html_export.resolve().as_uri()
    t_end = float(full_run.t[-1])
    start = _screenshot(browser, f"{url}#t=0", tmp_path / "start.png", tmp_path / "p1")
    end = _screenshot(browser, f"{url}#t={t_end:.2f}", tmp_path / "end.png", tmp_path / "p2")
    hidden = _screenshot(
        browser, f"{url}#t={t_end:.2f}&hide=robot", tmp_path / "hidden.png", tmp_path / "p3"
    )
    assert end.shape == (600, 800, 3)
    # Not blank: a rendered scene has many distinct colors.
    assert len(np.unique(end.reshape(-1, 3), axis=0)) > 200
    # The robot is drawn: hiding its group changes a sizeable part of the picture.
    robot_pixels = np.abs(end - hidden).max(axis=2) > 30
    assert robot_pixels.mean() > 0.01, robot_pixels.mean()
    # The picture changes between two animation times (lying at t = 0, standing at the end).
    moved = np.abs(end - start).max(axis=2) > 30
    assert moved.mean() > 0.01, moved.mean()


# ----------------------------------------------------------------------------- server, live
def test_server_binds_loopback_only_and_serves_a_replay(small_run: Run) -> None:
    with mv.MeshcatServer() as server:
        port = int(server.web_url.rsplit(":", 1)[1].split("/")[0])
        assert server.web_url.startswith("http://127.0.0.1:")
        tcp = Path("/proc/net/tcp")
        if tcp.exists():
            listening = [
                line.split()[1]
                for line in tcp.read_text().splitlines()[1:]
                if line.split()[3] == "0A" and int(line.split()[1].split(":")[1], 16) == port
            ]
            assert listening == [f"0100007F:{port:04X}"], listening
        mv.build_replay(server.visualizer(), small_run, fps=10.0)
        with urllib.request.urlopen(server.web_url, timeout=10) as page:
            assert b"meshcat" in page.read().lower()
    assert server.process.poll() is not None


def test_live_view_draws_while_simulating() -> None:
    from vffasa.allocation import QPAllocator
    from vffasa.controllers import VFFASA
    from vffasa.sim.scenarios import make_scenario
    from vffasa.sim.simulate import simulate

    robot = robots.load("crocodile-full")
    window = mv.RecordingWindow()
    view = mv.LiveView(robot, realtime=False, max_rate=0, vis=meshcat.Visualizer(window=window))
    scen = make_scenario("standing", robot, duration=0.1)
    simulate(robot, VFFASA(robot), QPAllocator(robot), scen, observers=[view.observer])
    assert view.frames_drawn == 50
    node = window.tree["meshcat"]["robot"]["visuals"]
    assert any(child.transform is not None for child in node.values())


def test_live_view_holds_real_time(small_run: Run) -> None:
    import time

    robot = vf.robot_for_run(small_run)
    view = mv.LiveView(robot, realtime=True, vis=meshcat.Visualizer(window=mv.RecordingWindow()))
    t0 = time.perf_counter()
    for k in range(0, 101, 4):  # 0.2 s of simulated time
        partial = Run({n: a[: k + 1] for n, a in small_run.arrays.items()}, small_run.metadata)
        view.observer(k, partial)
    assert time.perf_counter() - t0 >= 0.19


# ----------------------------------------------------------------------------- plots
def test_paper_figures_have_their_panels(full_run: Run, small_run: Run, tmp_path: Path) -> None:
    from PIL import Image

    fig = plots.build_time_responses({"a": full_run, "b": full_run})
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert [t[:3] for t in titles] == ["(a)", "(b)", "(c)", "(d)"]
    assert "[mm]" in fig.axes[0].get_ylabel() and "[deg]" in fig.axes[2].get_ylabel()
    assert fig.axes[0].get_xlabel() == "" and fig.axes[-1].get_xlabel() == "time [s]"
    fig = plots.build_virtual_forces(full_run)
    assert len(fig.axes) == 4 and "torso" in fig.axes[2].get_title(loc="left")
    assert fig.axes[3].get_ylabel() == "force [N]"
    fig = plots.build_weight_tuning(full_run, full_run, full_run)
    assert len(fig.axes) == 4
    rmse = {"VF-FASA": {"roll_deg": 0.2, "pitch_deg": 0.1, "px_mm": 2.0}, "MF-PD": {}}
    fig = plots.build_rmse_radar(rmse, "RMSE")
    assert fig.axes[0].name == "polar"
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()][2] == "$p_x$ [mm]"
    for path in (
        plots.plot_time_responses({"a": full_run}, tmp_path / "fig4.png"),
        plots.plot_rmse_radar(rmse, tmp_path / "fig5.png"),
        plots.plot_virtual_forces(small_run, tmp_path / "fig6.png"),
        plots.plot_weight_tuning(small_run, small_run, small_run, tmp_path / "fig7.png"),
    ):
        with Image.open(path) as img:
            assert img.format == "PNG" and img.size[0] > 600 and img.size[1] > 600


def test_plot_runs_writes_states_forces_status(
    full_run: Run, small_run: Run, tmp_path: Path
) -> None:
    paths = plots.plot_runs([full_run, small_run], tmp_path / "out", labels=["full", "3-link"])
    assert [p.name for p in paths] == [
        "states.png",
        "forces_full.png",
        "forces_3-link.png",
        "status.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)
    fig = plots.build_states({"full": full_run})
    assert [ax.get_title(loc="left") for ax in fig.axes if ax.get_visible()][:3] == [
        "roll α",
        "pitch β",
        "yaw γ",
    ]
    fig = plots.build_forces(full_run)
    assert any("friction" in ax.get_title(loc="left") for ax in fig.axes)
    fig = plots.build_status({"full": full_run})
    assert fig.axes[0].get_yticklabels()[0].get_text() == "solved"
    with pytest.raises(VFFASAError, match="labels"):
        plots.plot_runs([full_run], tmp_path, labels=["a", "b"])


# ----------------------------------------------------------------------------- commands
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vffasa")
    register(parser.add_subparsers(dest="command"))
    return parser


def test_view_and_plot_commands_raise_log_error_on_bad_logs(tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"PK\x03\x04 not really a zip")
    for argv in (
        ["view", str(tmp_path / "missing.npz")],
        ["view", str(corrupt), "--html", str(tmp_path / "x.html")],
        ["plot", str(corrupt), "--out", str(tmp_path)],
    ):
        args = _parser().parse_args(argv)
        with pytest.raises(LogError):
            args.func(args)
    assert not (tmp_path / "x.html").exists()


def test_view_html_command(small_run: Run, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    log = small_run.save(tmp_path / "run.npz")
    out = tmp_path / "replay.html"
    args = _parser().parse_args(["view", str(log), "--html", str(out), "--fps", "10"])
    assert args.func(args) == 0
    assert out.stat().st_size > 100_000
    assert "replay.html" in capsys.readouterr().out


def test_cli_view_on_a_missing_or_corrupt_log_exits_2(tmp_path: Path) -> None:
    from vffasa import cli

    try:
        cli.build_parser().parse_args(["view", "x.npz"])
    except SystemExit:
        pytest.skip("the main CLI does not register the view command yet")
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"garbage")
    for path in (tmp_path / "missing.npz", corrupt):
        proc = subprocess.run(
            [sys.executable, "-m", "vffasa.cli", "view", str(path)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2
        assert len(proc.stderr.strip().splitlines()) == 1
        assert "error" in proc.stderr
