"""Test configuration: the test hands module (tests/hands.py) is importable from every test."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
