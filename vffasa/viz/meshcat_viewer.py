"""3-D replay of a run in the browser (meshcat), a self-contained HTML export, and a live view.

The robot is drawn from its URDF's visual geometry through Pinocchio's
:class:`~pinocchio.visualize.MeshcatVisualizer`; for a URDF with legs (crocodile-full, solo12, ...)
the legs are posed by inverse kinematics so the feet sit on the logged foot points (a foot out of
reach is drawn stretched toward its point and marked by a magenta wire sphere). Around it:

* contact-force arrows at each stance foot, ``force_scale`` metres per newton, colored by the
  friction ratio ``|f_t| / (μ f_n)``: green on the cone's axis, yellow half-way, red at the edge;
* the centre of mass, a line down to its ground projection, a disc there (green inside the support
  polygon, red outside) and the support polygon of the stance feet;
* the reference base and torso as a translucent blue ghost with a frame at the reference base pose;
* swing feet (light-blue sphere), slipping feet (red halo);
* the ground: a plane, or the run's terrain (``metadata["terrain"]``: ``{"type": "slope",
  "normal": [nx, ny, nz]}`` or ``{"type": "heightfield", "x": [...], "y": [...],
  "heights": [[...]]}`` [m]).

:func:`replay` serves the animation (play, pause, scrub and speed in meshcat's "Animations"
panel) from a meshcat server bound to 127.0.0.1; :func:`export_html` writes one static HTML file
that needs no server and no network: meshcat's JavaScript is inlined and the scene is decoded from
inline data. The export opens at t = 0 and plays; ``OUT.html#t=1.5`` opens paused at 1.5 s and
``#hide=robot`` hides a group (``robot``, ``reference``, ``forces``, ``support``, ``feet``,
``ground``). :class:`LiveView` streams a run while it is simulated
(``simulate(..., observers=[LiveView(robot).observer])``).
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import io
import json
import math
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from vffasa.errors import VFFASAError
from vffasa.robot import Robot
from vffasa.sim.log import Run, atomic_write
from vffasa.viz._deps import require
from vffasa.viz.frames import (
    GRAVITY,
    IK_TOLERANCE,
    LegPoser,
    SceneFrames,
    compute_frames,
    ratio_color,
    robot_for_run,
    rotation_to,
)

require("meshcat")

import meshcat  # noqa: E402
import meshcat.geometry as mg  # noqa: E402
import umsgpack  # noqa: E402
from meshcat.animation import AnimationClip, AnimationTrack  # noqa: E402
from meshcat.servers.tree import SceneTree, find_node, walk  # noqa: E402

__all__ = [
    "LiveView",
    "MeshcatServer",
    "Replay",
    "ReplayScene",
    "ViewerError",
    "build_replay",
    "export_html",
    "live_observer",
    "replay",
]

#: Groups of the scene (paths under the meshcat root), for ``#hide=`` and tests.
GROUPS = ("robot", "reference", "forces", "support", "feet", "ground")

_ROBOT = "robot"
_GHOST = "reference/ghost"
_STANDING_FOOT_LOAD_FRACTION = 0.5


class ViewerError(VFFASAError):
    """The viewer cannot draw a run or its server cannot be started."""


# ----------------------------------------------------------------------------- offline window
class RecordingWindow:
    """A meshcat window that keeps the scene in memory, as meshcat's server does, with no sockets.

    :class:`meshcat.Visualizer` (``window=RecordingWindow()``) sends its commands here;
    :meth:`static_html` packs the resulting scene and animation into one HTML file.
    """

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.animation: bytes | None = None
        self.web_url = ""

    def send(self, command: Any) -> None:
        """Apply one meshcat command to the recorded scene."""
        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in str(data.get("path", "")).split("/") if p]
        if kind == "set_animation":
            self.animation = packed
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()

    def commands(self) -> list[bytes]:
        """The scene's commands in the order the server would replay them."""
        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def static_html(self, title: str = "vffasa replay") -> str:
        """One self-contained HTML page: meshcat's viewer inlined, the scene as inline data."""
        js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text("utf-8")
        cmds = json.dumps([base64.b64encode(c).decode("ascii") for c in self.commands()])
        return _HTML.format(
            title=_escape(title),
            mainjs=js.replace("</script", "<\\/script"),
            commands=cmds,
            groups=json.dumps(list(GROUPS)),
        )


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_HTML = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>{mainjs}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = {commands};
  for (var i = 0; i < commands.length; i++) {{
    var raw = atob(commands[i]);
    var bytes = new Uint8Array(raw.length);
    for (var j = 0; j < raw.length; j++) {{ bytes[j] = raw.charCodeAt(j); }}
    viewer.handle_command_bytearray(bytes);
  }}
  // Replay controls for scripts and links: seek(t [s]) pauses at t; hide(group) hides a group.
  window.vffasa = {{
    groups: {groups},
    seek: function (t) {{
      var a = viewer.animator;
      a.play(); a.pause(); a.seek(t); a.display_progress(t); viewer.set_dirty();
    }},
    hide: function (group) {{
      viewer.set_property(["meshcat", group], "visible", false); viewer.set_dirty();
    }}
  }};
  var params = new URLSearchParams(window.location.hash.slice(1));
  if (params.has("hide")) {{ params.get("hide").split(",").forEach(window.vffasa.hide); }}
  if (params.has("t")) {{ window.vffasa.seek(parseFloat(params.get("t"))); }}
  document.title = document.title + " [ready]";
}})();
</script>
</body>
</html>
"""


# ----------------------------------------------------------------------------- server
class MeshcatServer:
    """A meshcat server process bound to 127.0.0.1 (see :mod:`vffasa.viz._server`).

    Args:
        port: Web server port (default: the first free one from 7000).
        timeout: Seconds to wait for the server to start.

    Raises:
        ViewerError: The server did not start.
    """

    def __init__(self, port: int | None = None, timeout: float = 20.0) -> None:
        args = [sys.executable, "-u", "-m", "vffasa.viz._server", "--parent", str(os.getpid())]
        if port is not None:
            args += ["--port", str(int(port))]
        self.process = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
        )
        atexit.register(self.close)
        urls: dict[str, str] = {}
        deadline = time.monotonic() + timeout
        assert self.process.stdout is not None
        while len(urls) < 2:
            line = self.process.stdout.readline().decode("utf-8", "replace").strip()
            if "=" in line:
                key, _, value = line.partition("=")
                urls[key] = value
            if self.process.poll() is not None or time.monotonic() > deadline:
                err = b""
                if self.process.stderr is not None and self.process.poll() is not None:
                    err = self.process.stderr.read()
                self.close()
                last = err.decode("utf-8", "replace").strip().splitlines()[-1:] or ["timeout"]
                raise ViewerError(f"the meshcat server did not start: {last[0]}")
        self.zmq_url = urls["zmq_url"]
        self.web_url = urls["web_url"]

    def visualizer(self) -> meshcat.Visualizer:
        """A meshcat visualizer connected to this server."""
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL on connecting
            return meshcat.Visualizer(zmq_url=self.zmq_url)

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ----------------------------------------------------------------------------- scene
@dataclass
class _Node:
    """State of one scene node at one frame."""

    pose: np.ndarray | None = None  # (4, 4), no scale
    scale: np.ndarray | None = None
    visible: bool | None = None
    color: tuple[float, float, float] | None = None


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _material(rgb: Sequence[float], opacity: float = 1.0, **kw: Any) -> mg.MeshLambertMaterial:
    color = int(rgb[0] * 255) << 16 | int(rgb[1] * 255) << 8 | int(rgb[2] * 255)
    return mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0, **kw)


def _overlay(rgb: Sequence[float]) -> mg.MeshLambertMaterial:
    """A material drawn on top of the scene (no depth test)."""
    return _material(rgb, opacity=0.95, depthTest=False)


_UP = rotation_to(np.array([0.0, 0.0, 1.0]))  # body y onto world z (meshcat cylinders are y-axis)


class ReplayScene:
    """The meshcat scene of one robot and the per-frame state of its nodes.

    Args:
        vis: A meshcat visualizer (live server or :class:`RecordingWindow`).
        robot: The robot.
        force_scale: Arrow length per newton [m/N] (default: a foot carrying a quarter of the
            robot's weight draws an arrow half the standing height long).
        terrain: Terrain description (see the module docstring), or None for a flat ground.
    """

    def __init__(
        self,
        vis: meshcat.Visualizer,
        robot: Robot,
        force_scale: float | None = None,
        terrain: dict[str, Any] | None = None,
    ) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.vis = vis
        self.robot = robot
        n_feet = len(robot.feet)
        h = max(robot.standing_height, 0.05)
        self.height = h
        if force_scale is None:
            load = robot.mass * GRAVITY / max(n_feet, 1)
            force_scale = _STANDING_FOOT_LOAD_FRACTION * h / load
        self.force_scale = float(force_scale)
        model = robot.full_model
        self.visual_model = _visual_model(robot)
        self.visual_data = self.visual_model.createData()
        self.data = model.createData()
        vis.delete()
        self.viz = MeshcatVisualizer(model, None, self.visual_model)
        self.viz.initViewer(viewer=vis)
        self.viz.loadViewerModel(rootNodeName=_ROBOT)
        # The ghost: the bodies the controller moves (base, torso links, what is locked to them).
        kept = {1, *(model.getJointId(n) for n in robot.torso_joints)}
        ghost = pin.GeometryModel()
        for g in self.visual_model.geometryObjects:
            if g.parentJoint in kept:
                ghost.addGeometryObject(g.copy())
        self.ghost_model = ghost
        self.ghost_data = ghost.createData()
        self.ghost_viz = MeshcatVisualizer(model, None, ghost)
        self.ghost_viz.initViewer(viewer=vis)
        self.ghost_viz.loadViewerModel(rootNodeName=_GHOST, visual_color=[0.25, 0.5, 1.0, 0.3])
        vis["reference/frame"].set_object(mg.triad(0.6 * h))
        self._load_markers(n_feet, h)
        self._load_ground(terrain)
        # Camera (three.js frame: y up): in front of the robot's right side, looking down.
        eye = np.array([0.62, -0.78, 0.5]) * h / 0.2
        vis["/Grid"].set_property("visible", False)  # the ground replaces it
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )

    # -- objects
    def _load_markers(self, n_feet: int, h: float) -> None:
        vis = self.vis
        r = 0.012 * h / 0.2
        for f in self.robot.foot_names:
            # Drawn over the legs they run along: transparent objects render last, and these
            # skip the depth test.
            vis[f"forces/{f}/shaft"].set_object(mg.Cylinder(1.0, r), _overlay((0.2, 0.8, 0.2)))
            vis[f"forces/{f}/head"].set_object(
                mg.Cylinder(4 * r, radiusTop=0.0, radiusBottom=2.2 * r), _overlay((0.2, 0.8, 0.2))
            )
            vis[f"feet/{f}/swing"].set_object(mg.Sphere(1.6 * r), _material((0.35, 0.75, 1.0)))
            vis[f"feet/{f}/slip"].set_object(
                mg.Sphere(2.8 * r), _material((1.0, 0.1, 0.1), opacity=0.45)
            )
            vis[f"feet/{f}/reach"].set_object(
                mg.Sphere(2.2 * r), _material((1.0, 0.0, 1.0), wireframe=True)
            )
        for i in range(n_feet):
            vis[f"support/edge{i}"].set_object(
                mg.Cylinder(1.0, 0.4 * r), _material((0.1, 0.3, 0.9))
            )
        vis["support/com_projection"].set_object(
            mg.Cylinder(0.002, 2.0 * r), _material((0.1, 0.75, 0.2))
        )
        vis["support/com_line"].set_object(mg.Cylinder(1.0, 0.25 * r), _material((0.3, 0.3, 0.3)))
        vis["support/com"].set_object(mg.Sphere(1.3 * r), _material((0.95, 0.6, 0.0)))

    def _load_ground(self, terrain: dict[str, Any] | None) -> None:
        vis = self.vis
        kind = str((terrain or {}).get("type", "flat"))
        mat = _material((0.78, 0.80, 0.76))
        size = 30 * self.height
        if kind == "heightfield":
            assert terrain is not None
            x = np.asarray(terrain["x"], dtype=float)
            y = np.asarray(terrain["y"], dtype=float)
            z = np.asarray(terrain["heights"], dtype=float)
            if z.shape != (x.size, y.size):
                raise ViewerError(f"heightfield heights {z.shape}; expected ({x.size}, {y.size})")
            X, Y = np.meshgrid(x, y, indexing="ij")
            verts = np.column_stack([X.ravel(), Y.ravel(), z.ravel()])
            faces = []
            ny = y.size
            for i in range(x.size - 1):
                for j in range(ny - 1):
                    a, b, c, d = i * ny + j, (i + 1) * ny + j, (i + 1) * ny + j + 1, i * ny + j + 1
                    faces += [(a, b, c), (a, c, d)]
            vis["ground/terrain"].set_object(mg.TriangularMeshGeometry(verts, np.array(faces)), mat)
            return
        R = np.eye(3)
        if kind == "slope":
            assert terrain is not None
            n = np.asarray(terrain.get("normal", [0.0, 0.0, 1.0]), dtype=float)
            R = rotation_to(n, axis=2)
        elif kind != "flat":
            raise ViewerError(f"terrain type {kind!r}: expected 'flat', 'slope' or 'heightfield'")
        vis["ground/plane"].set_object(mg.Box([size, size, 0.01]), mat)
        vis["ground/plane"].set_transform(_pose(R, R @ np.array([0.0, 0.0, -0.0055])))

    # -- per-frame state
    def nodes(self, fr: SceneFrames, i: int, legs_marked: bool = True) -> dict[str, _Node]:
        """The state of every animated node at frame ``i`` of ``fr``."""
        out: dict[str, _Node] = {}
        model = self.robot.full_model
        pin.forwardKinematics(model, self.data, fr.q_full[i])
        pin.updateGeometryPlacements(model, self.data, self.visual_model, self.visual_data)
        for k, g in enumerate(self.visual_model.geometryObjects):
            M = self.visual_data.oMg[k]
            out[f"{_ROBOT}/visuals/{g.name}"] = _Node(pose=M.homogeneous)
        # Ghost at the reference (legs at the URDF's reference configuration).
        q_ref_full = np.asarray(self.robot.reference_configuration, dtype=float).copy()
        q_ref_full[:7] = fr.q_ref[i][:7]
        for name, qv in zip(self.robot.torso_joints, fr.q_ref[i][7:], strict=True):
            q_ref_full[model.joints[model.getJointId(name)].idx_q] = qv
        pin.forwardKinematics(model, self.data, q_ref_full)
        pin.updateGeometryPlacements(model, self.data, self.ghost_model, self.ghost_data)
        for k, g in enumerate(self.ghost_model.geometryObjects):
            out[f"{_GHOST}/visuals/{g.name}"] = _Node(pose=self.ghost_data.oMg[k].homogeneous)
        base = pin.XYZQUATToSE3(fr.q_ref[i][:7])
        out["reference/frame"] = _Node(pose=base.homogeneous)
        # Forces, markers.
        h = self.height
        for j, f in enumerate(fr.foot_names):
            p = fr.feet[i, j]
            force = fr.forces[i, j]
            norm = float(np.linalg.norm(force))
            shown = bool(fr.stance[i, j] and norm > 0.5)
            length = max(norm * self.force_scale, 1e-4)
            head = 0.048 * h / 0.2
            R = rotation_to(force) if norm > 1e-9 else _UP
            d = R[:, 1]
            color = ratio_color(float(fr.friction[i, j]))
            shaft = max(length - head, 1e-4)
            out[f"forces/{f}/shaft"] = _Node(
                pose=_pose(R, p + 0.5 * shaft * d),
                scale=np.array([1.0, shaft, 1.0]),
                visible=shown,
                color=color,
            )
            out[f"forces/{f}/head"] = _Node(
                pose=_pose(R, p + (shaft + 0.5 * head) * d), visible=shown, color=color
            )
            out[f"feet/{f}/swing"] = _Node(pose=_pose(np.eye(3), p), visible=not fr.stance[i, j])
            out[f"feet/{f}/slip"] = _Node(pose=_pose(np.eye(3), p), visible=bool(fr.slip[i, j]))
            out[f"feet/{f}/reach"] = _Node(
                pose=_pose(np.eye(3), p),
                visible=bool(legs_marked and not fr.reachable[i, j]),
            )
        poly = fr.support[i]
        z = 0.001
        for e in range(len(fr.foot_names)):
            node = _Node(pose=np.eye(4), scale=np.array([1.0, 1e-4, 1.0]), visible=False)
            if len(poly) >= 2 and (len(poly) > 2 or e == 0) and e < len(poly):
                a = np.array([*poly[e], z])
                b = np.array([*poly[(e + 1) % len(poly)], z])
                seg = b - a
                length = float(np.linalg.norm(seg))
                if length > 1e-6:
                    node = _Node(
                        pose=_pose(rotation_to(seg), 0.5 * (a + b)),
                        scale=np.array([1.0, length, 1.0]),
                        visible=True,
                    )
            out[f"support/edge{e}"] = node
        com = fr.com[i]
        inside = bool(fr.com_inside[i])
        out["support/com"] = _Node(pose=_pose(np.eye(3), com))
        out["support/com_projection"] = _Node(
            pose=_pose(_UP, np.array([com[0], com[1], z])),
            color=(0.1, 0.75, 0.2) if inside else (0.9, 0.1, 0.1),
        )
        out["support/com_line"] = _Node(
            pose=_pose(_UP, np.array([com[0], com[1], 0.5 * com[2]])),
            scale=np.array([1.0, max(float(com[2]), 1e-4), 1.0]),
        )
        return out

    def show(self, fr: SceneFrames, i: int, legs_marked: bool = True) -> None:
        """Set the live scene to frame ``i`` of ``fr``."""
        for path, node in self.nodes(fr, i, legs_marked).items():
            target = self.vis[path]
            if node.pose is not None:
                T = node.pose.copy()
                if node.scale is not None:
                    T[:3, :3] = T[:3, :3] * node.scale
                target.set_transform(T)
            if node.visible is not None:
                target.set_property("visible", node.visible)
            if node.color is not None:
                target.set_property("color", [*node.color, 1.0])

    def animate(self, fr: SceneFrames, fps: float, legs_marked: bool = True) -> dict[str, Any]:
        """Set the meshcat animation of ``fr`` (frame i at time i / fps) and return its tracks.

        A property constant over the run keeps two keys (first and last frame): the export stays
        small and every clip spans the whole run.
        """
        tracks: dict[str, dict[str, tuple[str, list[Any]]]] = {}
        for i in range(len(fr)):
            for path, node in self.nodes(fr, i, legs_marked).items():
                t = tracks.setdefault(path, {})
                if node.pose is not None:
                    q = pin.Quaternion(node.pose[:3, :3]).coeffs()  # x y z w, as three.js
                    t.setdefault("position", ("vector3", []))[1].append(node.pose[:3, 3].tolist())
                    t.setdefault("quaternion", ("quaternion", []))[1].append(q.tolist())
                if node.scale is not None:
                    t.setdefault("scale", ("vector3", []))[1].append(node.scale.tolist())
                if node.visible is not None:
                    t.setdefault("visible", ("boolean", []))[1].append(node.visible)
                if node.color is not None:
                    t.setdefault("material.color", ("color", []))[1].append(list(node.color))
        # Static placement at frame 0 (what a viewer shows before the animation starts).
        if len(fr):
            self.show(fr, 0, legs_marked)
        anim = meshcat.animation.Animation(default_framerate=fps)
        last = len(fr) - 1
        for path, props in tracks.items():
            for prop, (jstype, values) in props.items():
                frames = list(range(len(values)))
                if all(v == values[0] for v in values):
                    frames, values = [0, last], [values[0], values[0]]
                # A node's pose and visibility are on its group; its material is on the object
                # meshcat puts under the group at "<object>".
                target = f"{path}/<object>" if prop.startswith("material.") else path
                key = self.vis[target].path
                clip = anim.clips.setdefault(key, AnimationClip(fps=fps))
                clip.tracks[prop] = AnimationTrack(prop, jstype, frames, values)
        self.vis.set_animation(anim, play=True, repetitions=1)
        return tracks


def _visual_model(robot: Robot) -> pin.GeometryModel:
    """The URDF's visual geometry on ``robot.full_model`` (package:// resolved upward)."""
    urdf = Path(robot.urdf_path)
    dirs = [str(p) for p in [urdf.parent, *urdf.parents][:6]]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "package dirs passed twice"
            return pin.buildGeomFromUrdf(robot.full_model, str(urdf), pin.GeometryType.VISUAL, dirs)
    except (RuntimeError, ValueError) as exc:
        raise ViewerError(f"cannot load the visual geometry of {urdf}: {exc}") from exc


# ----------------------------------------------------------------------------- replays
@dataclass(frozen=True)
class Replay:
    """A replay built in a meshcat scene.

    Attributes:
        scene: The scene (robot, markers).
        frames: What is drawn at each animation frame.
        fps: Animation frame rate [Hz].
        legs: Whether the legs were posed by IK (the URDF has leg joints).
    """

    scene: ReplayScene
    frames: SceneFrames
    fps: float
    legs: bool

    @property
    def unreachable(self) -> dict[str, float]:
        """Largest IK residual [m] of each foot that was out of reach at some frame."""
        if not self.legs:
            return {}
        res = self.frames.ik_residual
        return {
            f: float(res[:, j].max())
            for j, f in enumerate(self.frames.foot_names)
            if res[:, j].max() > IK_TOLERANCE
        }


def build_replay(
    vis: meshcat.Visualizer,
    run: Run,
    robot: Robot | str | None = None,
    fps: float = 30.0,
    force_scale: float | None = None,
) -> Replay:
    """Draw ``run`` into ``vis`` as a meshcat animation.

    Args:
        vis: Target visualizer.
        run: The run log.
        robot: The robot (default: rebuilt from the log's metadata).
        fps: Animation frame rate [Hz].
        force_scale: Force arrow length per newton [m/N].

    Returns:
        The replay (scene, frames and IK residuals).
    """
    rob = robot_for_run(run, robot)
    poser = LegPoser(rob)
    frames = compute_frames(run, rob, fps=fps, poser=poser)
    terrain = run.metadata.get("terrain")
    scene = ReplayScene(vis, rob, force_scale, terrain if isinstance(terrain, dict) else None)
    scene.animate(frames, fps, legs_marked=poser.has_legs)
    return Replay(scene, frames, fps, poser.has_legs)


def export_html(
    run: Run,
    path: str | Path,
    robot: Robot | str | None = None,
    fps: float = 30.0,
    force_scale: float | None = None,
) -> Replay:
    """Write a self-contained HTML replay of ``run`` (no server, no network), atomically.

    Args:
        run: The run log.
        path: Output ``.html`` file.
        robot: The robot (default: rebuilt from the log's metadata).
        fps: Animation frame rate [Hz].
        force_scale: Force arrow length per newton [m/N].

    Returns:
        The replay that was written.
    """
    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    rep = build_replay(vis, run, robot, fps, force_scale)
    name = run.metadata.get("scenario", {})
    title = f"vffasa replay: {rep.scene.robot.name}"
    if isinstance(name, dict) and name.get("name"):
        title += f", {name['name']}"
    controller = run.metadata.get("controller")
    if isinstance(controller, dict) and controller.get("name"):
        title += f" ({controller['name']})"
    atomic_write(path, window.static_html(title).encode("utf-8"))
    return rep


def replay(
    run: Run,
    robot: Robot | str | None = None,
    port: int | None = None,
    fps: float = 30.0,
    force_scale: float | None = None,
    server: MeshcatServer | None = None,
) -> tuple[MeshcatServer, Replay]:
    """Serve a replay of ``run`` from a meshcat server on 127.0.0.1.

    Args:
        run: The run log.
        robot: The robot (default: rebuilt from the log's metadata).
        port: Web server port (default: the first free one from 7000).
        fps: Animation frame rate [Hz].
        force_scale: Force arrow length per newton [m/N].
        server: An existing server to draw into.

    Returns:
        The server (its ``web_url`` is the page to open; call ``close()`` when done) and the
        replay.
    """
    server = server or MeshcatServer(port)
    try:
        rep = build_replay(server.visualizer(), run, robot, fps, force_scale)
    except BaseException:
        server.close()
        raise
    return server, rep


# ----------------------------------------------------------------------------- live view
class LiveView:
    """Stream a run to meshcat while it is simulated.

    ``simulate(..., observers=[LiveView(robot).observer])`` shows the robot's current pose, forces
    and markers at every control tick, at most ``max_rate`` times per wall-clock second; with
    ``realtime`` the simulation is slowed to wall-clock time (never faster than real time).

    Args:
        robot: The robot being simulated.
        realtime: Hold the simulation to real time.
        max_rate: Largest number of drawn frames per second [Hz].
        vis: A visualizer to draw into (default: a new loopback server, see :attr:`server`).
        port: Web server port of the new server.
        mu: Friction coefficient for the arrow colors.
    """

    def __init__(
        self,
        robot: Robot,
        realtime: bool = True,
        max_rate: float = 30.0,
        vis: meshcat.Visualizer | None = None,
        port: int | None = None,
        mu: float = 0.5,
    ) -> None:
        self.robot = robot
        self.realtime = bool(realtime)
        self.min_period = 1.0 / max_rate if max_rate > 0 else 0.0
        self.server: MeshcatServer | None = None
        if vis is None:
            self.server = MeshcatServer(port)
            vis = self.server.visualizer()
        self.vis = vis
        self.mu = float(mu)
        self.scene = ReplayScene(vis, robot)
        self.poser = LegPoser(robot)
        self.frames_drawn = 0
        self._t0_wall: float | None = None
        self._last_draw = -math.inf

    @property
    def url(self) -> str:
        """The page to open (empty when drawing into a given visualizer)."""
        return self.server.web_url if self.server is not None else ""

    def observer(self, k: int, run: Run) -> None:
        """The ``simulate`` observer: draw sample ``k`` of the partial run."""
        now = time.perf_counter()
        t_sim = float(run.t[k])
        if self._t0_wall is None:
            self._t0_wall = now - t_sim
        if self.realtime:
            ahead = self._t0_wall + t_sim - now
            if ahead > 0:
                time.sleep(ahead)
                now = time.perf_counter()
        if now - self._last_draw < self.min_period:
            return
        self._last_draw = now
        if "mu" not in run.metadata:
            run.metadata["mu"] = self.mu
        fr = compute_frames(run, self.robot, samples=[k], poser=self.poser)
        self.scene.show(fr, 0, legs_marked=self.poser.has_legs)
        self.frames_drawn += 1

    def close(self) -> None:
        """Stop the server this view started."""
        if self.server is not None:
            self.server.close()


def live_observer(robot: Robot, realtime: bool = True, port: int | None = None) -> LiveView:
    """A :class:`LiveView` for ``vffasa simulate --view``; pass ``view.observer`` to simulate.

    Prints the page to open.
    """
    view = LiveView(robot, realtime=realtime, port=port)
    print(f"vffasa: live view at {view.url}", flush=True)
    return view
