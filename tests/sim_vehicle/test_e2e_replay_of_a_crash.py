"""The emulator's own record of a crash and an estimate reset, replayed as a user replays a log
(issue 12, defects 3 and 5 end to end): a GCS flies sim-vehicle to a 10 m hover over real UDP,
its EKF switches lanes at 12 s (--ekf-reset: the reported position jumps 3, -2, 0.5 m and the
yaw 20 deg; the truth does not), motor 1 fails at 20 s (--crash) and ArduCopter's crash check
disarms the vehicle lying on the ground. ``mavobs replay TLOG --json`` on its tlog finds the
reset at its time with its size, reports the crashed and disarmed time, and scores only the
flight (--all-phases: every sample).""" 

import json
import math
import subprocess
import sys

import pytest

from sv_flight import hover_free_running

pytestmark = pytest.mark.e2e

RESET_S, DPOS, DYAW_DEG, CRASH_S, END_S = 12.0, (3.0, -2.0, 0.5), 20.0, 20.0, 40.0


def _replay(tlog, *extra):
    r = subprocess.run([sys.executable, "-m", "mavobs", "replay", str(tlog), "--observer", "hgo",
                        "--json", *extra], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    (log,) = json.loads(r.stdout)["logs"]
    return log


@pytest.fixture(scope="module")
def crash_tlog(tmp_path_factory):
    from sv_helpers import sim_client_factory
    tlog = tmp_path_factory.mktemp("crash") / "sim.tlog"
    factory = sim_client_factory(("--lockstep-timeout", "1.0"), lockstep_default=True)
    start = next(factory)
    try:
        # held at t = 0 until the position target (then free-running, its frames unanswered)
        sim, conn = start("--crash", f"{CRASH_S:g}", "--lockstep-start-wait", "20", "--tlog", str(tlog),
                          "--ekf-reset", f"{RESET_S:g}:{DPOS[0]:g},{DPOS[1]:g},{DPOS[2]:g},{DYAW_DEG:g}")
        hover_free_running(conn, 10.0, streams=[(n, 10) for n in (
            "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "EXTENDED_SYS_STATE")])
        texts, t_ms = [], 0
        while t_ms < END_S * 1000:
            m = conn.recv_match(type=["ATTITUDE", "STATUSTEXT"], blocking=True, timeout=10)
            assert m is not None, "the emulator fell silent"
            if m.get_type() == "STATUSTEXT":
                texts.append((t_ms, m.text))
            else:
                t_ms = m.time_boot_ms
        sim.stop()                   # SIGINT: the tlog is closed whole
    finally:
        next(factory, None)          # stops it and closes the socket
    crash = [t for t, x in texts if x.startswith("Crash: Disarming")]
    assert len(crash) == 1, texts
    return tlog, crash[0] * 1e-3


def test_replay_finds_the_reset_and_scores_only_the_flight(crash_tlog):
    tlog, t_crash = crash_tlog
    log = _replay(tlog)
    (reset,) = log["autopilot_resets"]
    assert reset["t_s"] == pytest.approx(RESET_S, abs=0.3), reset
    n, e, d = DPOS                        # the step in NED; replay reports it in NWU
    assert math.dist(reset["dpos_m"], (n, -e, -d)) < 0.1, reset
    assert reset["dyaw_rad"] == pytest.approx(-math.radians(DYAW_DEG), abs=0.02), reset
    crashed = [p for p in log["phases"] if p["phase"] == "crashed"]
    assert crashed and crashed[0]["t_start_s"] == pytest.approx(t_crash, abs=0.5), log["phases"]
    assert "Crash: Disarming" in crashed[0]["cause"]
    assert log["phase_seconds"]["crashed"] == pytest.approx(END_S - t_crash, abs=1.5)
    assert log["scored_phases"] == "airborne"
    # the flight, and the fall after the motor failed (a falling vehicle is airborne)
    assert CRASH_S - 2.0 < log["phase_seconds"]["airborne"] < CRASH_S + 4.0


def test_all_phases_scores_the_time_on_the_ground_too(crash_tlog):
    tlog, _ = crash_tlog
    air_log, every_log = _replay(tlog), _replay(tlog, "--all-phases")
    air, every = air_log["scores"]["hgo"], every_log["scores"]["hgo"]
    secs = air_log["phase_seconds"]
    ground_s = sum(v for k, v in secs.items() if k != "airborne")
    assert ground_s > END_S - CRASH_S - 4.0, secs
    rate_hz = air["samples"] / secs["airborne"]
    assert every["samples"] - air["samples"] == pytest.approx(ground_s * rate_hz, rel=0.15), (air, every)
    assert json.dumps(air["channels"]) != json.dumps(every["channels"])
