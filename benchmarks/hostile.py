"""The project's own hostile-input run: bad inputs of every command and API entry point.

Each case runs in a subprocess of its own, in a fresh folder, with a time limit
(``--timeout``, default 60 s) and an address-space limit (``--memory``, default 4 GiB), and
passes when it ends as the project promises:

* a command: exit 2 (bad input) with one line on stderr and no traceback, within
  ``--budget`` seconds (default 5, the process's start and imports included), nothing
  written in its folder;
* an API call: a named error (a subclass of ``FingerplanError``) with its message, within
  the budget.

Prints a line per case and a table, writes the JSON (``--out``); exits 1 if a case fails.
``--quick`` runs the subset CI runs (each case once, the slow set-ups left out).

Run: python benchmarks/hostile.py [--quick] [--out benchmarks/hostile.json]
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)

COMMAND = shutil.which("fingerplan") or "fingerplan"


@dataclass(frozen=True)
class Case:
    """A bad input: a command line (``args``) or a Python snippet (``code``) run in a fresh folder."""

    name: str
    args: tuple[str, ...] = ()
    code: str = ""
    prepare: str = ""  # a snippet that makes the folder's inputs first (not timed)
    quick: bool = True


_PLAN = (
    "import subprocess, shutil; subprocess.run([shutil.which('fingerplan'), 'plan', '--angle', '2', '--rate', '10', "
    "'--out', 'in/plan.json'], check=True, capture_output=True)"
)
_FILE = "import pathlib; pathlib.Path('in').mkdir(); pathlib.Path('in/file').write_text('x')"
_BIG_MESH = (
    "import pathlib, trimesh; pathlib.Path('in').mkdir(); "
    "trimesh.creation.icosphere(subdivisions=9).export('in/big.stl')"  # 5.2 million triangles
)
_BAD_TASKS = (
    "import pathlib; pathlib.Path('in').mkdir(); pathlib.Path('in/t.jsonl').write_text("
    '\'{"name": "a", "axis": [0, 0, 1], "angle_deg": 5}\\n{"name": "b", "axis": [0, 0]}\\n\')'
)
_API = "from fingerplan.model.hand import Hand, thesis_hand_urdf as U\nimport fingerplan as fp, numpy as np\n"

CASES = [
    # fingerplan plan
    Case("plan: superquadric exponent 1e9", ("plan", "--object", "superquadric:1,1,1,1e9", "--out", "p.json")),
    Case("plan: ellipsoid with 2 of 3 axes", ("plan", "--object", "ellipsoid:1,2", "--out", "p.json")),
    Case("plan: rate 1e-300", ("plan", "--rate", "1e-300", "--out", "p.json")),
    Case("plan: rate below 1", ("plan", "--rate", "0.5", "--out", "p.json")),
    Case("plan: angle nan", ("plan", "--angle", "nan", "--out", "p.json")),
    Case("plan: mu -1", ("plan", "--mu", "-1", "--out", "p.json")),
    Case("plan: gravity of 2 numbers", ("plan", "--gravity", "1,2", "--out", "p.json")),
    Case("plan: a 60 mm ball on the 1 m hand", ("plan", "--object", "sphere:0.03", "--out", "p.json")),
    Case("plan: unknown hand", ("plan", "--hand", "nohand", "--out", "p.json")),
    Case("plan: a hand file that is no URDF", ("plan", "--hand", "in/file", "--out", "p.json"), prepare=_FILE),
    Case("plan: output under a file", ("plan", "--out", "in/file/p.json"), prepare=_FILE),
    Case("plan: output in /proc", ("plan", "--out", "/proc/p.json")),
    Case("plan: output of unknown format", ("plan", "--out", "p.txt")),
    Case("plan: missing mesh file", ("plan", "--object", "none.stl", "--out", "p.json")),
    Case(
        "plan: 5.2 million triangles",
        ("plan", "--object", "in/big.stl", "--out", "p.json"),
        prepare=_BIG_MESH,
        quick=False,
    ),
    # fingerplan demo, verify, simulate, execute, sweep, view
    Case("demo: output folder is a file", ("demo", "--out", "in/file"), prepare=_FILE),
    Case("verify: missing file", ("verify", "none.json")),
    Case("verify: not a plan", ("verify", "in/file"), prepare=_FILE),
    Case("simulate: rate 1e-9", ("simulate", "in/plan.json", "--rate", "1e-9", "--out", "sim"), prepare=_PLAN),
    Case(
        "simulate: rate 1e12",
        ("simulate", "in/plan.json", "--rate", "1e12", "--out", "sim"),
        prepare=_PLAN,
        quick=False,
    ),
    Case("execute: friction not a number", ("execute", "--perturb", "friction=abc", "--out", "run")),
    Case("execute: push at a negative time", ("execute", "--perturb", "push=2N@-3s", "--out", "run")),
    Case("sweep: 1000 workers", ("sweep", "--random", "1", "--workers", "1000", "--out", "sw")),
    Case("sweep: scheduler not a URL", ("sweep", "--random", "1", "--scheduler", "not a url", "--out", "sw")),
    Case("sweep: scheduler over http", ("sweep", "--random", "1", "--scheduler", "http://h:8786", "--out", "sw")),
    Case("sweep: task file with a bad line", ("sweep", "--tasks", "in/t.jsonl", "--out", "sw"), prepare=_BAD_TASKS),
    Case("view: unknown planner", ("view", "--planner", "teleport")),
    # The API
    Case("api: Hand with tip frames None", code=_API + "Hand(U(), None)"),
    Case("api: Hand with no tip frames", code=_API + "Hand(U(), [])"),
    Case("api: Hand with a NaN threshold", code=_API + "Hand(U(), ['f1_tip'], singular_threshold=float('nan'))"),
    Case("api: mesh face index out of range", code=_API + "fp.mesh_surface((np.eye(4)[:, :3], [[0, 1, 7]] * 4))"),
    Case("api: mesh vertices as strings", code=_API + "fp.mesh_surface(([['a', 'b', 'c']] * 4, [[0, 1, 2]] * 4))"),
    Case("api: set-up spec missing keys", code=_API + "fp.ManipulationSetup.from_spec({'hand': {}})"),
    Case("api: rotation about a zero axis", code=_API + "fp.rotation_task([0, 0, 0], 1.0)"),
    Case("api: negative sample spacing", code=_API + "fp.PlannerSettings(dt=-1.0)"),
    Case("api: negative mass", code=_API + "fp.StabilitySpec(mass=-1.0)"),
]

_WRAP = """
import sys, traceback
try:
{body}
except Exception as exc:
    from fingerplan.errors import FingerplanError
    if isinstance(exc, FingerplanError):
        print(f"{{type(exc).__name__}}: {{exc}}", file=sys.stderr)
        sys.exit(2)
    traceback.print_exc()
    sys.exit(4)
