"""Project-level checks: the public API resolves and CI runs the README's test command."""

import importlib
import pathlib
import pkgutil

import fingerplan

ROOT = pathlib.Path(__file__).resolve().parents[1]
TEST_COMMAND = 'python -m pip install -e ".[test]" && python -m pytest'


def _modules():
    for info in pkgutil.walk_packages(fingerplan.__path__, "fingerplan."):
        mod = importlib.import_module(info.name)
        if hasattr(mod, "__all__"):
            yield mod


def test_every_name_in_all_resolves():
    mods = list(_modules())
    assert len(mods) >= 20
    for mod in mods:
        names = mod.__all__  # their order is ruff's (RUF022)
        for name in names:
            assert getattr(importlib.import_module(mod.__name__), name) is not None


def test_readme_main_job_is_the_demo():
    assert "python -m pip install . && fingerplan demo" in (ROOT / "README.md").read_text()


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert TEST_COMMAND in readme
    assert TEST_COMMAND in ci


def test_robot_files_ship_as_package_data():
    from fingerplan.model.hand import thesis_hand_urdf

    assert '<robot name="fingerplan_hand">' in thesis_hand_urdf()
