"""meshcat playback of a manipulation plan: live in a browser, or as one self-contained HTML file.

The scene: the hand (Pinocchio's visual model, posed at every sample), the object posed
over time (translucent, with meridian stripes and its axes, so that a turn shows), its
start pose as a grey wireframe and its goal pose as a green one, a marker on every
fingertip, green while it touches the object and orange while it is free (the stratum),
the finger's number beside it (the number the caption and the verifier use), and each
fingertip's whole path as a thin trail; with a simulation report, the object as MuJoCo
moved it (a red wireframe) and, where the report has the hand's joint angles, the hand as
MuJoCo moved it (translucent red). The static HTML file adds a caption with the planner,
the task and the verifier's verdict, the current phase and stratum as the animation runs,
play, pause and restart buttons and a speed menu; ``#at=0.5`` in its address opens it
paused at that fraction. The page stores its animation in 32-bit floats, and nodes that
do not move (a palm) keep one pose instead of a track. Planners never import this module.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationClip, AnimationTrack
from pinocchio.visualize import MeshcatVisualizer

from fingerplan._batched import quaternions
from fingerplan._io import atomic_write
from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.export import LoadedPlan
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.contacts import stratum_fingers
from fingerplan.viz import _meshcat_server as meshcat_server
from fingerplan.viz._scene_window import SceneWindow, pack

__all__ = ["PlaybackScene", "frame_indices", "object_colors", "pack", "playback_html", "save_html"]

TOUCH = 0x2CA02C
FREE = 0xFF7F0E
TRAIL = 0x1F77B4
EGG = 0xE8D9B0
STRIPE = 0x8C6D46
SIMULATED = 0xD62728
GOAL = 0x2CA02C
START = 0x7F7F7F
HIDDEN = np.diag([1e-6, 1e-6, 1e-6, 1.0])


#: The caption's controls and phase text (the static page's global ``viewer`` is meshcat's).
_CONTROLS = """<script>
(function () {
  var texts = __TEXTS__, index = __INDEX__, fps = __FPS__;
  function animator() { return (typeof viewer !== "undefined" && viewer.animator) ? viewer.animator : null; }
  function show() {
    var a = animator();
    if (a) {
      var k = Math.min(index.length - 1, Math.max(0, Math.floor(a.time * fps + 1e-6)));
      document.getElementById("fingerplan-phase").textContent = texts[index[k]];
    }
  }
  document.getElementById("fp-play").onclick = function () { var a = animator(); if (a) a.play(); };
  document.getElementById("fp-pause").onclick = function () { var a = animator(); if (a) a.pause(); };
  document.getElementById("fp-reset").onclick = function () { var a = animator(); if (a) { a.reset(); a.play(); } };
  document.getElementById("fp-speed").onchange = function (e) {
    var a = animator(); if (a) a.mixer.timeScale = parseFloat(e.target.value);
  };
  function seekFromAddress() {
    var m = /at=([0-9.]+)/.exec(window.location.hash), a = animator();
    if (!m || !a) return;
    var t = Math.min(1, Math.max(0, parseFloat(m[1]))) * a.duration;
    a.play(); a.seek(t); a.pause(); a.display_progress(t); show();
  }
  window.addEventListener("hashchange", seekFromAddress);
  window.addEventListener("load", function () { setTimeout(seekFromAddress, 200); });
  setInterval(show, 100);
})();
</script>"""


class _Label(mg.Object):
    """A finger's number that always faces the camera: a three.js sprite ``size`` wide [m], drawn over the scene.

    Its picture (a white number on a dark disc, ringed in white, readable on the sky, the
    floor and the hand alike) is a small PNG made with matplotlib.
    """

    def __init__(self, text: str, size: float):
        mg.SceneElement.__init__(self)  # a sprite has a material and no geometry
        self.texture = mg.ImageTexture(mg.PngImage(_disc_png(text)))
        self.size = size

    def lower(self) -> dict[str, Any]:
        data: dict[str, Any] = {"metadata": {"version": 4.5, "type": "Object"}}
        material = {"uuid": f"{self.uuid}-m", "type": "SpriteMaterial", "transparent": True, "depthTest": False}
        material["map"] = self.texture.lower_in_object(data)
        data["materials"] = [material]
        data["object"] = {
            "uuid": self.uuid,
            "type": "Sprite",
            "material": material["uuid"],
            "renderOrder": 10,
            "matrix": list(np.diag([self.size, self.size, self.size, 1.0]).flatten()),
        }
        return data


def _disc_png(text: str) -> bytes:
    """A 64-pixel PNG: ``text`` in white on a dark grey disc with a white ring, the corners transparent."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    fig = Figure(figsize=(1, 1), dpi=64)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_axis_off()
    ax.add_patch(Circle((0, 0), 0.92, facecolor="#333333", edgecolor="white", linewidth=3))
    ax.text(0, -0.04, text, color="white", fontsize=34, fontweight="bold", ha="center", va="center")
    out = io.BytesIO()
    fig.savefig(out, format="png", transparent=True)
    return out.getvalue()


