"""The package's shape: no import cycle, one-way layers, files of one concept, the public API in sync."""

from __future__ import annotations

import ast
import itertools
import pathlib

import fingerplan

PACKAGE = pathlib.Path(fingerplan.__file__).resolve().parent


def _module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports() -> dict[str, set[str]]:
    """Every fingerplan module and the fingerplan modules it imports anywhere (function bodies included)."""
    graph: dict[str, set[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = _module_name(path)
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fingerplan"):
                deps.add(node.module)
                for alias in node.names:  # "from fingerplan.core import stratified" names a module
                    if _is_module(f"{node.module}.{alias.name}"):
                        deps.add(f"{node.module}.{alias.name}")
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("fingerplan"))
        graph[name] = {d for d in deps if d != name}
    return graph


def _is_module(module: str) -> bool:
    path = PACKAGE.parent / pathlib.Path(*module.split("."))
    return path.is_dir() or path.with_suffix(".py").is_file()


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (as a path of module names), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if d not in graph:
                continue
            if state.get(d) == 1:
                return [*stack[stack.index(d) :], d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_import_walker_finds_a_cycle_when_there_is_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_no_import_cycle():
    graph = _imports()
    assert len(graph) >= 40
    # The package's __init__ re-exports the API; the cycle test is about the modules.
    graph.pop("fingerplan")
    assert _cycle(graph) is None, _cycle(graph)


#: What each layer may not import: core knows no robot, model no planner, the planners no front end.
FRONT = (
    "fingerplan.sim",
    "fingerplan.viz",
    "fingerplan.batch",
    "fingerplan.cli",
    "fingerplan.demo",
    "fingerplan.plots",
)
FORBIDDEN = {
    "fingerplan.core": ("fingerplan.model", "fingerplan.manipulation", *FRONT),
    "fingerplan.model": ("fingerplan.manipulation", *FRONT),
    "fingerplan.manipulation": FRONT,
}


def _layer_violations(graph: dict[str, set[str]]) -> list[str]:
    out = []
    for module, deps in graph.items():
        for layer, forbidden in FORBIDDEN.items():
            if module == layer or module.startswith(layer + "."):
                out.extend(f"{module} imports {d}" for d in sorted(deps) if d.startswith(forbidden))
    return out


def test_layers_import_one_way():
    assert _layer_violations(_imports()) == []


def test_the_layer_rule_catches_a_forbidden_import():
    fake = {
        "fingerplan.model.x": {"fingerplan.manipulation.verify", "fingerplan.core.fields"},
        "fingerplan.core.y": {"fingerplan.plots"},
        "fingerplan.manipulation.z": {"fingerplan.model.hand", "fingerplan.sim.replay"},
    }
    assert _layer_violations(fake) == [
        "fingerplan.model.x imports fingerplan.manipulation.verify",
        "fingerplan.core.y imports fingerplan.plots",
        "fingerplan.manipulation.z imports fingerplan.sim.replay",
    ]


def test_the_planners_are_siblings_on_the_fitted_flows():
    graph = _imports()
    planners = {
        "fingerplan.manipulation.stratified_planner",
        "fingerplan.manipulation.semi_stratified",
        "fingerplan.manipulation.decomposed_planner",
    }
    for name in planners:
        assert "fingerplan.manipulation.fitted_flows" in graph[name], f"{name} does not build on the fitted flows"
        assert not graph[name] & (planners - {name}), f"{name} imports another planner"


def test_no_type_checking_imports():
    # A TYPE_CHECKING block is how an import cycle hides; there is none to hide.
    for path in PACKAGE.rglob("*.py"):
        assert "TYPE_CHECKING" not in path.read_text(encoding="utf-8"), path


def test_modules_and_functions_are_of_a_readable_size():
    long_modules, long_functions = [], []
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if len(text.splitlines()) > 500:
            long_modules.append((path.name, len(text.splitlines())))
        if path.parent.name not in ("manipulation", "model") and path.parent.parent.name != "manipulation":
            continue
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 80:
                long_functions.append(f"{path.name}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert long_modules == [], long_modules
    assert long_functions == [], long_functions


def test_every_display_equation_has_its_formula_between_the_dollars():
    # "$$" over "$$" with the formula indented below renders an empty display and a code
    # block (six such docstrings did); the formula goes between the two lines.
    empty = []
    for path in PACKAGE.rglob("*.py"):
        lines = path.read_text(encoding="utf-8").splitlines()
        pairs = itertools.pairwise(lines)
        empty += [f"{path.name}:{k + 1}" for k, (a, b) in enumerate(pairs) if a.strip() == b.strip() == "$$"]
    assert empty == []


def test_the_top_level_api_is_small():
    assert len(fingerplan.__all__) <= 35


def test_every_module_opens_with_its_job():
    for path in PACKAGE.rglob("*.py"):
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
        assert doc and len(doc.splitlines()[0]) > 10, path


def test_top_level_all_lists_exactly_the_public_names():
    public = {n for n in vars(fingerplan) if not n.startswith("_") or n == "__version__"}
    modules = {n for n in public if type(getattr(fingerplan, n)).__name__ == "module"}
    assert set(fingerplan.__all__) == public - modules
    assert list(fingerplan.__all__) == sorted(fingerplan.__all__, key=lambda n: (not n.isupper(), n[0].islower(), n))
    for name in fingerplan.__all__:
        assert getattr(fingerplan, name) is not None


def test_the_public_api_plans_verifies_and_reloads(tmp_path):
    import numpy as np

    fp = fingerplan
    setup = fp.ManipulationSetup()
    task = fp.rotation_task([0, 0, 1], np.radians(2.0))
    plan = fp.plan(task, setup, planner="stratified", settings=fp.PlannerSettings(dt=0.05))
    assert plan.report.ok
    path = fp.export_plan(plan, tmp_path / "plan.json")
    report = fp.verify(fp.load_plan(path), setup)
    assert report.ok and report.samples == len(plan.trajectory)
    try:
        fp.plan(task, setup, planner="bogus")
    except fp.InvalidInputError as exc:
        assert "bogus" in str(exc) and "decomposed" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("an unknown planner must be refused")


def test_every_public_module_has_an_api_page():
    docs = PACKAGE.parent / "docs" / "api"
    listed = {
        line.split(":::", 1)[1].strip()
        for page in docs.glob("*.md")
        for line in page.read_text(encoding="utf-8").splitlines()
        if line.startswith(":::")
    }
    modules = {
        _module_name(p)
        for p in PACKAGE.rglob("*.py")
        if not p.name.startswith("_") and "robots" not in p.parts and p.parent != PACKAGE.parent
    }
    modules.discard("fingerplan")
    # A subpackage whose __init__ holds its own code (not only re-exports) has a page too.
    owners = {
        _module_name(p)
        for p in PACKAGE.rglob("__init__.py")
        if p.parent != PACKAGE and any(isinstance(n, ast.ClassDef) for n in ast.parse(p.read_text()).body)
    }
    modules |= owners
    assert modules - listed == set(), f"modules missing from docs/api: {sorted(modules - listed)}"
    assert listed - modules - {"fingerplan.errors"} == set()


def test_docstrings_are_markdown_not_sphinx():
    # mkdocstrings renders Google-style docstrings as Markdown: a Sphinx role or directive
    # would reach the API pages as literal text (math is $...$ / $$...$$, links [name][path]).
    import re

    role = re.compile(r":(math|func|class|meth|mod|attr|data|exc|obj):`|^\s*\.\. (math|note|warning)::", re.M)
    found = [
        f"{path.relative_to(PACKAGE.parent)}:{text[: m.start()].count(chr(10)) + 1}"
        for path in sorted(PACKAGE.rglob("*.py"))
        for text in [path.read_text(encoding="utf-8")]
        for m in role.finditer(text)
    ]
    assert found == [], found
