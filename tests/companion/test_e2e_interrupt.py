"""Ctrl-C (SIGINT) in control mode against a real-time sim_vehicle, where a landing lasts
seconds of wall time: the first Ctrl-C lands and disarms before exit; a second one during that
landing leaves the vehicle in LAND (the autopilot lands and disarms on its own) and still
restores the parameters; a first Ctrl-C that comes during the mission's own landing waits for
the disarm."""

import signal
import time

import pytest

from mavobs.companion.simproc import SimProcess

from .mavobs_proc import finish, kill, read_until, start_run

pytestmark = pytest.mark.e2e

REALTIME = ["--seed", "5", "--stream-rate", "0"]


def test_second_ctrl_c_while_landing_leaves_the_vehicle_in_land_and_restores(tmp_path):
    sim = SimProcess(REALTIME, log_path=str(tmp_path / "sim.log"))
    with sim:
        p = start_run(sim, "hold@600")
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 90), "".join(lines)
            p.send_signal(signal.SIGINT)
            assert read_until(p, lines, "mavobs: landing", 30), "".join(lines)
            time.sleep(0.3)                   # a real-time landing from 2 m lasts seconds
            p.send_signal(signal.SIGINT)
        except BaseException:
            kill(p)            # a failed step: no wait for the child
            raise
        out, err = finish(p, 30)
        sim_log = (tmp_path / "sim.log")
        # the vehicle keeps landing by itself after we left
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and "Disarming" not in sim_log.read_text():
            time.sleep(0.2)
    text = "".join(lines) + out
    assert p.returncode == 130, text + err
    assert "interrupted: landing and disarming" in text
    assert "interrupted again: leaving the vehicle in LAND mode" in text, text
    assert "landed and disarmed" not in text
    assert "parameters restored" in text and "Traceback" not in text + err
    log = sim_log.read_text()
    assert "Mode LAND" in log and "Disarming motors" in log, log[-2000:]


def test_first_ctrl_c_during_the_missions_landing_waits_for_the_disarm(tmp_path):
    sim = SimProcess(REALTIME, log_path=str(tmp_path / "sim.log"))
    with sim:
        p = start_run(sim, "hold@1")
        lines = []
        try:
            assert read_until(p, lines, "mavobs: landing", 90), "".join(lines)
            time.sleep(0.3)
            p.send_signal(signal.SIGINT)
        except BaseException:
            kill(p)            # a failed step: no wait for the child
            raise
        out, err = finish(p, 60)
    text = "".join(lines) + out
    assert p.returncode == 130, text + err
    assert "interrupted: still landing, waiting for disarm" in text, text
    assert "landed and disarmed" in text and "parameters restored" in text
    assert "Traceback" not in text + err


def test_ctrl_c_in_monitor_mode_exits_130_with_the_summary(tmp_path):
    sim = SimProcess(REALTIME, log_path=str(tmp_path / "sim.log"))
    with sim:
        p = start_run(sim, arm=False, extra=("--observer", "hgo"))
        lines = []
        try:
            assert read_until(p, lines, "monitor mode", 60), "".join(lines)
            time.sleep(0.5)
            p.send_signal(signal.SIGINT)
        except BaseException:
            kill(p)            # a failed step: no wait for the child
            raise
        out, err = finish(p, 30)
    text = "".join(lines) + out
    assert p.returncode == 130, text + err
    assert "interrupted: monitor stopped" in text and "mavobs run summary" in text
    assert "Traceback" not in text + err
