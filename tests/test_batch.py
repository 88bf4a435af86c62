"""Sweeps: tasks as plain data, Dask workers that die, resumed runs, the CLI."""

from __future__ import annotations

import filecmp
import json
import os
import pickle
import signal

import pytest

from fingerplan.batch import TaskSpec, load_tasks, plan_many, random_tasks, write_tasks
from fingerplan.cli import EXIT_INPUT, EXIT_OK, main
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.physical import PhysicalSettings

SMALL = {"angles": (2.0, 3.0), "rate_hz": 10.0}


def test_task_specs_are_plain_data(tmp_path):
    specs = random_tasks(3, seed=4, planners=("decomposed", "semi"), **SMALL)
    assert len(specs) == 6 and len({s.name for s in specs}) == 6
    assert pickle.loads(pickle.dumps(specs)) == specs
    write_tasks(specs, tmp_path / "tasks.jsonl")
    assert load_tasks(tmp_path / "tasks.jsonl") == specs
    assert random_tasks(3, seed=4, planners=("decomposed", "semi"), **SMALL) == specs  # seeded


def test_bad_tasks_are_refused_with_their_line(tmp_path):
    path = tmp_path / "tasks.jsonl"
    good = json.dumps(TaskSpec("a", (1.0, 0.0, 0.0), 10.0).to_dict())
    for bad, why in [
        ('{"name": "b", "axis": [1, 0], "angle_deg": 5}', "3 finite"),
        ('{"name": "b", "axis": [1, 0, 0], "angle_deg": 5, "colour": 1}', "unknown"),
        ('{"name": "../b", "axis": [1, 0, 0], "angle_deg": 5}', "letters"),
        ('{"name": "b", "axis": [1, 0, 0], "angle_deg": 5, "planner": "teleport"}', "planner"),
        ("[1, 2", "not JSON"),
    ]:
        path.write_text(good + "\n" + bad + "\n")
        with pytest.raises(InvalidInputError, match="line 2") as err:
            load_tasks(path)
        assert why in str(err.value)
    spec = TaskSpec("a", (1.0, 0.0, 0.0), 10.0)
    with pytest.raises(InvalidInputError, match="unique"):
        plan_many([spec, spec], tmp_path / "out", workers=1, progress=False)


def test_task_specs_carry_physical_settings(tmp_path):
    from fingerplan.batch import _setup
    from fingerplan.manipulation.setup import ManipulationSetup

    specs = random_tasks(2, seed=1, physics=PhysicalSettings(mu=0.7, mass=0.5, tip_radius=0.025), **SMALL)
    write_tasks(specs, tmp_path / "tasks.jsonl")
    assert load_tasks(tmp_path / "tasks.jsonl") == specs
    setup, _ = _setup(specs[0].setup, specs[0].physics, None)
    assert (setup.stability.mu, setup.stability.mass, setup.hand.tip_radius(1)) == (0.7, 0.5, 0.025)
    assert setup.stability.max_force == pytest.approx(5 * 0.5 * 9.81)  # the default bound, for this mass
    # On a stated set-up: its hand stays, its friction changes.
    own = json.dumps(ManipulationSetup().spec())
    task = TaskSpec("own", (1.0, 0.0, 0.0), 5.0, setup=own, physics=PhysicalSettings(mu=0.9))
    assert _setup(task.setup, task.physics, None)[0].stability.mu == 0.9
    assert TaskSpec.from_dict(task.to_dict()) == task and task.to_dict()["mu"] == 0.9
    # A named hand: its own object, centre and gravity, the stated gravity on top of them.
    g = (0.0, -9.81, 0.0)
    task = TaskSpec("hand", (0.0, 0.0, 1.0), 5.0, hand="thesis", physics=PhysicalSettings(gravity=g))
    assert TaskSpec.from_dict(json.loads(json.dumps(task.to_dict()))) == task
    setup, centre = _setup(task.setup, task.physics, task.hand)
    assert setup.stability.gravity == g and centre == (0.0, 0.0, 0.0) and setup.stability.mass == 1.0
    for bad, why in [
        ({"mu": -1.0}, "mu"),
        ({"mass": "heavy"}, "mass must be a number"),
        ({"tip_radius": 0.0}, "tip_radius"),
        ({"tip_radius": 0.02, "setup": own}, "its own hand"),
        ({"tip_radius": 0.02, "hand": "allegro-right"}, "its own hand"),
        ({"hand": "shadow"}, "unknown hand 'shadow'"),
        ({"hand": "thesis", "setup": own}, "a hand or a set-up, not both"),
        ({"gravity": [0.0, -9.81]}, "gravity must be 3 numbers"),
    ]:
        with pytest.raises(InvalidInputError, match=why) as err:
            TaskSpec.from_dict({"name": "b", "axis": [1, 0, 0], "angle_deg": 5, **bad})
        assert "task 'b'" in str(err.value) or "task b" in str(err.value)