def _visual_poses(viz: MeshcatVisualizer, q: FloatArray) -> dict[str, tuple[FloatArray, FloatArray, FloatArray]]:
    """Each of ``viz``'s visuals' positions, rotations and mesh scales at the configurations ``q``.

    As Pinocchio's `MeshcatVisualizer.display()` places them (their mesh scale included; a
    URDF has no plane or half-space, which it would also shift).
    """
    visuals = viz.visual_model.geometryObjects
    k = len(q)
    pos, rot = np.empty((len(visuals), k, 3)), np.empty((len(visuals), k, 3, 3))
    for j in range(k):
        pin.forwardKinematics(viz.model, viz.data, q[j])
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        for g, placement in enumerate(viz.visual_data.oMg):
            pos[g, j], rot[g, j] = placement.translation, placement.rotation
    return {
        viz.getViewerNodeName(v, pin.GeometryType.VISUAL): (pos[g], rot[g], np.tile(v.meshScale, (k, 1)))
        for g, v in enumerate(visuals)
    }


def object_colors(vertices: Any) -> np.ndarray:
    """Per-vertex colours of the object: meridian stripes every 30 degrees, the upper half darker."""
    v = np.asarray(vertices, dtype=float)
    longitude = np.arctan2(v[:, 1], v[:, 0])
    stripe = (np.floor(longitude / (np.pi / 6.0)) % 2 == 0) & (np.abs(v[:, 2]) < 0.98 * np.max(np.abs(v[:, 2])))
    base = np.array([(EGG >> 16) & 255, (EGG >> 8) & 255, EGG & 255]) / 255.0
    dark = np.array([(STRIPE >> 16) & 255, (STRIPE >> 8) & 255, STRIPE & 255]) / 255.0
    colors = np.where(stripe[:, None], dark, base)
    colors[v[:, 2] > 0] *= 0.85
    return colors.astype(np.float32)


def frame_indices(t: Any, fps: float, speed: float) -> np.ndarray:
    """Sample indices shown at ``fps`` frames per second when time runs ``speed`` times faster."""
    t = np.asarray(t, dtype=float)
    fps = as_positive("fps", fps)
    speed = as_positive("speed", speed)
    n = max(2, int(np.floor((t[-1] - t[0]) / speed * fps)) + 1)
    wanted = np.linspace(t[0], t[-1], n)
    return np.unique(np.clip(np.searchsorted(t, wanted), 0, len(t) - 1))


