"""Fixtures of the controller tests; the helpers themselves live in ctrl_sim.py."""

import pytest

from ctrl_sim import closed_loop


@pytest.fixture
def simulate():
    return closed_loop
