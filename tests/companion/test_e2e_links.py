"""End-to-end: the demo under the gust, the pty serial link, monitor mode on the wire, telemetry
loss mid-flight, and user mistakes. sim_vehicle runs as a lock-stepped child process."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.cli import main
from mavobs.companion.report import Console
from mavobs.companion.score import read_csv, score_run
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import (SimProcess, free_udp_port,
                                      wait_for_file_line)
from mavobs.model import state as S

from .relay import UdpRelay

pytestmark = pytest.mark.e2e

#: wait for the first HEARTBEAT of a sim just started: it returns on the first one, and a start
#: under load (a busy CI box) has taken over 10 s, the default
HB_WAIT_S = 60.0

SIM = ["--lockstep", "--ekf-warmup", "0", "--seed", "5", "--stream-rate", "0"]   # ready from boot


def tlog_messages(path):
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    out = []
    while True:
        m = log.recv_match()
        if m is None:
            return out
        if m.get_type() != "BAD_DATA":
            out.append(m)


def test_demo_flies_helix_and_rejects_the_gust(tmp_path, capsys):
    out = tmp_path / "demo"
    rc = main(["demo", "--helix", "4", "--hold", "12", "--out-dir", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert (out / "demo.png").stat().st_size > 10_000
    m = re.search(r"gust scheduled by the autopilot at t=([0-9.]+) s", text)
    assert m, text
    g0 = float(m.group(1))
    sc = score_run(str(out / "companion.csv"), str(out / "truth.csv"), gust_window=(g0, 8.0))
    g = sc.gust
    # the 6 N downward step pulls the vehicle down less than half a metre, the error stays
    # bounded (the HGO's velocity bias under an unmodelled force leaves a steady offset,
    # paper 1's "small constant z error"), x and y are untouched, and it recovers after
    assert -0.5 < g["z_err_peak_m"] < 0, g
    assert abs(g["z_err_end_m"]) < 0.35 and g["xy_err_during_m"] < 0.05, g
    assert g["z_err_after_m"] < 0.2, g
    assert "landed and disarmed" in text and "Traceback" not in text


def test_flight_over_the_pty_serial_link(tmp_path):
    log = tmp_path / "sim.log"
    truth = tmp_path / "truth.csv"
    sim = SimProcess(SIM + ["--serial", "--no-out", "--truth", str(truth), "--truth-rate", "100"],
                     log_path=str(log), udp=False)
    with sim:
        line = wait_for_file_line(str(log), "serial /dev/", timeout_s=15, proc=sim)
        pty = line.split("serial ", 1)[1].split()[0]
        opts = SessionOptions(url=pty, baud=115200, observer="hgo", controller="backstepping",
                              mission="hold@3", control=True, log=str(tmp_path / "c.csv"),
                              quiet=True, heartbeat_timeout_s=HB_WAIT_S)
        console = Console(quiet=True)
        res = Session(opts, console=console).run()
    assert res.exit_code == 0 and "landed and disarmed" in console.events
    assert res.loop.stats.setpoints > 100
    sc = score_run(str(tmp_path / "c.csv"), str(truth))
    assert np.max(sc.track_rms) < 0.05 and np.max(sc.est_rms[S.POS]) < 0.05


def test_monitor_mode_sends_only_heartbeats_and_stream_requests(tmp_path):
    tlog = tmp_path / "sim.tlog"
    sim = SimProcess(SIM + ["--tlog", str(tlog)], log_path=str(tmp_path / "sim.log"))
    opts = SessionOptions(url=sim.url, observer="smo", control=False, duration_s=3.0, quiet=True,
                          tlog=str(tmp_path / "companion.tlog"), heartbeat_timeout_s=HB_WAIT_S)
    console = Console(quiet=True)
    with sim:
        res = Session(opts, console=console).run()
    assert res.exit_code == 0 and res.loop.stats.observer_steps > 100
    ours = [m for m in tlog_messages(tlog) if m.get_srcComponent() == 191]
    types = {m.get_type() for m in ours}
    assert "HEARTBEAT" in types
    assert types <= {"HEARTBEAT", "COMMAND_LONG", "REQUEST_DATA_STREAM"}, types
    assert {m.command for m in ours if m.get_type() == "COMMAND_LONG"} == {
        mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL}
    assert not any(m.get_type() == "HEARTBEAT" and m.type != mavlink2.MAV_TYPE_ONBOARD_CONTROLLER
                   for m in ours)
    # the companion's own tlog records both directions and agrees
    own = {m.get_type() for m in tlog_messages(tmp_path / "companion.tlog")}
    assert {"ATTITUDE", "LOCAL_POSITION_NED", "HEARTBEAT", "COMMAND_LONG"} <= own


class Relay(UdpRelay):
    """Drops everything the sim sends while the sim's time_boot_ms is inside [first setpoint +
    start_s, first setpoint + end_s) (a telemetry blackout mid-flight in simulated time), then
    lets the link through again."""

    def __init__(self, companion_port, start_s=3.0, end_s=9.0):
        super().__init__(companion_port)
        self.start_s, self.end_s = start_s, end_s
        self.t_first_sp = None
        self.window = None
        self.t_sim = 0.0

    def keep_from_sim(self, msgs) -> bool:
        for m in msgs:
            if m.get_type() == "ATTITUDE":
                self.t_sim = m.time_boot_ms * 1e-3
        return not (self.window and self.window[0] <= self.t_sim < self.window[1])

    def seen_from_companion(self, msgs) -> None:
        for m in msgs:
            if m.get_type() == "SET_ATTITUDE_TARGET" and self.t_first_sp is None:
                self.t_first_sp = m.time_boot_ms * 1e-3
                self.window = (self.t_first_sp + self.start_s, self.t_first_sp + self.end_s)


def test_telemetry_loss_mid_flight_stops_setpoints_sim_levels_link_picked_up(tmp_path):
    cport = free_udp_port()
    tlog, truth = tmp_path / "sim.tlog", tmp_path / "truth.csv"
    with Relay(cport) as relay:
        sim = SimProcess(SIM + ["--out", f"udpout:127.0.0.1:{relay.port}", "--tlog", str(tlog),
                                "--truth", str(truth), "--truth-rate", "100"],
                         log_path=str(tmp_path / "sim.log"), udp=False)
        opts = SessionOptions(url=f"udpin:127.0.0.1:{cport}", observer="hgo", controller="backstepping",
                              mission="hold@16", control=True, quiet=True,
                              heartbeat_timeout_s=HB_WAIT_S)
        console = Console(quiet=True)
        with sim:
            res = Session(opts, console=console).run()
    assert res.exit_code == 0 and relay.dropped > 0 and relay.window is not None, console.events
    w0, w1 = relay.window
    ev = " | ".join(console.events)
    assert "telemetry stale" in ev and "telemetry gap" in ev and "control resumed" in ev, ev
    assert "landed and disarmed" in console.events
    sp = [m.time_boot_ms * 1e-3 for m in tlog_messages(tlog) if m.get_type() == "SET_ATTITUDE_TARGET"]
    sp = np.array(sp)
    assert not np.any((sp > w0 + 0.05) & (sp < w1)), "setpoints sent without telemetry"
    assert np.sum(sp >= w1 + 1.0) > 100, "control not picked up again after the link came back"
    tr = read_csv(str(truth))
    guid_timeout = SessionOptions.guid_timeout_s     # the companion sets it while flying
    gts = [m.param_value for m in tlog_messages(tlog) if m.get_type() == "PARAM_SET"
           and m.param_id == "GUID_TIMEOUT"]
    assert gts[0] == pytest.approx(guid_timeout) and gts[-1] == pytest.approx(3.0)   # restored
    sel = (tr["t_s"] > w0 + guid_timeout + 0.5) & (tr["t_s"] < w1)
    assert sel.sum() > 50
    assert np.max(np.abs(tr["phi"][sel])) < math.radians(3) and np.max(np.abs(tr["theta"][sel])) < math.radians(3)
    # ... and holds climb rate zero (the last setpoint's thrust was held until the timeout)
    late = (tr["t_s"] > w0 + guid_timeout + 2.5) & (tr["t_s"] < w1)
    assert np.max(np.abs(tr["vz"][late])) < 0.3


# --- user mistakes: one clear line, non-zero exit, never a traceback ----------------------
def _port_url():
    return f"udpin:127.0.0.1:{free_udp_port()}"


CASES = [
    (["run", "--connect", "/dev/no-such-tty-7", "--heartbeat-timeout", "1"], "no such serial device"),
    (["run", "--connect", "PLACEHOLDER", "--heartbeat-timeout", "0.5"], "no autopilot HEARTBEAT on udpin:127.0.0.1:"),
    (["run", "--connect", "PLACEHOLDER", "--observer", "nope"], "unknown observer 'nope'"),
    (["run", "--connect", "PLACEHOLDER", "--arm", "--controller", "nope"], "unknown controller 'nope'"),
    (["run", "--connect", "PLACEHOLDER", "--arm", "--mission", "loop"], "unknown mission phase"),
    (["demo", "--observer", "nope", "--out-dir", "OUT"], "unknown observer 'nope'"),
    (["run", "--connect", "PLACEHOLDER", "--arm", "--guid-timeout", "9"], "--guid-timeout must be 0"),
    (["run", "--connect", "PLACEHOLDER", "--arm", "--guid-timeout", "nan"], "--guid-timeout must be 0"),
    (["run", "--connect", "PLACEHOLDER", "--log", "OUT/s.out", "--tlog", "OUT/./s.out"],
     "the same file as --log"),
]


@pytest.mark.parametrize("argv, words", CASES)
def test_mistakes_are_one_line_via_main(argv, words, capsys, tmp_path):
    argv = [_port_url() if a == "PLACEHOLDER" else a.replace("OUT", str(tmp_path)) for a in argv]
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc != 0 and words in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("argv, words", [CASES[1], CASES[2]])
def test_mistakes_in_a_subprocess_show_no_traceback(argv, words, tmp_path):
    argv = [_port_url() if a == "PLACEHOLDER" else a for a in argv]
    p = subprocess.run([sys.executable, "-m", "mavobs", *argv], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode != 0 and words in p.stderr and "Traceback" not in p.stderr + p.stdout, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_ctrl_c_in_control_mode_lands_and_disarms(tmp_path):
    import signal
    import time
    tlog = tmp_path / "sim.tlog"
    sim = SimProcess(SIM + ["--tlog", str(tlog)], log_path=str(tmp_path / "sim.log"))
    with sim:
        p = subprocess.Popen([sys.executable, "-m", "mavobs", "run", "--connect", sim.url, "--arm",
                              "--mission", "hold@600", "--quiet", "--thrust-expo", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            lines = []
            deadline = time.monotonic() + 90      # generous: numba compiles in the child under load
            flying = False
            while time.monotonic() < deadline and p.poll() is None:
                ln = p.stdout.readline()
                lines.append(ln)
                if "mission phase hold" in ln:
                    flying = True
                    break
            assert flying, "".join(lines)
            time.sleep(0.5)
            p.send_signal(signal.SIGINT)
            out, err = p.communicate(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    text = "".join(lines) + out
    assert p.returncode == 130, text + err
    assert "interrupted: landing and disarming" in text and "landed and disarmed" in text
    assert "parameters restored" in text and "Traceback" not in text + err
    msgs = tlog_messages(tlog)
    sets = [m for m in msgs if m.get_type() == "PARAM_SET" and m.param_id == "GUID_OPTIONS"]
    vals = [s.param_value for s in sets]
    assert vals[0] == 8.0 and len(vals) >= 2 and set(vals[1:]) == {0.0}   # set, then restored
    # (a restore whose echo is late is sent again: the same value)
    modes = [m.param2 for m in msgs if m.get_type() == "COMMAND_LONG"
             and m.command == mavlink2.MAV_CMD_DO_SET_MODE]
    assert modes[-1] == 9                                         # LAND


def test_dead_link_is_a_clear_message_and_exit_code(tmp_path):
    import time
    sim = SimProcess(SIM, log_path=str(tmp_path / "sim.log"))
    with sim:
        p = subprocess.Popen([sys.executable, "-m", "mavobs", "run", "--connect", sim.url,
                              "--observer", "hgo", "--link-timeout", "1", "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and "monitor mode" not in p.stdout.readline():
                pass
            sim.stop()                                   # the autopilot goes away
            out, err = p.communicate(timeout=30)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert p.returncode == 3, err
    assert "link lost: nothing received on udpin:127.0.0.1:" in err and "Traceback" not in err + out
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("mode, msg_type", [("named", "NAMED_VALUE_FLOAT"), ("debug", "DEBUG_VECT")])
def test_estimates_are_published_on_the_link(tmp_path, mode, msg_type):
    tlog = tmp_path / "sim.tlog"
    sim = SimProcess(SIM + ["--tlog", str(tlog)], log_path=str(tmp_path / "sim.log"))
    opts = SessionOptions(url=sim.url, observer="hgo", control=False, duration_s=2.0, quiet=True,
                          publish=mode, log=str(tmp_path / "m.csv"), heartbeat_timeout_s=HB_WAIT_S)
    with sim:
        res = Session(opts, console=Console(quiet=True)).run()
    assert res.exit_code == 0
    pub = [m for m in tlog_messages(tlog) if m.get_type() == msg_type and m.get_srcComponent() == 191]
    assert len(pub) >= 10
    names = {m.name for m in pub}
    assert names == ({"e_vx", "e_vy", "e_vz", "e_dphi", "e_dtheta", "e_dpsi"} if mode == "named"
                     else {"EST_VEL", "EST_RATE"})
    log = read_csv(str(tmp_path / "m.csv"))
    assert np.isfinite(log["x_vx"]).all() and "P_x" in log and np.isnan(log["P_x"]).all()


def test_flight_options_without_arm_get_a_note(capsys):
    rc = main(["run", "--connect", _port_url(), "--mission", "helix", "--controller", "smc",
               "--heartbeat-timeout", "0.3"])
    cap = capsys.readouterr()
    assert rc == 3                                   # no autopilot there
    assert ("note: monitor mode (no --arm): the observer only watches, nothing is flown, so "
            "--mission and --controller have no effect") in cap.out, cap.out
    rc = main(["run", "--connect", _port_url(), "--heartbeat-timeout", "0.3"])
    assert "note:" not in capsys.readouterr().out    # the defaults: no note
