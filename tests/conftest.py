"""Shared test fixtures. The real data lives in ../shared/data beside the project root."""

import pytest

from scripts.shared_data import candidates, shared_data_dir

DATA = shared_data_dir()


@pytest.fixture(scope="session")
def data_dir():
    """Path of ../shared/data (fails loudly, never skips, if it is missing)."""
    assert DATA.is_dir(), "shared data not found; tried " + ", ".join(map(str, candidates()))
    return DATA
