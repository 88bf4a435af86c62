"""Exported plans edited by hand: every kind of tampering fails ``fingerplan verify`` (exit 1), naming where."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fingerplan.cli import EXIT_FAILED, EXIT_INPUT, EXIT_OK, main

# Arrays of the samples that deleting a sample must cut together.
SAMPLE_KEYS = (
    "t",
    "q",
    "qd",
    "qdd",
    "object_position",
    "object_quaternion_xyzw",
    "fingertips_palm",
    "stratum",
    "phase",
)


@pytest.fixture(scope="module")
def plan_data(tmp_path_factory):
    """A 2 degree decomposed plan (it relocates every finger) as the JSON document."""
    path = tmp_path_factory.mktemp("tamper") / "plan.json"
    assert main(["plan", "--planner", "decomposed", "--angle", "2", "--rate", "20", "--out", str(path)]) == EXIT_OK
    return json.loads(path.read_text())


def _verify(data, tmp_path, capsys):
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(data))
    code = main(["verify", str(path)])
    return code, capsys.readouterr().out


def _move(data):
    """The samples of the second move phase, its finger, and that finger's joint columns."""
    phases = data["phases"]
    k = [i for i, p in enumerate(phases) if p["kind"] == "move"][1]
    idx = [n for n, p in enumerate(data["samples"]["phase"]) if p == k]
    finger = phases[k]["finger"]
    names = data["joint_names"]
    cols = [j for j, name in enumerate(names) if name.startswith(f"f{finger}_")]
    return idx, finger, cols


def test_the_untouched_plan_passes(plan_data, tmp_path, capsys):
    code, out = _verify(plan_data, tmp_path, capsys)
    assert code == EXIT_OK, out


