"""Shared fixtures of the replay tests: the two real tlogs recorded by others (Apache-2.0 copies
in tests/data/, see its README), so that a fresh clone runs every replay test on real logs."""

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
REAL_2015 = DATA / "real-3dr-arducopter-2015.tlog"
SITL_CORRUPT = DATA / "sitl-arducopter33-guided-corrupt.tlog"


@pytest.fixture
def real_2015():
    return REAL_2015


@pytest.fixture
def sitl_corrupt():
    return SITL_CORRUPT