print("accepted", file=sys.stderr)
sys.exit(0)
"""


def _limit(memory: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    return apply


def run_case(case: Case, timeout: float, memory: int, budget: float) -> dict:
    """One case in a fresh folder: its exit code, time, stderr lines and the files it left."""
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        if case.prepare:
            subprocess.run([sys.executable, "-c", case.prepare], cwd=work, check=True, capture_output=True, timeout=600)
        before = {p for p in work.rglob("*")}
        if case.args:
            argv = [COMMAND, *case.args]
        else:
            body = "\n".join("    " + line for line in case.code.splitlines())
            argv = [sys.executable, "-c", _WRAP.format(body=body)]
        start = time.perf_counter()
        try:
            done = subprocess.run(
                argv, cwd=work, capture_output=True, text=True, timeout=timeout, preexec_fn=_limit(memory)
            )
            code, err = done.returncode, done.stderr
        except subprocess.TimeoutExpired:
            code, err = None, f"timed out after {timeout:g} s"
        seconds = time.perf_counter() - start
        written = sorted(str(p.relative_to(work)) for p in set(work.rglob("*")) - before)
    lines = err.strip().splitlines()
    one_line = len(lines) == 1 and "Traceback" not in err
    passed = code == 2 and one_line and seconds <= budget and not written
    return {
        "case": case.name,
        "passed": passed,
        "exit": code,
        "seconds": round(seconds, 2),
        "stderr": err.strip()[-400:],
        "written": written,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the subset CI runs")
    parser.add_argument("--timeout", type=float, default=60.0)
    parser.add_argument("--memory", type=float, default=4.0, help="address-space limit a case [GiB]")
    parser.add_argument("--budget", type=float, default=5.0, help="the most seconds a refusal may take")
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/hostile.json"), help="the committed one: benchmarks/hostile.json"
    )
    args = parser.parse_args()
    cases = [c for c in CASES if c.quick or not args.quick]
    rows = []
    for case in cases:
        row = run_case(case, args.timeout, int(args.memory * 2**30), args.budget)
        rows.append(row)
        mark = "ok  " if row["passed"] else "FAIL"
        print(f"{mark} {row['seconds']:5.1f} s  exit {row['exit']}  {case.name}: {row['stderr'][-150:]}", flush=True)
    failed = [r["case"] for r in rows if not r["passed"]]
    summary = {
        "cases": len(rows),
        "passed": len(rows) - len(failed),
        "failed": failed,
        "budget_s": args.budget,
        "max_seconds": max(r["seconds"] for r in rows),
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    print(f"{summary['passed']} of {len(rows)} cases refused as promised; slowest {summary['max_seconds']:.1f} s")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
