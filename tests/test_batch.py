"""Sweeps: tasks as plain data, Dask workers that die, resumed runs, the CLI."""

from __future__ import annotations

import filecmp
import json
import os
import pickle
import re
import signal
import subprocess
import sys
import time

import pytest
from terminal import as_from_a_terminal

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
def test_killed_workers_lose_no_task_recompute_none_and_plans_match_a_serial_run(tmp_path):
    from dask.distributed import Client, LocalCluster

    specs = random_tasks(6, seed=5, **SMALL)
    serial = plan_many(specs, tmp_path / "serial", workers=1, progress=False)
    assert all(r.verified for r in serial), [r.message for r in serial]
    killed = []
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
        Client(cluster) as client,
    ):
        pids = sorted(client.run(os.getpid).values())
        seen = []

        def kill_the_workers(result):
            # Two results are in, computed on these workers (which hold them unless released),
            # and tasks are running on them: kill both; their nannies start new ones.
            seen.append(result.name)
            if len(seen) == 2:
                for pid in pids:
                    os.kill(pid, signal.SIGKILL)
                killed.extend(pids)

        results = plan_many(specs, tmp_path / "dask", client=client, progress=kill_the_workers)
        assert not set(pids) & set(client.run(os.getpid).values())  # those workers were replaced
        # Each task reached memory once: a result stored (and released) before the kill was not recomputed.
        keys = [f"task-{s.name}" for s in specs]
        finished = client.run_on_scheduler(
            lambda dask_scheduler: [t[0] for t in dask_scheduler.story(*keys) if t[2] == "memory"]
        )
        assert sorted(finished) == sorted(keys), finished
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


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start_cluster(port: int, workers: int = 2) -> list[subprocess.Popen]:
    """A real scheduler and worker processes on the loopback interface (the ``dask`` command line)."""
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            **quiet,
        )
    ]
    procs += [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "dask",
                "worker",
                address,
                "--nthreads",
                "1",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
            ],
            **quiet,
        )
        for _ in range(workers)
    ]
    return procs


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.kill()
        p.wait(timeout=30)


def _rows(out) -> list[list[str]]:
    """summary.csv without its times (the column ``seconds``)."""
    lines = [line.split(",") for line in (out / "summary.csv").read_text().splitlines()]
    drop = lines[0].index("seconds")
    return [row[:drop] + row[drop + 1 :] for row in lines]


@pytest.mark.slow
def test_a_lost_scheduler_leaves_a_sweep_that_a_resume_completes(tmp_path):
    """Kill the scheduler mid-sweep: exit 5 and no result for the unfinished tasks; a resume on a new cluster
    completes them, summary.csv as a clean run's and the plans byte for byte."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    out = tmp_path / "sweep"
    command = [
        sys.executable,
        "-c",
        "from fingerplan.cli import main; raise SystemExit(main())",
        "sweep",
        "--random",
        "6",
        "--seed",
        "3",
        "--angles",
        "2",
        "3",
        "--rate",
        "10",
        "--scheduler",
        address,
        "--out",
        str(out),
        "--quiet",
    ]
    cluster = _start_cluster(port)
    try:
        sweep = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 300
        while not list((out / "results").glob("*.json")) and time.monotonic() < deadline and sweep.poll() is None:
            time.sleep(0.2)
        assert list((out / "results").glob("*.json")), sweep.communicate()
        cluster[0].kill()  # the scheduler
        _, err = sweep.communicate(timeout=300)
    finally:
        _stop(cluster)
    assert sweep.returncode == 5, err
    assert err.count("\n") == 1 and "run the same sweep again" in err, err
    stored = [json.loads(p.read_text()) for p in (out / "results").glob("*.json")]
    assert 1 <= len(stored) < 6 and all(r["status"] == "verified" for r in stored), stored
    assert not (out / "summary.csv").exists()
    # A resume on a new cluster finishes the rest; the outcome is a clean serial run's.
    cluster = _start_cluster(port)
    try:
        again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    finally:
        _stop(cluster)
    assert again.returncode == 0, again.stderr
    clean = tmp_path / "clean"
    assert main([*command[3 : command.index("--scheduler")], "--workers", "1", "--out", str(clean)]) == EXIT_OK
    assert _rows(out) == _rows(clean)
    for plan in (clean / "plans").glob("*.json"):
        assert filecmp.cmp(plan, out / "plans" / plan.name, shallow=False)


def test_a_sweep_names_an_unreachable_scheduler_and_writes_no_result(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--random", "1", "--angles", "2", "--scheduler", f"tcp://127.0.0.1:{_free_port()}"]
    assert main([*args, "--out", str(out)]) == 5
    err = capsys.readouterr().err
    assert "cannot reach the scheduler at tcp://127.0.0.1:" in err and err.count("\n") == 1
    assert not out.exists()  # nothing made, not even the folder


def test_an_unexpected_task_error_is_a_result_without_dask_as_with_it(tmp_path, monkeypatch):
    """``--workers 1`` records a task's unexpected exception as the result ``error`` and goes on, as Dask does."""
    import fingerplan.batch as batch

    specs = random_tasks(2, seed=1, **SMALL)
    real = batch.compute_task

    def broken(spec):
        if spec.name == specs[0].name:
            raise RuntimeError("a bug in the planner")
        return real(spec)

    monkeypatch.setattr(batch, "compute_task", broken)
    results = plan_many(specs, tmp_path, workers=1, progress=False)
    assert [r.status for r in results] == ["error", "verified"]
    assert results[0].message == "RuntimeError: a bug in the planner"
    assert (tmp_path / "summary.csv").exists()


