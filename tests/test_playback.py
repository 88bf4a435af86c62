"""meshcat playback: the static HTML renders the egg and the hand in a real (headless) browser."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest
from matplotlib.image import imread

from fingerplan._batched import quaternions
from fingerplan.manipulation.planners import plan as make_plan
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.viz import _meshcat_server as meshcat_server
from fingerplan.viz.playback import frame_indices, playback_html, save_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def test_frame_indices_follow_time():
    t = np.linspace(0.0, 10.0, 501)
    idx = frame_indices(t, fps=10.0, speed=2.0)
    assert idx[0] == 0 and idx[-1] == 500
    assert len(idx) == 51  # 5 s of playback at 10 frames per second
    assert np.all(np.diff(idx) > 0)


@pytest.fixture(scope="module")
def planned():
    setup = ManipulationSetup()
    plan = make_plan(rotation_task([1, 1, 1], np.radians(6.0)), setup, "decomposed", PlannerSettings(dt=0.05))
    return plan, setup


@pytest.fixture(scope="module")
def html(planned, tmp_path_factory):
    plan, setup = planned
    return save_html(plan, setup, tmp_path_factory.mktemp("html") / "plan.html")


def _screenshot(page, tmp_path, at=None):
    """The page rendered by headless Chromium (RGB in [0, 1]), at a fraction ``at`` of its animation."""
    assert CHROMIUM is not None, "CI must install chromium (see .ci/run)"
    shot = tmp_path / f"shot{at}.png"
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tempfile.mkdtemp()}",
        "--window-size=800,600",
        "--virtual-time-budget=5000",
        f"--screenshot={shot}",
        page.as_uri() + ("" if at is None else f"#at={at}"),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=180)
    return imread(shot)[..., :3]


def _reddish(img):
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 0.5) & (r - g > 0.25) & (r - b > 0.25)


def test_batched_quaternions_are_pinocchios():
    # Shepperd's method on stacks of rotations: Pinocchio's quaternion (sign w >= 0), also
    # near half turns, where a component comes from a small difference.
    import pinocchio as pin

    rng = np.random.default_rng(5)
    axes = rng.normal(size=(300, 3))
    vecs = [rng.uniform(0.0, 3.1) * a / np.linalg.norm(a) for a in axes[:200]]
    vecs += [(np.pi - 1e-9) * a / np.linalg.norm(a) for a in axes[200:]] + [np.zeros(3)]
    rot = np.array([pin.exp3(v) for v in vecs])
    expected = []
    for r in rot:
        x, y, z, w = pin.Quaternion(r).coeffs()
        expected.append([x, y, z, w] if w >= 0.0 else [-x, -y, -z, -w])
    np.testing.assert_allclose(quaternions(rot), expected, rtol=0, atol=1e-14)


def test_the_animation_poses_the_hand_as_pinocchios_visualizer(planned):
    # The animation's tracks, built for all frames at once, against meshcat's own
    # per-frame recording of Pinocchio's MeshcatVisualizer.display() (its quaternions by
    # meshcat's eigen-decomposition) and of the object's pose.
    import pinocchio as pin
    from meshcat.animation import Animation

    from fingerplan.viz.playback import PlaybackScene

    plan, setup = planned
    traj = plan.trajectory
    scene = PlaybackScene(plan, setup, server=False)
    anim = scene.animation()
    reference = Animation(default_framerate=scene.fps)
    try:
        for k, n in enumerate(int(n) for n in scene.frames):
            with reference.at_frame(scene.vis, k) as frame:
                scene.viz.viewer = frame
                scene.viz.display(plan.joints.q[n])
                frame["object"].set_transform(pin.SE3(traj.rotation[n], traj.position[n]).homogeneous)
    finally:
        scene.viz.viewer = scene.vis
    assert len(reference.clips) > 10 and len(scene.frames) > 10
    still = 0
    for path, clip in reference.clips.items():
        for prop in ("position", "quaternion"):
            values = np.array(clip.tracks[prop].values)
            ours = anim.clips[path].tracks.get(prop) if path in anim.clips else None
            if ours is None:  # a node that does not move keeps the pose the scene gave it, with no track
                still += 1
                assert np.ptp(values, axis=0).max() == 0.0, path.lower()
                matrix = _node_matrix(scene, path)
                pose = matrix[:3, 3] if prop == "position" else quaternions(matrix[None, :3, :3])[0]
                np.testing.assert_allclose(pose, values[0], rtol=0, atol=1e-12)
                continue
            assert ours.frames == clip.tracks[prop].frames, path.lower()
            np.testing.assert_allclose(ours.values, values, rtol=0, atol=1e-12)
    assert still >= 4  # the thesis hand's four finger bases stand still


def _node_matrix(scene, path):
    """The transform the scene set on node ``path`` (unpacked from its command)."""
    import msgpack
    from meshcat.servers.tree import find_node

    node = find_node(scene.vis.window.tree, [p for p in path.lower().split("/") if p])
    return np.array(msgpack.unpackb(node.transform)["matrix"]).reshape(4, 4).T


def test_scene_commands_pack_to_meshcats_bytes():
    # The page's scene is packed with msgpack (C): byte for byte what meshcat's umsgpack
    # makes, for every command of a real plan's scene (objects, meshes, transforms).
    import umsgpack

    from fingerplan.viz import _scene_window as playback

    sent = []
    record = playback.SceneWindow.send
    setup = ManipulationSetup()
    plan = make_plan(rotation_task([0, 0, 1], np.radians(2.0)), setup, "decomposed", PlannerSettings(dt=0.1))
    try:
        playback.SceneWindow.send = lambda self, command: (sent.append(command.lower()), record(self, command))[1]
        playback_html(plan, setup)
    finally:
        playback.SceneWindow.send = record
    assert len(sent) > 20
    assert all(playback.pack(c) == umsgpack.packb(c) for c in sent)


def test_the_animation_shows_which_fingertips_touch(planned):
    # The markers: at every frame the touching fingers' "touch" marker is full size and
    # their "free" one shrunk away, the lifted fingers' the other way round (a scale track:
    # meshcat's animation frames keep no scale from a transform).
    from fingerplan.model.contacts import stratum_fingers
    from fingerplan.viz.playback import PlaybackScene

    plan, setup = planned
    scene = PlaybackScene(plan, setup, server=False)
    anim = scene.animation()
    scales = {}
    for path, clip in anim.clips.items():
        name = path.entries[-1]
        if name.startswith(("touch", "free")):
            track = clip.tracks["scale"]
            scales[name] = dict(zip(track.frames, (v[0] for v in track.values)))
    lifted_somewhere = False
    for k, n in enumerate(scene.frames):
        touching = stratum_fingers(plan.trajectory.label[int(n)])
        lifted_somewhere |= len(touching) < setup.hand.num_fingers
        for f in setup.hand.fingers:
            shown, hidden = ("touch", "free") if f.index in touching else ("free", "touch")
            assert scales[f"{shown}{f.index}"][k] == 1.0 and scales[f"{hidden}{f.index}"][k] < 1e-5
    assert lifted_somewhere


def test_static_html_is_self_contained(html):
    text = html.read_text()
    assert text.startswith("<!DOCTYPE html>")
    assert "fingerplan-caption" in text and "verifier: PASS" in text
    assert "http://" not in text.split("fingerplan-caption")[1][:2000]  # no remote resources in the caption
    assert len(text) > 100_000  # the meshcat viewer and the scene are inlined


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="no chromium here (CI installs it)")
def test_headless_browser_renders_the_scene(html, tmp_path):
    img = _screenshot(html, tmp_path)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    # The egg: warm (beige with brown stripes, translucent over the blue), in the middle of the picture.
    egg = (r > 0.2) & (r - b > 0.05)
    # The hand: dark grey links.
    links = (np.abs(r - g) < 0.05) & (np.abs(g - b) < 0.06) & (r < 0.35)
    assert egg.mean() > 0.03, egg.mean()
    assert links.mean() > 0.002, links.mean()
    assert egg[200:400, 330:470].mean() > 0.5
    assert egg[:150].mean() < 0.01 and egg[450:].mean() < 0.01  # sky and floor are not


def test_the_simulated_object_is_in_the_page(planned, tmp_path):
    from fingerplan.sim import simulate_plan

    plan, setup = planned
    report = simulate_plan(plan, setup)
    page = tmp_path / "sim.html"
    page.write_text(playback_html(plan, setup, simulated=report), encoding="utf-8")
    text = page.read_text()
    assert "the object in MuJoCo (red wireframe), and the hand (translucent red): final orientation error" in text
    assert f"{report.final_orientation_error_deg:.2f} deg" in text
    if CHROMIUM is None and not os.environ.get("CI"):
        return
    # In the browser: the red wireframe over the egg (none on the plain page).
    with_sim = _reddish(_screenshot(page, tmp_path))
    plain = tmp_path / "plain.html"
    plain.write_text(playback_html(plan, setup), encoding="utf-8")
    without = _reddish(_screenshot(plain, tmp_path))
    assert with_sim[150:450, 250:550].mean() > 0.01 > without[150:450, 250:550].mean()


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="no chromium here (CI installs it)")
def test_the_turn_and_the_phase_show_as_the_playback_runs(planned, html, tmp_path):
    start, middle, end = (_screenshot(html, tmp_path, at) for at in (0, 0.5, 1))
    scene = (slice(150, 450), slice(250, 550))  # the object, in the middle of the picture
    caption = (slice(72, 90), slice(10, 480))  # the phase line

    def moved(a, b, where):
        return float(np.abs(a[where] - b[where]).mean())

    # The striped object turns (6 degrees): the frames differ where it is ...
    assert moved(start, middle, scene) > 0.002 and moved(start, end, scene) > 0.005, (
        moved(start, middle, scene),
        moved(start, end, scene),
    )
    # ... and the caption names another phase.
    assert moved(start, middle, caption) > 0.01
    # At each moment the four fingers' numbers show, drawn over the scene (a dark grey disc,
    # unlit, so exactly #333333; where they are is checked on the animation's tracks), and the
    # plain page without them has none.
    centres = [_label_discs(img) for img in (start, middle, end)]
    assert [len(c) for c in centres] == [4, 4, 4], centres
    from fingerplan.viz.playback import PlaybackScene

    with PlaybackScene(*planned, server=False) as unlabelled:
        unlabelled.vis["labels"].delete()
        page = tmp_path / "unlabelled.html"
        page.write_text(unlabelled.static_html(), encoding="utf-8")
    assert _label_discs(_screenshot(page, tmp_path, 0)) == []
    text = html.read_text()
    assert 'id="fingerplan-phase"' in text and "fp-speed" in text


def _label_discs(img):
    """Centres (row, column) of the finger-number discs in a screenshot, left to right."""
    from scipy import ndimage

    disc = np.all(np.abs(img - 0.2) < 0.012, axis=-1)
    labels, n = ndimage.label(disc)
    sizes = ndimage.sum(disc, labels, range(1, n + 1))
    big = [k + 1 for k in range(n) if sizes[k] >= 60]
    return sorted(ndimage.center_of_mass(disc, labels, big), key=lambda c: c[1])


def test_the_labels_ghost_and_markers_follow_the_plan(planned):
    # Each finger's number beside its fingertip, away from the object's centre; the start
    # pose's ghost where the plan starts; markers as large as the hand's tips.
    import msgpack

    from fingerplan.viz.playback import PlaybackScene

    plan, setup = planned
    scene = PlaybackScene(plan, setup, server=False)
    anim = scene.animation()
    traj, hand = plan.trajectory, setup.hand
    frames = scene.frames
    for f in hand.fingers:
        label = np.array(anim.clips[scene.vis.path.append(f"labels/f{f.index}")].tracks["position"].values)
        tips = np.array([hand.fingertip_positions(plan.joints.q[n])[f.index - 1] for n in frames])
        offset = label - tips
        away = tips - traj.position[frames]
        cosine = np.sum(offset * away, axis=1) / np.linalg.norm(offset, axis=1) / np.linalg.norm(away, axis=1)
        np.testing.assert_allclose(cosine, 1.0, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(offset, axis=1), scene._marker + 0.6 * scene._label, rtol=1e-9)
    start = _node_matrix(scene, scene.vis.path.append("start"))
    np.testing.assert_allclose(start[:3, :3], traj.rotation[0], atol=1e-12)
    np.testing.assert_allclose(start[:3, 3], traj.position[0], atol=1e-12)
    assert scene._marker >= max(hand.tip_radius(f.index) for f in hand.fingers)
    # The page's animation is packed in 32-bit floats: each value within float32 round-off.
    from meshcat.servers.tree import find_node

    scene.vis.set_animation(anim, play=False)
    packed = msgpack.unpackb(find_node(scene.vis.window.tree, []).animation)
    rounded = 0
    for clip in packed["animations"]:
        ours = anim.clips[next(p for p in anim.clips if p.lower() == clip["path"])]
        for track in clip["clip"]["tracks"]:
            want = np.array(ours.tracks[track["name"][1:]].values, dtype=float)
            got = np.array([k["value"] for k in track["keys"]], dtype=float)
            np.testing.assert_allclose(got, want, rtol=2e-7, atol=1e-12)
            rounded += int(np.count_nonzero(got != want))
    assert rounded > 1000  # really 32-bit


def test_the_page_is_written_without_a_server(planned, monkeypatch):
    import meshcat.visualizer

    from fingerplan.errors import InvalidInputError
    from fingerplan.viz.playback import PlaybackScene

    def no_server(*args, **kwargs):
        raise AssertionError("a meshcat server was started")

    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess", no_server)
    monkeypatch.setattr(meshcat_server, "start", no_server)
    plan, setup = planned
    page = playback_html(plan, setup)
    assert page.startswith("<!DOCTYPE html>") and "viewer.handle_command_bytearray" in page
    with PlaybackScene(plan, setup, server=False) as scene, pytest.raises(InvalidInputError, match="no meshcat server"):
        scene.play()


def test_the_live_server_listens_on_the_loopback_interface_only(planned):
    """`fingerplan view`'s meshcat server: its web and ZeroMQ sockets on 127.0.0.1 (meshcat's own binds every
    interface), serving the viewer page; closed with the scene."""
    import urllib.request

    import psutil

    from fingerplan.viz.playback import PlaybackScene

    plan, setup = planned
    with PlaybackScene(plan, setup) as scene:
        url = scene.play()
        server = psutil.Process(scene._server.pid)
        listening = {c.laddr for c in server.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN}
        with urllib.request.urlopen(url, timeout=30) as page:
            assert page.status == 200 and b"meshcat" in page.read().lower()
    assert len(listening) >= 2 and {a.ip for a in listening} == {"127.0.0.1"}, listening
    assert url.startswith("http://127.0.0.1:")
    assert not psutil.pid_exists(server.pid) or server.status() == psutil.STATUS_ZOMBIE
