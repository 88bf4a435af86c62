"""Test configuration: the test hands module (tests/hands.py) is importable from every test, and the
small hand's set-up is a fixture (``small``, one a module: a module may tune its distance requests).

The suite runs on every core (pytest-xdist, ``-n auto`` in pyproject), a test module to a
worker, so numpy's BLAS gets one thread a worker unless the environment says otherwise
(set before numpy is imported: OpenBLAS threads inside small products cost far more than
they give, and two workers on two cores would fight over four).
"""

import os
import pathlib
import sys

import pytest

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small 4x4-joint hand (`hands.small_hand_urdf`) with its default sphere: ``(setup, centre)``."""
    from hands import small_hand_urdf

    from fingerplan.manipulation.physical import PhysicalSettings, hand_scene

    path = tmp_path_factory.mktemp("small") / "small4x4.urdf"
    path.write_text(small_hand_urdf())
    return hand_scene(str(path), PhysicalSettings())
