"""Test configuration: the test hands module (tests/hands.py) is importable from every test.

The suite runs on every core (pytest-xdist, ``-n auto`` in pyproject), a test module to a
worker, so numpy's BLAS gets one thread a worker unless the environment says otherwise
(set before numpy is imported: OpenBLAS threads inside small products cost far more than
they give, and two workers on two cores would fight over four).
"""

import os
import pathlib
import sys

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
