"""Shared test setup: the test helpers (``meshes``, ``reference``, ``accuracy``) import
as plain modules from this folder."""

import pathlib
import sys

HERE = pathlib.Path(__file__).parent
sys.path.insert(0, str(HERE))

DATA = HERE / "data"
