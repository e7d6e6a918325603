import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from sv_helpers import sim_client_factory  # noqa: E402


@pytest.fixture
def udp_sim():
    """Factory: start(*extra, lockstep=True): sim-vehicle (lock-step, 1 s timeout by default)
    sending to a pymavlink client on a free loopback port; stopped at teardown."""
    yield from sim_client_factory(("--lockstep-timeout", "1.0"), lockstep_default=True)
