"""Shared test fixtures. The real data lives in ../shared/data beside the project root."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("METRIC_PSEUDOMESH_SHARED", ROOT.parent / "shared"))
DATA = SHARED / "data"


@pytest.fixture(scope="session")
def data_dir():
    """Path of ../shared/data (fails loudly, never skips, if it is missing)."""
    assert DATA.is_dir(), f"shared data not found at {DATA}"
    return DATA
