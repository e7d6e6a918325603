"""Shared helpers of the companion's end-to-end tests: sim_vehicle as a lock-stepped child
process (always stopped), the companion in-process over real loopback UDP."""

import pytest

from mavobs.companion.report import Console
from mavobs.companion.score import score_run
from mavobs.companion.session import SessionOptions
from mavobs.companion.simproc import run_session_against_sim


class Flight:
    def __init__(self, session, result, code, score, events):
        self.session, self.result, self.sim_code, self.score, self.events = session, result, code, score, events


@pytest.fixture
def fly(tmp_path):
    """fly(observer, controller, mission, sim_args=(), **options) -> Flight (scored vs truth)."""
    def _fly(observer="hgo", controller="backstepping", mission="hold@3", sim_args=(), seed=3,
             **kw):
        truth = tmp_path / f"truth_{observer}_{controller}.csv"
        log = tmp_path / f"log_{observer}_{controller}.csv"
        opts = SessionOptions(url="", observer=observer, controller=controller, mission=mission,
                              control=True, log=str(log), quiet=True, heartbeat_timeout_s=20.0,
                              **kw)
        args = ["--lockstep", "--seed", str(seed), "--truth", str(truth), "--truth-rate", "100",
                "--stream-rate", "0", "--lockstep-timeout", "1.0", *sim_args]
        console = Console(quiet=True)
        session, result, code = run_session_against_sim(opts, args, sim_log=str(tmp_path / "sim.log"),
                                                        console=console)
        sc = score_run(str(log), str(truth), phases=result.phases,
                       gust_window=session._gust_window)
        return Flight(session, result, code, sc, console.events)
    return _fly