def test_an_interrupted_sweep_resumes_with_only_the_rest(tmp_path):
    specs = random_tasks(4, seed=2, **SMALL)
    seen = []

    def stop_after_two(result):
        seen.append(result.name)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        plan_many(specs, tmp_path, workers=1, progress=stop_after_two)
    assert sorted(p.stem for p in (tmp_path / "results").glob("*.json")) == sorted(seen)
    first = {n: (tmp_path / "results" / f"{n}.json").stat().st_mtime_ns for n in seen}
    again = []
    results = plan_many(specs, tmp_path, workers=1, progress=lambda r: again.append(r.name))
    assert sorted(again) == sorted(s.name for s in specs if s.name not in seen)
    assert [r.name for r in results] == [s.name for s in specs]
    assert all(r.verified for r in results), [r.message for r in results]
    assert {n: (tmp_path / "results" / f"{n}.json").stat().st_mtime_ns for n in seen} == first
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    assert len(rows) == 1 + len(specs) and rows[0].startswith("name,status")
    assert (tmp_path / "summary.png").stat().st_size > 0


@pytest.mark.slow
def test_a_killed_worker_loses_no_task_and_plans_match_a_serial_run(tmp_path):
    from dask.distributed import Client, LocalCluster

    specs = random_tasks(6, seed=5, **SMALL)
    serial = plan_many(specs, tmp_path / "serial", workers=1, progress=False)
    assert all(r.verified for r in serial), [r.message for r in serial]
    killed = []
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        victim = sorted(pids.values())[0]

        def kill_one_worker(result):
            if not killed:  # the first result is in: the other worker is busy with its task
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        results = plan_many(specs, tmp_path / "dask", client=client, progress=kill_one_worker)
        assert victim not in client.run(os.getpid).values()  # that worker was replaced
    assert killed
    assert [r.name for r in results] == [s.name for s in specs]
    assert all(r.verified for r in results), [r.message for r in results]
    for a, b in zip(serial, results):
        assert filecmp.cmp(tmp_path / "serial" / a.plan_file, tmp_path / "dask" / b.plan_file, shallow=False)


def test_sweep_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--random", "2", "--angles", "2", "--rate", "10", "--workers", "1", "--out", str(out)]
    assert main(args) == EXIT_OK
    assert "2 of 2 tasks verified" in capsys.readouterr().out
    assert len(list((out / "plans").glob("*.json"))) == 2
    assert main(["sweep", "--random", "2", "--workers", "0", "--out", str(out)]) == EXIT_INPUT
    assert main(["sweep", "--tasks", str(tmp_path / "none.jsonl"), "--out", str(out)]) == EXIT_INPUT
    assert capsys.readouterr().err.count("\n") == 2
    # The physical flags: on random tasks, and refused beside a task file (which states its own).
    lean = tmp_path / "lean"
    args = ["sweep", "--random", "1", "--angles", "2", "--rate", "10", "--workers", "1", "--mu", "0.9", "--out"]
    assert main([*args, str(lean)]) == EXIT_OK
    (result,) = [json.loads(p.read_text()) for p in (lean / "results").glob("*.json")]
    assert result["task"]["mu"] == 0.9
    assert main(["sweep", "--tasks", str(tmp_path / "none.jsonl"), "--mu", "0.9", "--out", str(out)]) == EXIT_INPUT
    assert "per task" in capsys.readouterr().err
