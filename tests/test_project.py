"""Project-level checks: every module's __all__ is its public API, and CI runs the README's test command."""

import importlib
import inspect
import pathlib
import pkgutil
import re

import fingerplan

ROOT = pathlib.Path(__file__).resolve().parents[1]
TEST_COMMAND = 'python -m pip install -e ".[test]" && python -m pytest'
DEMO_COMMAND = "python -m pip install . && fingerplan demo"


def _modules():
    for info in pkgutil.walk_packages(fingerplan.__path__, "fingerplan."):
        yield importlib.import_module(info.name)


def test_every_module_lists_exactly_its_public_api():
    # Each name in __all__ exists; each public class or function a module defines is in its
    # __all__ (a name added but never exported, or exported but gone, fails).
    checked = 0
    for mod in _modules():
        if any(part.startswith("_") for part in mod.__name__.split(".")):
            continue  # private modules (fingerplan._io, ...)
        own = {
            name
            for name, obj in vars(mod).items()
            if not name.startswith("_")
            and (inspect.isclass(obj) or inspect.isfunction(obj))
            and getattr(obj, "__module__", None) == mod.__name__
        }
        listed = getattr(mod, "__all__", None)
        if listed is None:
            assert own == set(), f"{mod.__name__} defines {sorted(own)} but has no __all__"
            continue
        missing = [name for name in listed if name not in vars(mod)]
        assert missing == [], f"{mod.__name__}.__all__ names what it lacks: {missing}"
        assert own <= set(listed), f"{mod.__name__} defines but does not export {sorted(own - set(listed))}"
        checked += 1
    assert checked >= 60


def _setup_commands() -> list[str]:
    """The indented command lines of the README's "Set up" section."""
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Set up", 1)[1].split("\n## ", 1)[0]
    return [line.strip() for line in section.splitlines() if re.match(r"^ {4}\S", line)]


def test_the_readme_has_exactly_two_set_up_commands_and_ci_runs_the_second():
    commands = _setup_commands()
    assert commands == [DEMO_COMMAND, TEST_COMMAND]
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert TEST_COMMAND in [line.strip() for line in ci]  # a line of its own, verbatim


def test_the_demo_command_is_a_real_subcommand():
    from fingerplan.cli_options import build_parser

    args = build_parser().parse_args(DEMO_COMMAND.split("fingerplan ", 1)[1].split())
    assert args.command == "demo" and args.planner == "all"


def test_robot_files_ship_as_package_data():
    from importlib import resources

    from fingerplan.model.hand import load_thesis_hand

    urdf = resources.files("fingerplan.robots").joinpath("fingerplan_hand.urdf")
    assert urdf.is_file()
    hand = load_thesis_hand()
    assert hand.num_fingers == 4 and hand.nq == 12 and hand.tip_radius(1) == 0.03


def test_every_package_on_disk_is_installed_by_a_plain_pip_install():
    # The README's first command is a plain (not editable) install: a subpackage missing from
    # pyproject's list installs a fingerplan that cannot be imported.
    line = re.search(r"^packages = \[(.*)\]$", (ROOT / "pyproject.toml").read_text(), re.M)
    assert line is not None, "pyproject.toml lists no packages"
    listed = set(re.findall(r'"([\w.]+)"', line.group(1)))
    on_disk = {".".join(init.parent.relative_to(ROOT).parts) for init in (ROOT / "fingerplan").rglob("__init__.py")}
    assert on_disk - listed == set(), f"packages not installed by `pip install .`: {sorted(on_disk - listed)}"
    assert listed - on_disk == {"fingerplan.robots"}  # robots/ is mapped in by package-dir
