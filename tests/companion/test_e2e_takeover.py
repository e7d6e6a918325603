"""Control mode against someone else's decisions, end to end (sim_vehicle in real time as a
child process, a second "GCS" on its own UDP output with pymavlink, `mavobs run --arm` as a
subprocess): a pilot's mode change or a forced disarm mid-flight stops our setpoints and leaves
the vehicle alone (exit 5, no LAND, parameters restored); an airborne vehicle is refused before
anything is written (exit 2); SIGTERM lands and disarms like Ctrl-C (exit 143), and so does SIGHUP with the terminal
gone (exit 129); a Ctrl-C just
after take-off waits for the autopilot's HEARTBEAT to report disarmed; a signed autopilot is
named when we have no key; numeric options are checked up front."""

import signal
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from mavobs.cli import main
from mavobs.companion.simproc import SimProcess, free_udp_port

from .mavobs_proc import default_signals, finish, read_fd_until, read_until, spawn, start_run

pytestmark = pytest.mark.e2e

REALTIME = ["--ekf-warmup", "0", "--seed", "5", "--stream-rate", "0"]   # ready from boot: the GCS arms at once


class Gcs:
    """A second ground station on the emulator's extra UDP output (system 250)."""

    def __init__(self, port):
        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250,
                                            source_component=190)
        self.hb = None

    def heartbeat(self, timeout=60.0):
        # generous: returns on the first one; a sim just started under load (numba kernels
        # loaded, a busy CI box) took over 10 s once
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.m.mav.heartbeat_send(6, 8, 0, 0, 4)      # GCS, autopilot invalid
            msg = self.m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is not None and msg.get_srcSystem() == 1 and msg.autopilot != 8:
                self.hb = msg
                return msg
        raise AssertionError("no autopilot HEARTBEAT on the GCS port")

    def drain(self, limit_s=2.0):
        """Drop what the socket holds. The emulator sends its telemetry to this port from the
        start, at up to 100 Hz while the companion flies, and nothing reads it meanwhile: the
        backlog is the oldest datagrams the socket buffer kept, and its first HEARTBEAT was
        sent before the flight (measured: STABILIZE, disarmed, read 0.3 ms after asking, after
        flights that ended in LAND)."""
        deadline = time.monotonic() + limit_s
        while time.monotonic() < deadline and self.m.recv_match(blocking=False) is not None:
            pass

    def state(self):
        """(armed, mode) from a HEARTBEAT sent now, not one queued since the socket opened."""
        self.drain()
        hb = self.heartbeat()
        return bool(hb.base_mode & 128), mavutil.mode_string_v10(hb)

    def command(self, cmd, *params):
        p = list(params) + [0] * (7 - len(params))
        for _ in range(3):
            self.m.mav.command_long_send(1, 1, cmd, 0, *p)
            ack = self.m.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.5)
            while ack is not None and ack.command != cmd:
                ack = self.m.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.5)
            if ack is not None:
                return ack.result
        return None

    def set_mode(self, name):
        modes = {v: k for k, v in mavutil.mode_mapping_acm.items()}    # {number: name}
        return self.command(176, 1, modes[name])                       # MAV_CMD_DO_SET_MODE

    def param(self, name):
        for _ in range(3):
            self.m.mav.param_request_read_send(1, 1, name.encode(), -1)
            deadline = time.monotonic() + 1.5
            while time.monotonic() < deadline:
                p = self.m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
                if p is not None and p.param_id == name:
                    return p.param_value
        return None

    def rel_alt(self, timeout=3.0):
        self.m.mav.command_long_send(1, 1, 511, 0, 33, 100000, 0, 0, 0, 0, 0)  # GLOBAL_POSITION_INT 10 Hz
        gp = self.m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=timeout)
        return None if gp is None else gp.relative_alt / 1000.0

    def close(self):
        self.m.close()


def _sim(tmp_path, extra=()):
    gport = free_udp_port()
    sim = SimProcess(REALTIME + ["--out", f"udpout:127.0.0.1:{gport}", *extra],
                     log_path=str(tmp_path / "sim.log"))
    return sim, gport


