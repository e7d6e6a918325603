"""One scored companion flight against a lock-stepped sim_vehicle child: the ``fly`` fixture
of the end-to-end tests and tests/companion/measure_lossy.py both fly through :func:`fly`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mavobs.companion.report import Console
from mavobs.companion.score import score_run
from mavobs.companion.session import SessionOptions
from mavobs.companion.simproc import run_session_against_sim


#: wall seconds the sim waits for an answer before it drops the companion from lock-step: a
#: companion starved of CPU for 1 s (load 10 on the 2 cores) was dropped mid-helix once and its
#: late setpoints cost the lossy-link test its bound. A healthy run never waits this long (a
#: lost frame or answer is re-sent every 0.2 s), so a longer timeout costs nothing there
LOCKSTEP_TIMEOUT_S = 3.0


def tilt_deg(phi, theta):
    """Tilt of the body z axis from the vertical (degrees) for Euler roll ``phi`` and pitch
    ``theta`` (rad, arrays)."""
    return np.degrees(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1, 1)))


class Flight:
    def __init__(self, session, result, code, score, events, sim_log):
        self.session, self.result, self.sim_code, self.score, self.events = session, result, code, score, events
        self.sim_log = sim_log

    def sim_log_text(self) -> str:
        """The emulator's own log (its lock-step timeouts, faults and stats): for messages."""
        try:
            return Path(self.sim_log).read_text()
        except OSError as exc:
            return f"(no sim log: {exc})"


def fly(out_dir, observer="hgo", controller="backstepping", mission="hold@3", sim_args=(), seed=3,
        ready=True, **kw) -> Flight:
    """Fly ``mission`` with ``observer`` + ``controller`` in-process over loopback UDP against
    ``sim-vehicle --lockstep --seed SEED *sim_args``; logs in ``out_dir``; scored vs truth.

    ``ready`` (default): the emulator ready to arm from boot (``--ekf-warmup 0``), so a flight's
    faults and gusts meet it at the simulated times the test names; ``ready=False`` meets
    ArduCopter 4.x's 42 s EKF warm-up first, as the demo and the arming tests do."""
    out_dir = Path(out_dir)
    truth = out_dir / f"truth_{observer}_{controller}.csv"
    log = out_dir / f"log_{observer}_{controller}.csv"
    sim_log = out_dir / "sim.log"
    opts = SessionOptions(url="", observer=observer, controller=controller, mission=mission,
                          control=True, log=str(log), quiet=True, heartbeat_timeout_s=20.0, **kw)
    args = ["--lockstep", *(["--ekf-warmup", "0"] if ready else []), "--seed", str(seed),
            "--truth", str(truth), "--truth-rate", "100",
            "--stream-rate", "0", "--lockstep-timeout", str(LOCKSTEP_TIMEOUT_S), *sim_args]
    console = Console(quiet=True)
    session, result, code = run_session_against_sim(opts, args, sim_log=str(sim_log), console=console)
    sc = score_run(str(log), str(truth), phases=result.phases, gust_window=session._gust_window)
    return Flight(session, result, code, sc, console.events, str(sim_log))