class PlaybackScene:
    """A meshcat scene for one plan or plan file (it starts a local meshcat server; call `close()`).

    Args:
        plan: The plan to show.
        setup: The hand and object it was planned with.
        fps: Animation frame rate.
        speed: Playback speed relative to the plan's time.
        simulated: A [`SimulationReport`][fingerplan.sim.report.SimulationReport]: its object is shown
            beside the planned one (a red wireframe) and, where it has the hand's joint angles
            (``hand_q``), its hand (translucent red), at the same plan time since the release.
        server: Start a local meshcat server (for `play`); without one the scene is kept
            in this process and only `static_html` works (what `playback_html` does).
    """

    def __init__(
        self,
        plan: ManipulationPlan | LoadedPlan,
        setup: ManipulationSetup,
        fps: float = 30.0,
        speed: float = 2.0,
        simulated: Any | None = None,
        server: bool = True,
    ):
        self.plan, self.setup = plan, setup
        self.simulated = simulated
        self.fps, self.speed = fps, speed
        self._server: Any = None
        if server:  # a server on the loopback interface only (meshcat's own serves every interface)
            self._server, zmq_url = meshcat_server.start()
            try:
                with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL on start
                    self.vis = meshcat.Visualizer(zmq_url=zmq_url)
            except BaseException:  # the server must not outlive a scene that was never made
                self._server.kill()
                raise
        else:
            self.vis = meshcat.Visualizer(window=SceneWindow())
        hand = setup.hand
        self.viz = MeshcatVisualizer(hand.model, hand.collision_model, hand.visual_model)
        self.viz.initViewer(viewer=self.vis)
        self.viz.loadViewerModel("hand", visual_color=[0.35, 0.35, 0.4, 1.0])
        tess = setup.obj.object_surface.tessellate(
            48, 96
        )  # a quarter of the contact model's vertices: smooth enough to see
        # Marked so that a turn shows: meridian stripes every 30 degrees of longitude, a
        # darker cap above the equator, the object's axes as a triad; translucent, so the
        # fingers behind it show.
        self.vis["object"].set_object(
            mg.TriangularMeshGeometry(tess.vertices, tess.triangles, color=object_colors(tess.vertices)),
            mg.MeshLambertMaterial(vertexColors=True, opacity=0.7, transparent=True),
        )
        radius = setup.object_radius
        self.vis["object/axes"].set_object(mg.triad(1.3 * radius))
        # The goal: the object at the task's goal pose, a green wireframe that stays.
        coarse = setup.obj.object_surface.tessellate(16, 32)
        self.vis["goal"].set_object(
            mg.TriangularMeshGeometry(coarse.vertices, coarse.triangles),
            mg.MeshBasicMaterial(color=GOAL, wireframe=True, opacity=0.5, transparent=True),
        )
        self.vis["goal"].set_transform(pin.SE3(plan.goal_rotation, plan.goal_position).homogeneous)
        self._tips = tips = np.array([hand.fingertip_positions(q) for q in plan.joints.q])
        # The start: the object where the plan takes it from, a grey wireframe that stays.
        ghost = setup.obj.object_surface.tessellate(10, 20)  # other lines than the red simulated object's
        self.vis["start"].set_object(
            mg.TriangularMeshGeometry(ghost.vertices, ghost.triangles),
            mg.MeshBasicMaterial(color=START, wireframe=True, opacity=0.35, transparent=True),
        )
        self.vis["start"].set_transform(pin.SE3(plan.trajectory.rotation[0], plan.trajectory.position[0]).homogeneous)
        self.executed: MeshcatVisualizer | None = None
        if simulated is not None:  # a coarse red wireframe: visible where it coincides with the planned object
            self.vis["simulated"].set_object(
                mg.TriangularMeshGeometry(coarse.vertices, coarse.triangles),
                mg.MeshBasicMaterial(color=SIMULATED, wireframe=True),
            )
            if getattr(simulated, "hand_q", None) is not None:  # the hand as MuJoCo moved it, translucent red
                self.executed = MeshcatVisualizer(hand.model, hand.collision_model, hand.visual_model)
                self.executed.initViewer(viewer=self.vis)
                self.executed.loadViewerModel("executed", visual_color=[0.84, 0.15, 0.16, 0.35])
        scale = setup.length_scale  # markers and camera distance follow the hand's size
        self._marker = max(0.035 * scale, 1.2 * max(hand.tip_radius(f.index) for f in hand.fingers))
        self._label = 0.3 * scale  # about 30 pixels at the default zoom
        for f in hand.fingers:
            i = f.index
            marker = mg.Sphere(self._marker)
            self.vis[f"markers/touch{i}"].set_object(marker, mg.MeshLambertMaterial(color=TOUCH))
            self.vis[f"markers/free{i}"].set_object(marker, mg.MeshLambertMaterial(color=FREE))
            self.vis[f"labels/f{i}"].set_object(_Label(str(i), self._label))
            path = tips[:, i - 1, :].T.astype(np.float32)
            self.vis[f"trails/f{i}"].set_object(mg.Line(mg.PointsGeometry(path), mg.LineBasicMaterial(color=TRAIL)))
        # Aim the camera at the object's mean position (the palm origin in the thesis task).
        centre = np.mean(plan.trajectory.position, axis=0)
        self.vis["/Cameras/default"].set_transform(pin.SE3(np.eye(3), centre).homogeneous)
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [4.5 * scale, 2.0 * scale, 1.5 * scale])
        self.frames = frame_indices(plan.trajectory.t, fps, speed)
        self._show(0, self.vis)

    def _poses(self, samples: Any) -> dict[str, tuple[FloatArray, FloatArray, FloatArray]]:
        """Every moving node's positions ``(K, 3)``, rotations ``(K, 3, 3)`` and scales ``(K, 3)`` at these samples.

        The hand's visuals as Pinocchio's `MeshcatVisualizer.display()` places them (their
        mesh scale included; a URDF has no plane or half-space, which it would also shift),
        the object (and the simulated one), and the fingertip markers: the touching or the
        free one shown (scale 1), the other hidden (scale 1e-6).
        """
        samples = np.asarray(samples, dtype=int)
        traj, q = self.plan.trajectory, self.plan.joints.q
        k = len(samples)
        out = _visual_poses(self.viz, q[samples])
        ones, still = np.ones((k, 3)), np.tile(np.eye(3), (k, 1, 1))
        out["object"] = (traj.position[samples], traj.rotation[samples], ones)
        sim = self.simulated
        if sim is not None:  # the MuJoCo object (and hand) at the same plan time since its release
            at = np.minimum(np.searchsorted(sim.plan_t, traj.t[samples] - traj.t[0]), len(sim.t) - 1)
            out["simulated"] = (sim.position[at], sim.rotation[at], ones)
            if self.executed is not None:
                out |= _visual_poses(self.executed, sim.hand_q[at])
        held = [stratum_fingers(traj.label[n]) for n in samples]
        for f in self.setup.hand.fingers:
            i = f.index
            touching = np.array([i in fingers for fingers in held])[:, None]
            shown, hidden = ones, np.full((k, 3), HIDDEN[0, 0])
            out[f"markers/touch{i}"] = (self._tips[samples, i - 1], still, np.where(touching, shown, hidden))
            out[f"markers/free{i}"] = (self._tips[samples, i - 1], still, np.where(touching, hidden, shown))
            # The finger's number beside its tip, away from the object's centre.
            tip = self._tips[samples, i - 1]
            away = tip - traj.position[samples]
            away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
            out[f"labels/f{i}"] = (tip + (self._marker + 0.6 * self._label) * away, still, ones)
        return out

    def _show(self, n: int, target: Any) -> None:
        """Pose everything at sample ``n`` in the viewer ``target``."""
        for name, (pos, rot, scale) in self._poses([n]).items():
            matrix = np.eye(4)
            matrix[:3, :3], matrix[:3, 3] = rot[0] * scale[0], pos[0]
            target[name].set_transform(matrix)

    def animation(self) -> Animation:
        """The plan as a meshcat animation (one frame per shown sample).

        A track of positions and one of quaternions a node that moves (a still one keeps the
        pose the scene gave it, and a still property gets no track); the markers also get a
        scale track (an animation keeps a transform's position and rotation, not its scale).
        """
        anim = Animation(default_framerate=self.fps)
        keys = list(range(len(self.frames)))
        for name, (pos, rot, scale) in self._poses(self.frames).items():
            values = {"position": pos, "quaternion": quaternions(rot)}
            if name.startswith("markers/"):
                values["scale"] = scale
            kinds = {"position": "vector3", "quaternion": "quaternion", "scale": "vector3"}
            tracks = {
                prop: AnimationTrack(prop, kinds[prop], keys, v.tolist())
                for prop, v in values.items()
                if np.ptp(v, axis=0).max() > 0.0  # a still one (a palm) keeps the pose of its first frame
            }
            if tracks:
                anim.clips[self.vis.path.append(name)] = AnimationClip(tracks, fps=self.fps)
        return anim

    def play(self) -> str:
        """Send the animation to the live viewer; returns its URL.

        Raises:
            InvalidInputError: the scene was made without a server.
        """
        if isinstance(self.vis.window, SceneWindow):
            raise InvalidInputError(
                "this scene has no meshcat server to play in: make it with PlaybackScene(..., server=True)", None
            )
        self.vis.set_animation(self.animation(), play=True, repetitions=1)
        return str(self.vis.url())

    def timeline(self) -> tuple[list[str], list[int]]:
        """The caption's phase text: the distinct texts and, per animation frame, which one."""
        traj = self.plan.trajectory
        texts: list[str] = []
        index: list[int] = []
        for n in self.frames:
            ph = traj.phases[traj.phase[n]] if traj.phases else None
            kind = "" if ph is None else f"{getattr(ph.kind, 'value', ph.kind)}"
            who = f" of finger {ph.finger}" if ph is not None and ph.finger else ""
            sub = f", subsegment {ph.subsegment}" if ph is not None else ""
            text = f"{kind} phase{who}{sub}; stratum {traj.label[n]}" if ph is not None else f"stratum {traj.label[n]}"
            if text not in texts:
                texts.append(text)
            index.append(texts.index(text))
        return texts, index

    def static_html(self, play: bool = False, heading: str | None = None) -> str:
        """A self-contained HTML page with the animation, a caption and playback controls.

        The caption says the current phase and stratum as the animation runs; its buttons
        play, pause and restart, and a menu sets the speed. The page's address can name a
        moment: ``page.html#at=0.5`` opens paused half-way through (``0`` to ``1``).
        ``heading`` (HTML) replaces the caption's task and verifier lines (what is shown
        is then no one plan: e.g. the pieces a closed loop ran).
        """
        self.vis.set_animation(self.animation(), play=play, repetitions=1)
        html = self.vis.static_html()
        planner, description, subsegments, ok, drift, final = _caption_facts(self.plan)
        sim = self.simulated
        sim_line = (
            ""
            if sim is None
            else f'<span style="color:#{SIMULATED:06x}">&#9633;</span> the object in MuJoCo (red wireframe)'
            f"{', and the hand (translucent red)' if self.executed is not None else ''}: "
            f"final orientation error {sim.final_orientation_error_deg:.2f} deg"
            f"{', dropped' if sim.dropped else ''}<br>"
        )
        texts, index = self.timeline()
        caption = (
            '<div id="fingerplan-caption" style="position:absolute;top:8px;left:8px;z-index:10;'
            'font:13px sans-serif;background:rgba(255,255,255,0.85);padding:6px 10px;border-radius:4px">'
            f"<b>{planner}</b><br>"
            + (
                heading + "<br>"
                if heading is not None
                else f"{description}; {subsegments} subsegments<br>verifier: {'PASS' if ok else 'FAIL'}, "
                f"contact slip {drift:.1e} m, final orientation error {final:.1e} rad<br>"
            )
            + f"{sim_line}"
            f'<span style="color:#{TOUCH:06x}">&#9679;</span> touching '
            f'<span style="color:#{FREE:06x}">&#9679;</span> free fingertip; '
            f'<span style="color:#{START:06x}">&#9633;</span> start and '
            f'<span style="color:#{GOAL:06x}">&#9633;</span> goal pose (grey and green wireframes); '
            "the numbers name the fingers<br>"
            f'<span id="fingerplan-phase" style="font-weight:bold">{texts[index[0]]}</span><br>'
            '<button id="fp-play">&#9654; play</button> <button id="fp-pause">&#10074;&#10074; pause</button> '
            '<button id="fp-reset">&#8634; restart</button> speed <select id="fp-speed">'
            + "".join(  # each choice named by how much faster than the plan's own time it plays
                f'<option value="{v}"{" selected" if v == 1 else ""}>{v * self.speed:g}x the plan\'s time</option>'
                for v in (0.25, 0.5, 1, 2, 4)
            )
            + "</select></div>"
        )
        script = _CONTROLS.replace("__TEXTS__", json.dumps(texts)).replace("__INDEX__", json.dumps(index))
        script = script.replace("__FPS__", repr(float(self.fps)))
        html = html.strip().replace("<body>", "<body>" + caption, 1)
        return html.replace("</body>", script + "</body>", 1) if "</body>" in html else html + script

    def close(self) -> None:
        """Stop the meshcat server this scene started."""
        for proc in (getattr(self.vis.window, "server_proc", None), self._server):
            if proc is not None:
                proc.kill()
                proc.wait()

    def __enter__(self) -> PlaybackScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _caption_facts(plan: Any) -> tuple[str, str, int, bool, float, float]:
    """Planner, task, subsegments, verdict, contact drift and final error of a plan or a loaded plan file."""
    if isinstance(plan, LoadedPlan):
        d, rep = plan.data, plan.data.get("report", {})
        return (
            str(d.get("planner", "")),
            str(d.get("task", {}).get("description", "")),
            int(d.get("subsegments", 0)),
            not rep.get("failures"),
            float(rep.get("max_contact_slip", np.nan)),
            float(rep.get("final_rotation_error", np.nan)),
        )
    rep = plan.report
    return (
        plan.planner,
        plan.task.description,
        plan.subsegments,
        rep.ok,
        rep.max_contact_slip,
        rep.final_rotation_error,
    )


def playback_html(
    plan: ManipulationPlan | LoadedPlan,
    setup: ManipulationSetup,
    fps: float = 30.0,
    speed: float = 2.0,
    play: bool = False,
    simulated: Any | None = None,
    heading: str | None = None,
) -> str:
    """The plan's playback as one self-contained HTML page (the text; `save_html()` writes it).

    With ``simulated`` (a [`SimulationReport`][fingerplan.sim.report.SimulationReport]), the object as
    MuJoCo moved it is shown beside the planned one, a red wireframe; ``heading`` as for
    `PlaybackScene.static_html()`.
    """
    with PlaybackScene(plan, setup, fps, speed, simulated, server=False) as scene:
        return scene.static_html(play, heading)


def save_html(
    plan: ManipulationPlan,
    setup: ManipulationSetup,
    path: str | os.PathLike[str],
    fps: float = 30.0,
    speed: float = 2.0,
    play: bool = False,
) -> Path:
    """Write the plan's playback as one self-contained HTML file (atomically)."""
    html = playback_html(plan, setup, fps, speed, play)

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(html)

    return atomic_write(path, write)
