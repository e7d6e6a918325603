import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent.parent / "sim_vehicle"))

import pytest  # noqa: E402

from sv_helpers import sim_client_factory  # noqa: E402


@pytest.fixture
def sim_client():
    """Factory: start(*extra, lockstep=False, setup=None, hb_timeout=60) -> (sim, conn); see
    sv_helpers.sim_client_factory. Every process and socket is closed at teardown."""
    yield from sim_client_factory()