def _edit_mid_move(plan_data, key, column, delta):
    """A copy of the plan with ``key`` (q or qd) of one joint changed in the middle of a free move."""
    data = json.loads(json.dumps(plan_data))
    idx, finger, cols = _move(data)
    n = idx[len(idx) // 2]
    data["samples"][key][n][cols[column]] += delta
    return data, n, finger


def test_a_free_fingers_joint_moved_on_one_sample(plan_data, tmp_path, capsys):
    data, n, finger = _edit_mid_move(plan_data, "q", 1, 0.2)
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED
    assert f"of finger {finger}" in out and (f"sample {n}" in out or f"sample {n + 1}" in out)
    assert "acceleration" in out or "disagree" in out


def test_time_stamps_scaled_down(plan_data, tmp_path, capsys):
    data = json.loads(json.dumps(plan_data))
    data["samples"]["t"] = [1e-3 * t for t in data["samples"]["t"]]
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and "joint speed" in out and "> limit 2 rad/s at sample" in out


def test_time_stamps_reversed(plan_data, tmp_path, capsys):
    data = json.loads(json.dumps(plan_data))
    data["samples"]["t"] = data["samples"]["t"][::-1]
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and "not strictly increasing: sample 1" in out


def test_a_time_stamp_that_is_not_a_number(plan_data, tmp_path, capsys):
    data = json.loads(json.dumps(plan_data))
    data["samples"]["t"][7] = float("nan")
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and "time stamp of sample 7 is nan" in out


def test_the_interior_samples_of_a_free_move_deleted(plan_data, tmp_path, capsys):
    # The samples of the lift and the move go: the fingertip jumps from its contact to the
    # end of the move, a lift height away, and nothing between was checked.
    data = json.loads(json.dumps(plan_data))
    idx, finger, _ = _move(data)
    lift = [n for n, p in enumerate(data["samples"]["phase"]) if p == data["samples"]["phase"][idx[0]] - 1]
    assert data["phases"][data["samples"]["phase"][lift[0]]]["kind"] == "lift"
    drop = set(lift) | set(idx[:-1])
    for key in SAMPLE_KEYS:
        data["samples"][key] = [v for n, v in enumerate(data["samples"][key]) if n not in drop]
    code, out = _verify(data, tmp_path, capsys)
    first = min(drop)
    assert code == EXIT_FAILED and f"finger {finger}'s tip jumps" in out and f"at sample {first}" in out


def test_a_negative_phase_index(plan_data, tmp_path, capsys):
    data = json.loads(json.dumps(plan_data))
    data["samples"]["phase"][5] = -1
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and "sample 5 has phase index -1" in out


def test_stored_velocities_edited(plan_data, tmp_path, capsys):
    data, _, finger = _edit_mid_move(plan_data, "qd", 0, 0.5)
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and "disagree" in out and f"of finger {finger}" in out


def test_a_phase_boundary_not_at_rest(plan_data, tmp_path, capsys):
    data = json.loads(json.dumps(plan_data))
    idx, _, cols = _move(data)
    boundary = idx[-1]
    data["samples"]["qd"][boundary][cols[0]] = 1e-3
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and "not at rest at a phase boundary" in out and f"sample {boundary}" in out


def test_a_label_that_is_not_its_phases(plan_data, tmp_path, capsys):
    data = json.loads(json.dumps(plan_data))
    idx, _, _ = _move(data)
    data["samples"]["stratum"][idx[1]] = "S12"
    code, out = _verify(data, tmp_path, capsys)
    assert code == EXIT_FAILED and f"sample {idx[1]} is labelled S12" in out


def test_the_plan_records_its_time_law(plan_data):
    t = np.array(plan_data["samples"]["t"])
    qd = np.array(plan_data["samples"]["qd"])
    phase = np.array(plan_data["samples"]["phase"])
    assert np.all(np.diff(t) > 0)
    ends = np.flatnonzero(np.diff(phase) != 0)
    assert np.all(qd[ends] == 0.0) and np.all(qd[0] == 0.0) and np.all(qd[-1] == 0.0)
    assert np.abs(qd).max() > 0.0


def test_a_plan_is_checked_in_the_world_the_user_names(plan_data, tmp_path, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_data))
    # The world it was made for, named: nothing differs, it passes.
    assert main(["verify", str(path), "--hand", "thesis", "--object", "egg"]) == EXIT_OK
    assert "made for" not in capsys.readouterr().out
    # More friction than it was made for: it still holds, and the difference is said first.
    assert main(["verify", str(path), "--mu", "0.9"]) == EXIT_OK
    assert capsys.readouterr().out.startswith("mu                       made for 0.5, checked at 0.9\n")
    # Far less friction, or gravity the other way at three times the mass: it fails there.
    assert main(["verify", str(path), "--mu", "0.05"]) == EXIT_FAILED
    assert "cannot hold the object" in capsys.readouterr().out
    assert main(["verify", str(path), "--gravity", "0,0,9.81", "--mass", "3"]) == EXIT_FAILED
    out = capsys.readouterr().out
    assert "gravity                  made for 0, 0, -9.81, checked at 0, 0, 9.81" in out and "FAIL" in out
    # Another object than the plan's: its fingertips are off that surface.
    assert main(["verify", str(path), "--hand", "thesis", "--object", "sphere"]) == EXIT_FAILED
    out = capsys.readouterr().out
    assert "object                   made for egg" in out and "off the surface" in out
    # Flags that mean nothing here, or nothing without their companion: refused, named.
    for flags, why in [
        (["--tip-radius", "0.02"], "--tip-radius sets a hand to plan with"),
        (["--scale", "2"], "--scale and --convex-hull size the object of --object"),
        (["--tips", "f1_tip"], "--tips and --package-dir belong to the hand file of --hand"),
    ]:
        assert main(["verify", str(path), *flags]) == EXIT_INPUT
        assert why in capsys.readouterr().err


def test_a_plan_that_fails_its_verification_is_not_replayed(plan_data, tmp_path, capsys):
    data, _, _ = _edit_mid_move(plan_data, "q", 1, 0.2)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(data))
    assert main(["simulate", str(path), "--out", str(tmp_path / "sim")]) == EXIT_FAILED
    captured = capsys.readouterr()
    assert "not replayed: the plan fails verification" in captured.err and "FAIL" in captured.out
    assert not (tmp_path / "sim").exists()


