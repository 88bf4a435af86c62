"""The fingerplan command: exit codes, one-line errors, no partial output."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import fingerplan as fp
from fingerplan.cli import EXIT_FAILED, EXIT_INPUT, EXIT_OK, EXIT_PLANNING, main

FAST = ["--angle", "2", "--rate", "20"]


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "plan.json"
    assert main(["plan", "--planner", "decomposed", "--out", str(path), *FAST]) == EXIT_OK
    return path


def test_plan_and_verify(plan_file, capsys):
    assert main(["verify", str(plan_file), "--json"]) == EXIT_OK
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["max_contact_slip"] <= 1e-9


def test_an_edited_plan_fails_verification(plan_file, tmp_path, capsys):
    data = json.loads(plan_file.read_text())
    data["samples"]["q"][len(data["samples"]["q"]) // 2][1] += 1e-4
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(data))
    assert main(["verify", str(edited)]) == EXIT_FAILED
    assert "slips" in capsys.readouterr().out


def test_bad_input_gives_one_line_errors(tmp_path, capsys):
    not_a_plan = tmp_path / "x.json"
    not_a_plan.write_text('{"hello": 1}')
    assert main(["verify", str(not_a_plan)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a fingerplan plan" in err
    assert main(["verify", str(tmp_path / "missing.json")]) == EXIT_INPUT
    assert main(["verify", str(tmp_path / "plan.csv")]) == EXIT_INPUT  # an export for controllers
    assert "verify the plan's JSON export" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["plan", "--planner", "teleport", "--out", "p.json"])
    assert info.value.code == 2
    with pytest.raises(SystemExit):
        main(["plan", "--angle", "nan", "--out", "p.json"])
    with pytest.raises(SystemExit):
        main(["plan", "--height", "inf", "--out", "p.json"])
    with pytest.raises(SystemExit):
        main(["plan", "--contacts", "magic", "--out", "p.json"])
    with pytest.raises(SystemExit):  # fewer than one sample a unit of flow time
        main(["plan", "--rate", "0.5", "--out", "p.json"])
    # A half turn about (1, 1, 1) with the egg at the palm origin: it reaches finger 1's base.
    args = ["plan", "--angle", "180", "--contacts", "selected", "--out", str(tmp_path / "p.json")]
    assert main(args) == EXIT_PLANNING
    assert "finger 1" in capsys.readouterr().err
    assert main(["plan", "--out", str(tmp_path / "p.txt"), *FAST]) == EXIT_INPUT
    # Inputs that would hang or crash deep inside: refused at once, named.
    for args, why in [
        (["plan", "--object", "superquadric:1,1,1,1e9"], "exponent must be an even integer in 2..100"),
        (["sweep", "--random", "1", "--workers", "1000"], "workers must be 1.."),
        (["sweep", "--random", "1", "--scheduler", "not a url"], "a scheduler address is like tcp://host:8786"),
        (["sweep", "--random", "1", "--scheduler", "http://host:8786"], "a scheduler address is like"),
    ]:
        assert main([*args, "--out", str(tmp_path / ("p.json" if args[0] == "plan" else "sweep"))]) == EXIT_INPUT
        assert why in capsys.readouterr().err
    # A 60 mm ball on the thesis' 1 m hand: refused before planning, saying by how much.
    assert main(["plan", "--object", "sphere:0.03", "--out", str(tmp_path / "p.json"), *FAST]) == EXIT_INPUT
    assert "is 33 times smaller than this hand" in capsys.readouterr().err
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert main(["plan", "--out", str(blocked / "p.json"), *FAST]) == EXIT_INPUT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "x.json"]


def test_demo_writes_everything_or_nothing(tmp_path, capsys):
    out = tmp_path / "demo"
    args = ["demo", "--out", str(out), "--planner", "semi", "--no-html", "--no-real-size", "--mu", "0.7", *FAST]
    assert main(args) == EXIT_OK
    assert "(summary.json, figures, plans)" in capsys.readouterr().out
    assert fp.load_plan(out / "plan_semi.json").setup().stability.mu == 0.7
    summary = json.loads((out / "summary.json").read_text())
    semi = summary["plans"]["semi"]
    assert semi["verified"] is True
    # The physical figures, each within its limit (the margin at least 1 x the disturbance).
    assert semi["min_force_closure_margin"] >= 1.0 and semi["max_torque_over_effort"] <= 1.0
    assert semi["max_speed_over_limit"] <= 1.0 and semi["max_acceleration_over_limit"] <= 1.0
    assert semi["max_speed_at_phase_boundaries_rad_s"] == 0.0
    per_phase = [st["max_speed_over_limit"] for st in semi["stability"]]
    assert max(per_phase) == pytest.approx(semi["max_speed_over_limit"], rel=1e-12)
    assert sorted(p.name for p in out.iterdir()) == [
        "clearances_semi.png",
        "figure_4_10_semi.png",
        "figure_4_11_semi.png",
        "figure_4_7_semi.png",
        "physics_semi.png",
        "plan_semi.json",
        "summary.json",
    ]
    failed = tmp_path / "failed"
    assert (
        main(["demo", "--out", str(failed), "--planner", "stratified", "--angle", "60", "--contacts", "thesis",
              "--no-html"])
        == EXIT_PLANNING
    )  # fmt: skip
    err = capsys.readouterr().err
    assert "finger 3" in err and err.rstrip().endswith("try --contacts auto")  # the thesis rule failed
    assert not failed.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_hostile_plan_files_and_unexpected_errors_give_one_line(tmp_path, capsys, monkeypatch):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    huge = tmp_path / "huge.json"
    huge.write_text("1" * 1_000_000)
    for path in (deep, huge):
        assert main(["verify", str(path)]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "cannot read a plan" in err
    # A bug (here: a planner that raises a plain Python error) is one line and exit 4 ...
    import fingerplan.cli as cli

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(cli, "run_demo", broken)
    assert main(["demo", "--out", str(tmp_path / "d"), *FAST]) == cli.EXIT_BUG
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ZeroDivisionError: boom" in err and "--debug" in err
    # ... with its traceback under --debug; Ctrl-C is exit 130 and one line.
    with pytest.raises(ZeroDivisionError):
        main(["--debug", "demo", "--out", str(tmp_path / "d"), *FAST])

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "run_demo", interrupted)
    assert main(["demo", "--out", str(tmp_path / "d"), *FAST]) == cli.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "fingerplan: interrupted\n"


def test_unusable_output_paths_are_refused_before_planning(tmp_path, capsys, monkeypatch):
    import fingerplan.cli as cli

    def no_planning(*args):
        raise AssertionError("planning started")

    monkeypatch.setattr(cli, "planner_named", no_planning)
    blocked = tmp_path / "file"
    blocked.write_text("keep")
    good = tmp_path / "plan.json"
    folder = tmp_path / "d.json"
    folder.mkdir()
    for args in (
        ["--out", str(good), "--html", str(blocked / "p.html")],  # the page under a file
        ["--out", str(blocked / "sub" / "p.json")],
        ["--out", str(folder), "--html", str(tmp_path / "p.html")],
    ):
        code = main(["plan", *args, *FAST])
        assert code == EXIT_INPUT
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("which is a file" in err or "is a folder" in err)
    assert main(["demo", "--out", str(blocked), *FAST]) == EXIT_INPUT  # a folder's name that is a file's
    assert "lies under" in capsys.readouterr().err
    if Path("/proc/self").is_dir():  # a folder that permissions call writable (for root) but takes no file
        assert main(["plan", "--out", "/proc/plan.json", *FAST]) == EXIT_INPUT
        assert "no file can be made in '/proc'" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", "file"] and blocked.read_text() == "keep"


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/task"), reason="reads child processes from /proc")
def test_view_closes_its_server_on_sigterm(tmp_path):
    # The live playback starts a meshcat server process; SIGTERM must end both, as Ctrl-C does.
    import os
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "fingerplan.cli", "view", "--planner", "semi", "--angle", "2", "--rate", "20"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        line = proc.stdout.readline()
        assert line.startswith("open ") and "Ctrl-C to stop" in line
        children_file = f"/proc/{proc.pid}/task/{proc.pid}/children"
        children = [int(c) for c in open(children_file).read().split()]
        assert children, "the meshcat server runs as a child process"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
        deadline = time.time() + 10
        alive = children
        while alive and time.time() < deadline:
            alive = []
            for pid in children:
                try:
                    os.kill(pid, 0)
                    alive.append(pid)
                except ProcessLookupError:
                    pass
            time.sleep(0.2)
        assert not alive, f"server processes {alive} outlived the command"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_identical_runs_write_identical_plan_files(plan_file, tmp_path):
    again = tmp_path / "again.json"
    assert main(["plan", "--planner", "decomposed", "--out", str(again), *FAST]) == EXIT_OK
    assert again.read_bytes() == plan_file.read_bytes()


def test_objects_from_the_command_line(tmp_path, capsys):
    # A mesh file the test writes, planned and verified again from the plan file alone.
    import trimesh

    stl = tmp_path / "ball.stl"
    trimesh.creation.icosphere(3, 1.0).export(stl)
    out = tmp_path / "ball.json"
    args = ["plan", "--object", str(stl), "--position", "0", "0", "0.1", "--out", str(out), *FAST]
    assert main(args) == EXIT_OK
    assert json.loads(out.read_text())["setup"]["object"]["surface"]["kind"] == "mesh"
    assert main(["verify", str(out)]) == EXIT_OK
    assert "coal stratum mismatches  0" in capsys.readouterr().out
    # Bad objects: one line, exit 2, nothing written.
    for bad in (["--object", "blob"], ["--object", str(tmp_path / "none.stl")], ["--object", "sphere:1,2"]):
        assert main(["plan", *bad, "--out", str(tmp_path / "bad.json"), *FAST]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("fingerplan: error:")
    torus = tmp_path / "torus.stl"
    trimesh.creation.torus(1.0, 0.3).export(torus)
    assert main(["plan", "--object", str(torus), "--out", str(tmp_path / "bad.json"), *FAST]) == EXIT_INPUT
    assert "not convex" in capsys.readouterr().err
    assert not (tmp_path / "bad.json").exists()
    with pytest.raises(SystemExit):  # one place or the other
        main(["plan", "--height", "0.1", "--position", "0", "0", "0", "--out", "p.json"])


def test_a_failing_page_leaves_the_old_plan_file(plan_file, tmp_path, monkeypatch, capsys):
    # Both outputs are written together: if the page cannot be written after the plan,
    # the plan file is what it was before the run.
    import fingerplan._io as io
    import fingerplan.viz.playback as playback

    out = tmp_path / "plan.json"
    out.write_text("the previous plan")
    real = io.atomic_write

    def page_fails(path, write):
        if str(path).endswith(".html"):
            raise OSError("disk full")
        return real(path, write)

    monkeypatch.setattr(io, "atomic_write", page_fails)
    monkeypatch.setattr(playback, "playback_html", lambda plan, setup, **kw: "<html></html>")
    assert main(["plan", "--out", str(out), "--html", str(tmp_path / "p.html"), *FAST]) == EXIT_INPUT
    assert "disk full" in capsys.readouterr().err
    assert out.read_text() == "the previous plan" and not (tmp_path / "p.html").exists()
    fresh = tmp_path / "fresh.json"
    assert main(["plan", "--out", str(fresh), "--html", str(tmp_path / "p.html"), *FAST]) == EXIT_INPUT
    assert not fresh.exists()


def test_plan_play_makes_the_page_start_playing(tmp_path):
    pages = {}
    for flag in ([], ["--play"]):
        page = tmp_path / f"p{len(flag)}.html"
        assert main(["plan", "--out", str(tmp_path / f"p{len(flag)}.json"), "--html", str(page), *flag, *FAST]) == 0
        pages[bool(flag)] = page.read_text()
    # The page's animation command (base64 msgpack, as meshcat packs it) says whether to play.
    import base64
    import re

    import msgpack

    def animation_options(page):
        for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page):
            command = msgpack.unpackb(base64.b64decode(blob), raw=False, strict_map_key=False)
            if command.get("type") == "set_animation":
                return command["options"]
        raise AssertionError("no animation in the page")

    assert animation_options(pages[True])["play"] is True
    assert animation_options(pages[False])["play"] is False


def test_every_option_has_help_and_says_its_default():
    import argparse

    from fingerplan.cli_options import build_parser

    missing = []
    for action in build_parser()._actions:
        if not isinstance(action, argparse._SubParsersAction):
            continue
        for name, sub in action.choices.items():
            for opt in sub._actions:
                if opt.dest == "help":
                    continue
                text = opt.help or ""
                needs_default = opt.default not in (None, False) and not opt.required
                if not text or (needs_default and "default" not in text):
                    missing.append((name, opt.option_strings or opt.dest))
    assert missing == []


def test_an_object_out_of_reach_is_refused_up_front_in_the_users_words(tmp_path, capsys):
    import fingerplan as fp
    from fingerplan.errors import OutOfReachError

    assert main(["plan", "--out", str(tmp_path / "p.json"), "--height", "4", *FAST]) == EXIT_PLANNING
    err = capsys.readouterr().err
    assert "out of the finger's reach" in err and "2.845 m from the finger's base" in err
    assert "reaches 2.030 m" in err and "--contacts selected" not in err  # no contact rule helps
    assert not (tmp_path / "p.json").exists()
    # The API raises the named error before any contact is chosen, for either contact rule.
    task = fp.rotation_task((1, 1, 1), 0.1, position=(0.0, 0.0, 4.0))
    with pytest.raises(OutOfReachError, match="finger 1"):
        fp.plan(task, settings=fp.PlannerSettings(contacts=fp.SelectedContacts()))


def test_plan_a_target_pose_and_a_regrasp_from_json_files(tmp_path, capsys):
    import math

    import pinocchio as pin

    half = math.radians(2.5)
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"rotation": [0.0, 0.0, math.sin(half), math.cos(half)]}))
    out = tmp_path / "pose_plan.json"
    assert main(["plan", "--pose", str(pose), "--out", str(out), "--rate", "20"]) == EXIT_OK
    goal = np.array(json.loads(out.read_text())["task"]["goal_rotation"])
    assert np.allclose(goal, pin.utils.rotate("z", math.radians(5.0)), atol=1e-12)
    regrasp = tmp_path / "regrasp.json"
    regrasp.write_text(json.dumps({"contacts": "auto", "shift": 0.2}))
    out = tmp_path / "regrasp_plan.json"
    assert main(["plan", "--regrasp", str(regrasp), "--out", str(out), "--rate", "20"]) == EXIT_OK
    data = json.loads(out.read_text())
    assert data["task"]["description"] == "regrasp"
    assert np.allclose(data["task"]["goal_rotation"], np.eye(3))
    tips = np.array(data["samples"]["fingertips_palm"])
    assert np.all(np.linalg.norm(tips[-1] - tips[0], axis=1) >= 0.2 - 1e-9)  # every finger moved by the shift
    # Files that say nothing usable: exit 2 with the option and the file named.
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    assert main(["plan", "--pose", str(bad), "--out", str(tmp_path / "x.json")]) == EXIT_INPUT
    assert "--pose" in capsys.readouterr().err
    bad.write_text('{"position": [0, 0, 0]}')
    assert main(["plan", "--pose", str(bad), "--out", str(tmp_path / "x.json")]) == EXIT_INPUT
    assert 'has no "rotation"' in capsys.readouterr().err
    assert main(["plan", "--regrasp", str(bad), "--out", str(tmp_path / "x.json")]) == EXIT_INPUT
    assert 'has no "contacts"' in capsys.readouterr().err
    for keep, said in (([7], "fingers 1 to 4, got [7]"), ([1, 2, 3, 4], "names every finger"), ("4", "a list")):
        bad.write_text(json.dumps({"contacts": "auto", "keep": keep}))
        assert main(["plan", "--regrasp", str(bad), "--out", str(tmp_path / "x.json")]) == EXIT_INPUT
        err = capsys.readouterr().err
        assert "--regrasp: keep" in err and said in err and "Traceback" not in err
    assert not (tmp_path / "x.json").exists()
    with pytest.raises(SystemExit):  # argparse: one goal at a time
        main(["plan", "--pose", str(pose), "--regrasp", str(regrasp), "--out", str(tmp_path / "x.json")])


def test_physical_settings_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "p.json"
    physics = ["--mu", "0.8", "--mass", "2", "--max-force", "60", "--disturbance", "1.5", "--tip-radius", "0.02"]
    assert main(["plan", "--out", str(out), "--json", *physics, *FAST]) == EXIT_OK
    summary = json.loads(capsys.readouterr().out)
    loaded = fp.load_plan(out)
    setup = loaded.setup()
    spec = setup.stability
    assert (spec.mu, spec.mass, spec.max_force, spec.disturbance_force) == (0.8, 2.0, 60.0, 1.5)
    assert spec.disturbance_torque == pytest.approx(1.5 * setup.object_radius)
    assert spec.weight_norm == pytest.approx(2.0 * 9.81)
    assert setup.hand.tip_radius(1) == 0.02
    assert summary["max_contact_force_N"] <= 60.0
    # The touching fingertip centres ride the egg 20 mm out: 10 mm inside the surface that
    # 30 mm tips would ride.
    pose = pin.SE3(loaded.trajectory.rotation[0], loaded.trajectory.position[0])
    thirty = fp.ManipulationSetup().model
    assert np.allclose(setup.model.fingertip_distances(loaded.joints.q[0], pose), 0.0, atol=1e-9)
    assert np.allclose(thirty.fingertip_distances(loaded.joints.q[0], pose), -0.01, atol=1e-9)
    assert main(["verify", str(out)]) == EXIT_OK
    capsys.readouterr()
    # Friction no grasp of the egg can hold with: a named planning error, no file.
    assert main(["plan", "--out", str(tmp_path / "low.json"), "--mu", "0.05", *FAST]) == EXIT_PLANNING
    err = capsys.readouterr().err
    assert "cannot hold the object" in err and "with any one finger lifted, at this pose, from mu" in err
    assert "(--mu)" in err
    assert not (tmp_path / "low.json").exists()
    for bad in (["--mu", "-1"], ["--mass", "0"], ["--tip-radius", "0"], ["--disturbance", "nan"]):
        with pytest.raises(SystemExit) as info:
            main(["plan", "--out", str(tmp_path / "bad.json"), *bad])
        assert info.value.code == 2


def test_ctrl_c_at_any_moment_is_one_line_and_exit_130(tmp_path):
    """SIGINT while the command imports its libraries, parses, or plans: one line on stderr, exit 130."""
    import shutil
    import signal
    import subprocess
    import time

    from terminal import as_from_a_terminal

    command = shutil.which("fingerplan")
    assert command is not None, "the console script is installed with the package"
    for delay in (0.3, 1.0, 2.0, 4.0):
        proc = subprocess.Popen(
            [command, "plan", "--angle", "30", "--out", str(tmp_path / "p.json")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=as_from_a_terminal,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert (proc.returncode, err) == (130, "fingerplan: interrupted\n"), (delay, err[-2000:])
    assert not (tmp_path / "p.json").exists()


def test_progress_where_stderr_is_no_terminal_is_plain_lines_with_the_time_left_and_quiet_is_silent(
    tmp_path, capsys, monkeypatch
):
    import fingerplan._progress as progress

    monkeypatch.setattr(progress, "PROGRESS_INTERVAL", 0.0)  # a line at every update (10 s apart by default)
    assert main(["plan", "--out", str(tmp_path / "p.json"), *FAST]) == EXIT_OK
    lines = capsys.readouterr().err.splitlines()
    assert lines and all(line.startswith("fingerplan: decomposed: ") for line in lines), lines
    assert any(re.search(r"subsegments \d+/\d+, \d+ s, about \d+ s left$", line) for line in lines), lines
    assert main(["plan", "--quiet", "--out", str(tmp_path / "q.json"), *FAST]) == EXIT_OK
    assert capsys.readouterr().err == ""
    sweep = ["sweep", "--random", "2", "--angles", "2", "--rate", "10", "--workers", "1"]
    assert main([*sweep, "--out", str(tmp_path / "s1")]) == EXIT_OK
    assert re.fullmatch(r"(sweep: [12]/2 \S+ verified \(\d+\.\d s\)\n){2}", capsys.readouterr().err)
    assert main([*sweep, "--quiet", "--out", str(tmp_path / "s2")]) == EXIT_OK
    assert capsys.readouterr().err == ""


def test_explain_writes_every_candidate_tried_and_why_when_no_grasp_is_found(tmp_path, capsys):
    # Friction far too low: contact selection finds admissible contacts for every finger but
    # no combination that holds. --explain writes each candidate with its outcome, the
    # combinations by failure, the best margin found and a suggestion naming --mu.
    why = tmp_path / "why.json"
    code = main(["plan", "--mu", "0.15", "--angle", "20", "--out", str(tmp_path / "p.json"), "--explain", str(why)])
    assert code == 3 and not (tmp_path / "p.json").exists()
    assert "what was tried and why it failed" in capsys.readouterr().err
    record = json.loads(why.read_text())
    assert (tmp_path / "why.png").stat().st_size > 10_000
    assert record["error"] == "GraspUnreachableError" and record["fingers_without_contact"] == []
    failed = record["combinations_failed"]
    assert failed["with one finger lifted, the others cannot hold the object"] == record["combinations_tried"] > 0
    for f in record["fingers"]:
        outcomes = [c["outcome"] for c in f["candidates"]]
        assert outcomes.count("admissible") == f["admissible_drawn"] > 0
        assert {o: outcomes.count(o) for o in set(outcomes) - {"admissible"}} == f["rejected"]
        assert f["grid_points_allowed"] > 0
    best = record["best_combination"]
    assert best["margin"] < 1.0 and len(best["contacts_uv"]) == 4
    # The friction the diagnosis names holds every three of those contacts (checked anew), and
    # the set-up's does not; the lowest friction of the first combinations is at most that, and advised.
    import itertools

    import fingerplan.manipulation.holding as holding
    from fingerplan.manipulation.physical import PhysicalSettings, hand_scene

    needed = float(re.search(r"at this pose, from mu ([0-9.]+)", best["diagnosis"]).group(1))
    uv, pose = np.array(best["contacts_uv"]), record["object_pose"]
    for mu, holds in ((needed + 0.01, True), (0.15, False)):
        setup = hand_scene("thesis", PhysicalSettings(mu=mu))[0]
        held = []
        for s in itertools.combinations(range(4), 3):
            fitted = np.column_stack([uv[list(s)], np.zeros(3)])
            fingers = [i + 1 for i in s]
            held.append(holding.grasp_holds(setup, pose["rotation"], pose["position"], fitted, fingers=fingers))
        assert all(held) is holds, (mu, held)
    lowest = best["lowest_friction"]["mu"]
    assert 0.15 < lowest <= needed and f"--mu {lowest:.2f}" in record["suggestion"]
    # A bad --explain path is refused before planning.
    assert main(["plan", "--out", str(tmp_path / "q.json"), "--explain", str(tmp_path / "why.txt")]) == 2


def test_an_import_that_ctrl_c_stopped_counts_as_interrupted():
    # A compiled module's import stopped by Ctrl-C raises ImportError from the
    # KeyboardInterrupt (highspy's does): one line, exit 130, as any Ctrl-C.
    from fingerplan.errors import caused_by_interrupt

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as stop:
            raise ImportError("initialization failed") from stop
    except ImportError as exc:
        assert caused_by_interrupt(exc)
    assert not caused_by_interrupt(ImportError("no module named x"))
    loop = ValueError("a")
    loop.__context__ = ValueError("b")
    loop.__context__.__context__ = loop  # a cycle ends the walk
    assert not caused_by_interrupt(loop)


def test_progress_after_a_plan_backs_up_counts_again_and_estimates_from_the_new_pace(capsys, monkeypatch):
    # The time left comes from the pace of the subsegments (10 s each at first): the stages
    # within one (the contact search, the transform's samples) are shown but change nothing.
    # A plan that backs up reports its subsegments from the first again: the line says which
    # try it is, and the pace is the retry's (2 s a subsegment), not the first try's. Another
    # planner named (the demo's next) counts from its own start, as a first try.
    import fingerplan._progress as progress

    clock = iter([0.0, 5.0, 10.0, 15.0, 18.0, 20.0, 30.0, 31.0, 32.0, 100.0, 101.0, 110.0])
    monkeypatch.setattr(progress, "_clock", lambda: next(clock))
    monkeypatch.setattr(progress, "PROGRESS_INTERVAL", 0.0)
    with progress.progress_bar("decomposed", None) as (name, context):
        for stage, done, total in [
            ("contacts", 0, 10),
            ("subsegments", 1, 10),
            ("transform", 50, 100),
            ("contacts", 1, 10),
            ("subsegments", 2, 10),
            ("subsegments", 3, 10),
            ("contacts", 0, 10),  # the fourth subsegment failed: planned again from the start
            ("subsegments", 1, 10),
            ("verifying", 1, 4),
            ("verifying", 2, 4),
        ]:
            context.report(stage, done, total)
        name("semi")
        context.report("subsegments", 1, 10)
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "fingerplan: decomposed: contacts 0/10, 5 s",
        "fingerplan: decomposed: subsegments 1/10, 10 s, about 90 s left",
        "fingerplan: decomposed: transform 50/100, 15 s, about 135 s left",
        "fingerplan: decomposed: contacts 1/10, 18 s, about 162 s left",
        "fingerplan: decomposed: subsegments 2/10, 20 s, about 80 s left",
        "fingerplan: decomposed: subsegments 3/10, 30 s, about 70 s left",
        "fingerplan: decomposed: contacts 0/10 (try 2), 31 s",
        "fingerplan: decomposed: subsegments 1/10 (try 2), 32 s, about 18 s left",
        "fingerplan: decomposed: verifying 1/4, 100 s, about 204 s left",
        "fingerplan: decomposed: verifying 2/4, 101 s, about 69 s left",
        "fingerplan: semi: subsegments 1/10, 110 s, about 81 s left",  # 9 s since the last report
    ]


def test_a_ctrl_c_that_a_library_swallows_still_stops_the_plan_and_nothing_is_written(tmp_path, monkeypatch, capsys):
    """A library that runs code in ``except BaseException`` swallows the KeyboardInterrupt; the plan stops anyway."""
    import os
    import signal
    import time

    from fingerplan.manipulation import pipeline

    original = pipeline.initial_state

    def swallowing(*args, **kwargs):
        try:  # what a library's `except BaseException: pass` around our Ctrl-C does
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
        except BaseException:  # the point of the test
            pass
        return original(*args, **kwargs)

    monkeypatch.setattr(pipeline, "initial_state", swallowing)
    out = tmp_path / "p.json"
    assert main(["plan", "--out", str(out), *FAST]) == 130
    assert capsys.readouterr().err.endswith("fingerplan: interrupted\n") and not out.exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the command's handler is gone
    monkeypatch.setattr(pipeline, "initial_state", original)
    assert main(["plan", "--out", str(out), *FAST]) == EXIT_OK  # and the next command runs as usual
