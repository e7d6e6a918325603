"""Suite-wide set-up."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def _emulator_kernels_compiled():
    """A clean checkout has no numba cache: compile sim_vehicle's kernels once, here, with no
    deadline (30-56 s measured at load 6), so that no sim_vehicle child compiles them inside a
    10-20 s heartbeat wait (one CI-like run failed so). The child then loads them from the
    cache (cache=True kernels, in the source tree's __pycache__)."""
    from mavobs.model.params import load_vehicle
    from sim_vehicle.physics import Plant

    Plant(load_vehicle("ekbf_smc"))