def _start(sim, mission="hold@600", extra=()):
    return start_run(sim, mission, extra)


@pytest.mark.parametrize("how", ["loiter", "disarm"])
def test_a_pilots_mode_change_or_disarm_mid_flight_stops_control_and_leaves_the_vehicle(tmp_path, how):
    sim, gport = _sim(tmp_path)
    with sim:
        gcs = Gcs(gport)
        p = _start(sim)
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 90), "".join(lines)
            time.sleep(1.0)
            gcs.heartbeat()
            if how == "loiter":
                assert gcs.set_mode("LOITER") == 0
            else:
                assert gcs.command(400, 0, 21196) == 0      # forced disarm, in flight
            t0 = time.monotonic()
            out, err = finish(p, 30)
            took = time.monotonic() - t0
            armed, mode = gcs.state()
            gopt, gto = gcs.param("GUID_OPTIONS"), gcs.param("GUID_TIMEOUT")
        finally:
            gcs.close()
    text = "".join(lines) + out
    assert p.returncode == 5, text + err
    assert "Traceback" not in text + err
    if how == "loiter":
        assert "pilot took over (mode LOITER)" in text, text
        assert "the vehicle is left in LOITER" in text
        assert armed and mode == "LOITER", (armed, mode)     # still flying, the pilot's
    else:
        assert "vehicle disarmed mid-flight, not by us" in text, text
        assert not armed
    # no landing, no disarm of ours; our parameters put back; seconds, not the mission's 600
    assert "mavobs: landing" not in text and "landed and disarmed" not in text
    assert "parameters restored" in text
    assert gopt == 0 and abs(gto - 3.0) < 1e-6, (gopt, gto)
    assert took < 15, took
    assert "Mode LAND" not in (tmp_path / "sim.log").read_text()


def test_a_pilots_mode_change_during_our_landing_is_left_alone(tmp_path):
    """The pilot takes the landing over (LOITER on the RC while we land in LAND): we stop
    waiting for the touch-down and send no disarm to a vehicle the pilot now flies."""
    sim, gport = _sim(tmp_path)
    with sim:
        gcs = Gcs(gport)
        p = _start(sim, "hold@1")
        lines = []
        try:
            assert read_until(p, lines, "mavobs: landing", 90), "".join(lines)
            gcs.heartbeat()
            assert gcs.set_mode("LOITER") == 0
            out, err = finish(p, 30)
            time.sleep(1.5)                     # a disarm sent by us would show by now
            armed, mode = gcs.state()
            gopt = gcs.param("GUID_OPTIONS")
        finally:
            gcs.close()
        log = (tmp_path / "sim.log").read_text()
    text = "".join(lines) + out
    assert p.returncode == 5, text + err
    assert "Traceback" not in text + err
    assert "pilot took over during our landing (mode LOITER)" in text, text
    assert "landed and disarmed" not in text and "parameters restored" in text
    assert armed and mode == "LOITER", (armed, mode)
    assert gopt == 0
    assert "Disarming motors" not in log, log[-1500:]


def test_an_airborne_vehicle_is_refused_before_anything_is_written(tmp_path):
    sim, gport = _sim(tmp_path)
    tlog = tmp_path / "c.tlog"
    p = None
    with sim:
        gcs = Gcs(gport)
        try:
            gcs.heartbeat()
            assert gcs.set_mode("GUIDED") == 0
            assert gcs.command(400, 1) == 0                                   # arm
            assert gcs.command(22, 0, 0, 0, 0, 0, 0, 5) == 0                  # take off to 5 m
            deadline = time.monotonic() + 30
            alt = None
            while time.monotonic() < deadline:
                alt = gcs.rel_alt()
                if alt is not None and alt > 3.0:
                    break
            assert alt is not None and alt > 3.0, alt
            p = _start(sim, "hold@5", ["--tlog", str(tlog)])
            # timed from the autopilot's first HEARTBEAT: the companion's own start-up before
            # it (interpreter, imports, numba kernels from the cache) took 15-22 s at load 15
            lines = []
            assert read_until(p, lines, "mavobs: autopilot ", 90), "".join(lines)
            t0 = time.monotonic()
            out, err = finish(p, 30)
            took = time.monotonic() - t0
            out = "".join(lines) + out
            armed, mode = gcs.state()
            gopt, gto = gcs.param("GUID_OPTIONS"), gcs.param("GUID_TIMEOUT")
        finally:
            if p is not None and p.poll() is None:
                p.kill()
            gcs.close()
    assert p.returncode == 2, out + err
    assert "the vehicle is already armed (mode GUIDED)" in err and "land and disarm it first" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert took < 15, took
    assert armed and mode == "GUIDED" and gopt == 0 and abs(gto - 3.0) < 1e-6
    # on the wire: nothing from us but HEARTBEAT
    log = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    sent = set()
    while (m := log.recv_match()) is not None:
        if m.get_type() != "BAD_DATA" and m.get_srcComponent() == 191:
            sent.add(m.get_type())
    assert sent == {"HEARTBEAT"}, sent


