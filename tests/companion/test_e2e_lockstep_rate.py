"""A companion whose setpoint period is not the lock-step's first guess (20 ms) flies without
a stall: at 30 Hz it answers every 30 ms, and the emulator's first wait (+20 ms) moves on to the
next frame when the companion answers the copy with its last setpoint (docs/lockstep.md 3b)."""

import pytest

from mavobs.companion.report import Console
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import SimProcess

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("rate_hz", [30.0, 7.0])
def test_lockstep_flight_at_a_rate_other_than_50_hz_has_no_stall(tmp_path, rate_hz):
    sim = SimProcess(["--lockstep", "--seed", "2", "--stream-rate", "0"], log_path=str(tmp_path / "sim.log"))
    opts = SessionOptions(url=sim.url, observer="hgo", controller="backstepping", mission="hold@3",
                          control=True, quiet=True, rate_hz=rate_hz, heartbeat_timeout_s=20.0)
    console = Console(quiet=True)
    with sim:
        res = Session(opts, console=console).run()
    assert res.exit_code == 0 and "landed and disarmed" in console.events, console.events
    assert not any("stale" in e for e in console.events), console.events
    log = (tmp_path / "sim.log").read_text()
    assert "dropped, free-running" not in log, log[-1500:]
    # (liveness only: the stall this test is about shows above as "stale" or a dropped peer)
    assert res.loop.stats.setpoints > 15