def test_verify_says_what_the_file_assumes_and_strict_refuses_what_is_implausible(plan_data, tmp_path, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_data))
    assert main(["verify", str(path), "--strict"]) == EXIT_OK
    assert "mu 0.5, mass 1 kg, gravity 9.81 m/s^2" in capsys.readouterr().out
    # Self-consistent edits: friction 5 and doubled gravity pass against the file alone ...
    data = json.loads(json.dumps(plan_data))
    data["setup"]["stability"] |= {"mu": 5.0, "gravity": [0.0, 0.0, -19.62]}
    path.write_text(json.dumps(data))
    assert main(["verify", str(path)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "warning: gravity 19.6 m/s^2 is not the Earth's" in out and "warning: mu 5 is above 2" in out
    # ... and fail with --strict, or in the user's world.
    assert main(["verify", str(path), "--strict"]) == EXIT_FAILED
    assert "verdict (--strict)       FAIL" in capsys.readouterr().out
    assert main(["verify", str(path), "--strict", "--json"]) == EXIT_FAILED  # still one JSON document
    assert "mu 5 is above 2" in " ".join(json.loads(capsys.readouterr().out)["strict_failures"])
    assert main(["verify", str(path), "--mu", "0.5", "--gravity", "0,0,-9.81"]) == EXIT_OK  # it holds at 0.5 too
    assert "mu                       made for 5, checked at 0.5" in capsys.readouterr().out


def test_times_halved_with_consistent_rates_and_a_raised_limit_fail_in_the_file_and_in_the_world(
    plan_data, tmp_path, capsys
):
    """Twice as fast (velocities doubled, accelerations quadrupled, every sample consistent) and the file's
    acceleration limit raised tenfold: fails against the file (its limits are not the set-up's) and in the
    user's world, naming the acceleration."""
    data = json.loads(json.dumps(plan_data))
    s = data["samples"]
    s["t"] = (np.array(s["t"]) / 2).tolist()
    s["qd"] = (np.array(s["qd"]) * 2).tolist()
    s["qdd"] = (np.array(s["qdd"]) * 4).tolist()
    data["limits"]["joint_acceleration"]["max_acceleration"] *= 10
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(data))
    assert main(["verify", str(path)]) == EXIT_FAILED
    out = capsys.readouterr().out
    assert "joint_acceleration.max_acceleration: the file says 50.0, the set-up 5.0" in out
    assert main(["verify", str(path), "--hand", "thesis", "--mu", "0.5"]) == EXIT_FAILED
    assert "joint acceleration" in capsys.readouterr().out


def test_an_edited_rehashed_hand_or_closure_switched_off_is_caught(plan_data, tmp_path, capsys):
    """A plan file whose embedded hand was edited (finger 1's first link 1 m -> 1.1 m) and re-hashed fails its own
    verification and is not replayed; with closure switched off and no disturbance it passes against the file,
    but verify says so, and --strict (or the defaults' world) does not take it."""
    import hashlib

    data = json.loads(json.dumps(plan_data))
    hand = data["setup"]["hand"]
    old = '<parent link="f1_link1"/><child link="f1_link2"/>\n    <origin xyz="0 0 1"'
    assert old in hand["urdf"]
    hand["urdf"] = hand["urdf"].replace(old, old.replace('xyz="0 0 1"', 'xyz="0 0 1.1"'))
    hand["urdf_sha256"] = hashlib.sha256(hand["urdf"].encode("utf-8")).hexdigest()
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    assert main(["verify", str(path)]) == EXIT_FAILED
    assert "FAIL" in capsys.readouterr().out
    assert main(["simulate", str(path), "--out", str(tmp_path / "sim")]) == EXIT_FAILED
    assert "not replayed: the plan fails verification" in capsys.readouterr().err
    assert not (tmp_path / "sim").exists()
    assert main(["verify", str(path), "--hand", "thesis"]) == EXIT_OK  # its joints on the real hand: it holds
    assert "hand                     made for SHA-256" in capsys.readouterr().out
    # Closure off, no disturbance: the file alone passes, saying what it assumed; --strict refuses it.
    data = json.loads(json.dumps(plan_data))
    data["setup"]["stability"] |= {"require_closure": False, "disturbance_force": 0.0, "disturbance_torque": 0.0}
    path.write_text(json.dumps(data))
    assert main(["verify", str(path)]) == EXIT_OK
    assert "closure required: False" in capsys.readouterr().out
    assert main(["verify", str(path), "--strict"]) == EXIT_FAILED
    capsys.readouterr()