def test_sigterm_mid_flight_lands_disarms_and_restores_like_ctrl_c(tmp_path):
    sim, gport = _sim(tmp_path)
    with sim:
        gcs = Gcs(gport)
        p = _start(sim)
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 90), "".join(lines)
            p.send_signal(signal.SIGTERM)
            out, err = finish(p, 60)
            armed, mode = gcs.state()
            gopt, gto = gcs.param("GUID_OPTIONS"), gcs.param("GUID_TIMEOUT")
        finally:
            gcs.close()
        log = (tmp_path / "sim.log").read_text()
    text = "".join(lines) + out
    assert p.returncode == 143, text + err
    assert "terminated (SIGTERM): landing and disarming before exit" in text, text
    assert "landed and disarmed" in text and "parameters restored" in text
    assert "Traceback" not in text + err
    assert not armed and mode == "LAND", (armed, mode)
    assert gopt == 0 and abs(gto - 3.0) < 1e-6, (gopt, gto)
    assert "Mode LAND" in log and "Disarming motors" in log, log[-2000:]


def test_sighup_with_the_terminal_gone_still_lands_disarms_and_restores(tmp_path):
    """An ssh session that drops: stdout and stderr are a pty whose master is closed (writes
    to it fail) before SIGHUP arrives. The landing must not die on a write to it.

    The child is started with SIGHUP's default disposition whatever the runner's
    (mavobs_proc.default_signals): in a suite started with nohup it inherited SIGHUP ignored
    and flew on, as nohup asks, and this test failed every time; alone in the foreground it
    passed."""
    import os
    import pty
    sim, gport = _sim(tmp_path)
    with sim:
        gcs = Gcs(gport)
        master, slave = pty.openpty()
        argv = [sys.executable, "-m", "mavobs", "run", "--connect", sim.url, "--arm",
                "--mission", "hold@600", "--thrust-expo", "1"]
        with default_signals():
            p = subprocess.Popen(argv, stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
        os.close(slave)
        try:
            seen = read_fd_until(master, b"mission phase hold", 90)
            assert b"mission phase hold" in seen, seen.decode(errors="replace")
            os.close(master)                # the terminal is gone
            master = None
            p.send_signal(signal.SIGHUP)
            t0 = time.monotonic()
            try:
                p.wait(60)
            except subprocess.TimeoutExpired:
                pass                        # reported below, with the emulator's log
            took = time.monotonic() - t0
            armed, mode = gcs.state()
            gopt, gto = gcs.param("GUID_OPTIONS"), gcs.param("GUID_TIMEOUT")
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
            gcs.close()
            if master is not None:
                os.close(master)
        log = (tmp_path / "sim.log").read_text()
    assert p.returncode == 129, (p.returncode, took, log[-2000:])
    assert not armed and mode == "LAND", (armed, mode)
    assert gopt == 0 and abs(gto - 3.0) < 1e-6, (gopt, gto)
    assert "Mode LAND" in log and "Disarming motors" in log, log[-2000:]


def test_ctrl_c_right_after_take_off_waits_for_the_autopilot_to_report_disarmed(tmp_path):
    sim, _ = _sim(tmp_path)
    with sim:
        p = _start(sim)
        lines = []
        try:
            assert read_until(p, lines, "taking off to", 90), "".join(lines)
            p.send_signal(signal.SIGINT)
            t0 = time.monotonic()
            out, err = finish(p, 90)
            took = time.monotonic() - t0
        finally:
            if p.poll() is None:
                p.kill()
        # when mavobs says it has landed, the autopilot has disarmed (read at once)
        log = (tmp_path / "sim.log").read_text()
    text = "".join(lines) + out
    assert p.returncode == 130, text + err
    assert "landed and disarmed" in text and "Traceback" not in text + err
    assert "Disarming motors" in log, (took, log[-2000:])
    # it waited for the descent and the autopilot's disarm (> 1 s after touchdown)
    assert took > 1.0, took


def test_a_signed_autopilot_and_an_unsigned_companion_name_the_missing_key(tmp_path):
    key = tmp_path / "key.txt"
    key.write_text("a passphrase for the test\n")
    sim, _ = _sim(tmp_path, ["--signing-key", str(key)])
    with sim:
        p = _start(sim, "hold@5")
        lines = []
        try:
            # timed from the first HEARTBEAT, as the airborne refusal: not the start-up
            assert read_until(p, lines, "mavobs: autopilot ", 90), "".join(lines)
            t0 = time.monotonic()
            out, err = finish(p, 60)
            took = time.monotonic() - t0
        finally:
            if p.poll() is None:
                p.kill()
        out = "".join(lines) + out
    assert p.returncode == 2, out + err
    assert ("the autopilot signs its messages and ignores unsigned requests: give "
            "--signing-key FILE") in err, err
    assert "GUID_OPTIONS" not in err and "Traceback" not in err
    assert took < 20, took
    assert "mode GUIDED" not in out and "armed" not in out.replace("disarmed", "")


@pytest.mark.parametrize("argv, needle", [
    (["--telemetry-rate", "nan"], "--telemetry-rate must be a number in 1..1000 Hz"),
    (["--telemetry-rate", "1e9"], "--telemetry-rate must be a number in 1..1000 Hz"),
    (["--telemetry-rate", "0"], "--telemetry-rate must be a number in 1..1000 Hz"),
    (["--rate", "inf"], "--rate must be a number in 1..1000 Hz"),
    (["--rate", "nan"], "--rate must be a number in 1..1000 Hz"),
    (["--takeoff-alt", "0.1"], "--takeoff-alt must be a number in 0.5..100 m"),
    (["--takeoff-alt", "1e9"], "--takeoff-alt must be a number in 0.5..100 m"),
    (["--stale-timeout", "nan"], "--stale-timeout must be"),
    (["--link-timeout", "-1"], "--link-timeout must be"),
    (["--heartbeat-timeout", "inf"], "--heartbeat-timeout must be"),
    (["--duration", "nan"], "--duration must be"),
    (["--gust", "nan"], "--gust must be"),
    (["--thrust-expo", "nan"], "--thrust-expo must be in 0..1"),
])
def test_numeric_options_are_checked_before_anything(capsys, argv, needle):
    rc = main(["run", "--connect", "udpin:127.0.0.1:9", "--arm", *argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert needle in err and len(err.strip().splitlines()) == 1, err


def test_sigterm_stops_the_demo_after_landing(tmp_path):
    p = spawn([sys.executable, "-m", "mavobs", "demo", "--helix", "30", "--hold", "5",
               "--out-dir", str(tmp_path / "demo"), "--quiet", "--realtime"])
    lines = []
    try:
        assert read_until(p, lines, "mission phase helix", 90), "".join(lines)
        p.send_signal(signal.SIGTERM)
        out, err = finish(p, 60)
    finally:
        if p.poll() is None:
            p.kill()
    text = "".join(lines) + out
    assert p.returncode == 143, text + err
    assert "terminated (SIGTERM): landing and disarming" in text and "landed and disarmed" in text
    assert "parameters restored" in text and "Traceback" not in text + err
    log = (tmp_path / "demo" / "sim.log").read_text()
    assert "Disarming motors" in log, log[-2000:]
