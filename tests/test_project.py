"""Project-level checks: the public API resolves and CI runs the README's test command."""

import importlib
import pathlib

import fingerplan.core.coordinates
import fingerplan.core.fields
import fingerplan.core.flows
import fingerplan.core.hall
import fingerplan.core.oscillatory
import fingerplan.core.smooth
import fingerplan.errors
import fingerplan.model.contacts
import fingerplan.model.grasp
import fingerplan.model.hand
import fingerplan.model.surfaces
import fingerplan.systems

ROOT = pathlib.Path(__file__).resolve().parents[1]
TEST_COMMAND = 'python -m pip install -e ".[test]" && python -m pytest'


def test_every_name_in_all_resolves_and_is_sorted():
    for mod in (
        fingerplan.core.coordinates,
        fingerplan.core.fields,
        fingerplan.core.flows,
        fingerplan.core.hall,
        fingerplan.core.oscillatory,
        fingerplan.core.smooth,
        fingerplan.errors,
        fingerplan.model.contacts,
        fingerplan.model.grasp,
        fingerplan.model.hand,
        fingerplan.model.surfaces,
        fingerplan.systems,
    ):
        names = mod.__all__
        assert names == sorted(names), mod.__name__
        for name in names:
            assert getattr(importlib.import_module(mod.__name__), name) is not None


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert TEST_COMMAND in readme
    assert TEST_COMMAND in ci


def test_robot_files_ship_as_package_data():
    from fingerplan.model.hand import thesis_hand_urdf

    assert '<robot name="fingerplan_hand">' in thesis_hand_urdf()