@pytest.mark.slow
def test_a_local_sweep_listens_on_the_loopback_interface_only(tmp_path):
    """The local cluster's scheduler and workers (their listening sockets) are not reachable from other machines."""
    import psutil

    listening: set[str] = set()

    def look(result):
        for proc in [psutil.Process(), *psutil.Process().children(recursive=True)]:
            for c in proc.net_connections(kind="inet"):
                if c.status == psutil.CONN_LISTEN:
                    listening.add(c.laddr.ip)

    results = plan_many(random_tasks(2, seed=1, **SMALL), tmp_path, workers=2, progress=look)
    assert all(r.verified for r in results)
    assert listening and listening <= {"127.0.0.1"}, listening


def test_task_files_take_pose_tasks_and_regrasps_and_are_checked_whole_at_load(tmp_path):
    """A pose task and a regrasp run from a task file; a task its set-up cannot take is refused at load, by line."""
    import numpy as np

    from fingerplan.manipulation.contact_rules import AUTO_CONTACTS, regrasp_targets
    from fingerplan.manipulation.setup import ManipulationSetup

    new = regrasp_targets(ManipulationSetup(), AUTO_CONTACTS, np.eye(3), np.zeros(3), 0.2).fitted[:, :2]
    pose = TaskSpec("move", (0.0, 0.0, 1.0), 3.0, goal_position=(0.02, 0.0, 0.0), rate_hz=10.0)
    regrasp = TaskSpec("regrasp", (0.0, 0.0, 1.0), 0.0, final_contacts=tuple(map(tuple, new)), rate_hz=10.0, keep=(2,))
    path = tmp_path / "tasks.jsonl"
    write_tasks([pose, regrasp], path)
    loaded = load_tasks(path)
    assert loaded == [pose, regrasp]
    results = plan_many(loaded, tmp_path / "out", workers=1, progress=False)
    assert [r.status for r in results] == ["verified", "verified"], [r.message for r in results]
    moved, held = (json.loads((tmp_path / "out" / r.plan_file).read_text()) for r in results)
    assert np.allclose(moved["samples"]["object_position"][-1], [0.02, 0.0, 0.0], atol=1e-9)
    assert held["task"]["description"] == "regrasp" and np.allclose(held["task"]["final_contacts"], new)
    assert held["task"]["keep"] == [2]  # finger 2 keeps its contact: its fingertip does not move
    tips = np.array(held["samples"]["fingertips_palm"])
    assert np.max(np.linalg.norm(tips[:, 1] - tips[0, 1], axis=1)) < 1e-9 < np.linalg.norm(tips[-1, 0] - tips[0, 0])
    # Checked at load, before any task runs: the set-up is built and the task made on it.
    for bad, why in [
        ({"final_contacts": [[0.1, 0.2]] * 3}, "line 1: task x: 3 final_contacts for a hand of 4 fingers"),
        ({"angle_deg": 0.0}, "nothing to do"),
        ({"setup": "{}"}, "line 1:"),
        ({"keep": [1]}, "line 1: task x: keep is for a regrasp"),
        ({"angle_deg": 0.0, "final_contacts": [[0.1, 0.2]] * 4, "keep": [5]}, "keep must name distinct fingers 1 to 4"),
    ]:
        path.write_text(json.dumps({"name": "x", "axis": [0, 0, 1], "angle_deg": 5.0} | bad) + "\n")
        with pytest.raises(InvalidInputError, match=re.escape(why)):
            load_tasks(path)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "code", "line"), [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_ctrl_c_or_sigterm_stop_a_local_sweep_in_one_line(tmp_path, sig, code, line):
    """Ctrl-C (to the whole process group, as a terminal sends it) or SIGTERM mid-sweep on a local cluster: one
    line, exit 130 or 143, the finished tasks' results kept, no worker process left."""
    import psutil

    out = tmp_path / "sweep"
    command = [sys.executable, "-c", "from fingerplan.cli import main; raise SystemExit(main())", "sweep"]
    args = ["--random", "60", "--angles", "3", "--rate", "10", "--workers", "2", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(
        [*command, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=as_from_a_terminal,
    )
    deadline = time.monotonic() + 300
    while len(list((out / "results").glob("*.json"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers, "a local cluster runs worker processes"
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert (proc.returncode, err) == (code, f"fingerplan: {line}\n")
    stored = [json.loads(p.read_text()) for p in (out / "results").glob("*.json")]
    assert 2 <= len(stored) < 60 and all(r["status"] == "verified" for r in stored)
    _, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive, alive


def test_a_tasks_own_os_error_is_its_result_on_dask_too(tmp_path, monkeypatch):
    """A task that raises OSError or TimeoutError itself has the result ``error`` (it is not a lost cluster)."""
    from dask.distributed import Client, LocalCluster

    import fingerplan.batch as batch

    specs = random_tasks(3, seed=1, **SMALL)
    real = batch.compute_task
    raised = {specs[0].name: FileNotFoundError("no such file: x"), specs[1].name: TimeoutError("the task's own")}

    def flaky(spec):
        if spec.name in raised:
            raise raised[spec.name]
        return real(spec)

    monkeypatch.setattr(batch, "compute_task", flaky)
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster, Client(cluster) as client:
        results = plan_many(specs, tmp_path, client=client, progress=False)
    assert [r.status for r in results] == ["error", "error", "verified"]
    assert results[0].message == "FileNotFoundError: no such file: x"
