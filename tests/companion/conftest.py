"""Shared helpers of the companion's end-to-end tests: sim_vehicle as a lock-stepped child
process (always stopped), the companion in-process over real loopback UDP."""

import pytest

from .flight import fly as _fly_in


@pytest.fixture
def fly(tmp_path):
    """fly(observer, controller, mission, sim_args=(), **options) -> Flight (scored vs truth)."""
    def _fly(*args, **kw):
        return _fly_in(tmp_path, *args, **kw)
    return _fly
