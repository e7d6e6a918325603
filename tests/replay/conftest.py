"""Shared fixtures of the replay tests: the two real tlogs recorded by others."""

import os
from pathlib import Path

import pytest

FIXTURES = Path(os.environ.get("MAVOBS_TLOG_FIXTURES",
                               Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "tlogs"))
REAL_2015 = FIXTURES / "real-3dr-arducopter-2015.tlog"
SITL_CORRUPT = FIXTURES / "sitl-arducopter33-guided-corrupt.tlog"
DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture
def real_2015():
    if not REAL_2015.exists():
        pytest.skip(f"fixture {REAL_2015} absent")
    return REAL_2015


@pytest.fixture
def sitl_corrupt():
    if not SITL_CORRUPT.exists():
        pytest.skip(f"fixture {SITL_CORRUPT} absent")
    return SITL_CORRUPT
