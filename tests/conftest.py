"""Shared test fixtures. The real data lives in ../shared/data beside the project root.

Plain helper functions (the engine's command line in a subprocess, a triangulated grid) are in
``helpers.py`` beside this file: ``from helpers import run_engine, grid_mesh``."""

import pytest

from scripts.shared_data import candidates, shared_data_dir

DATA = shared_data_dir()


@pytest.fixture(scope="session")
def data_dir():
    """Path of ../shared/data (fails loudly, never skips, if it is missing)."""
    assert DATA.is_dir(), "shared data not found; tried " + ", ".join(map(str, candidates()))
    return DATA
