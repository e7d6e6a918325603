"""A companion that boots before its autopilot: a refused TCP connection and an absent serial
device are tried again until --heartbeat-timeout, over a real loopback TCP socket and a real pty,
with pymavlink playing the autopilot; a device still absent at the end is one line, exit 2."""

import signal
import sys
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.simproc import SimProcess, wait_for_file_line
from mavobs.mavlink.link import LinkError, LinkURLError, open_link_retrying

from .mavobs_proc import finish, kill, read_until, spawn



def _free_tcp_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _autopilot_heartbeats(conn, stop: threading.Event):
    while not stop.is_set():
        conn.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                0, 0, mavlink2.MAV_STATE_STANDBY)
        conn.recv_msg()
        time.sleep(0.1)


def test_a_tcp_autopilot_that_starts_late_is_waited_for():
    port = _free_tcp_port()
    stop = threading.Event()
    started = threading.Event()

    def autopilot():
        time.sleep(1.0)                     # the companion's first attempts are refused
        conn = mavutil.mavlink_connection(f"tcpin:127.0.0.1:{port}", source_system=1, source_component=1)
        started.set()
        try:
            _autopilot_heartbeats(conn, stop)
        finally:
            conn.close()

    th = threading.Thread(target=autopilot, daemon=True)
    th.start()
    said = []
    try:
        link = open_link_retrying(f"tcp:127.0.0.1:{port}", 60.0, say=said.append, heartbeat_hz=0)
        try:
            assert started.is_set()
            hb = link.wait_heartbeat(timeout_s=30)
            assert hb.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
        finally:
            link.close()
    finally:
        stop.set()
        th.join(10)
    assert len(said) == 1 and "refused" in said[0].lower() and "trying again" in said[0]


def test_a_device_still_absent_is_a_user_mistake_naming_what_exists():
    with pytest.raises(LinkURLError) as ei:
        open_link_retrying("/dev/ttyNO-SUCH-42", 0.3, heartbeat_hz=0)
    msg = str(ei.value)
    assert ei.value.exit_code == 2 and "no such serial device" in msg and "serial devices here" in msg
    assert "\n" not in msg


def test_a_refused_tcp_link_gives_up_after_the_timeout_as_a_link_failure():
    t0 = time.monotonic()
    with pytest.raises(LinkError) as ei:
        open_link_retrying(f"tcp:127.0.0.1:{_free_tcp_port()}", 1.0, heartbeat_hz=0)
    assert not isinstance(ei.value, LinkURLError) and ei.value.exit_code == 3
    assert "tried for 1 s" in str(ei.value) and time.monotonic() - t0 >= 1.0


def test_a_wrong_url_is_not_retried():
    t0 = time.monotonic()
    with pytest.raises(LinkURLError):
        open_link_retrying("quic://127.0.0.1:1", 30.0, heartbeat_hz=0)
    assert time.monotonic() - t0 < 5.0      # at once, not after 30 s (generous for a loaded box)


@pytest.mark.e2e
def test_mavobs_run_waits_for_a_late_tcp_autopilot_and_says_so():
    """The real CLI: ``mavobs run --connect tcp:...`` started before its autopilot (pymavlink
    listening 1.5 s later) connects, names the autopilot, and stops on Ctrl-C (exit 130)."""
    port = _free_tcp_port()
    p = spawn([sys.executable, "-m", "mavobs", "run", "--connect", f"tcp:127.0.0.1:{port}",
               "--heartbeat-timeout", "120", "--quiet"])
    stop = threading.Event()
    conn, th, lines = None, None, []
    try:
        assert read_until(p, lines, "trying again", timeout=120), lines
        conn = mavutil.mavlink_connection(f"tcpin:127.0.0.1:{port}", source_system=1, source_component=1)
        th = threading.Thread(target=_autopilot_heartbeats, args=(conn, stop), daemon=True)
        th.start()
        assert read_until(p, lines, "autopilot 1/1", timeout=120), lines
        p.send_signal(signal.SIGINT)
        out, err = finish(p, timeout=60)
    finally:
        kill(p)
        stop.set()
        if th is not None:
            th.join(10)
        if conn is not None:
            conn.close()
    assert "Traceback" not in out + err and p.returncode == 130, (lines, out, err)


@pytest.mark.e2e
def test_mavobs_run_waits_for_a_serial_device_that_appears_late(tmp_path):
    """The real CLI against the emulator's pty, whose device name appears 1.5 s after the
    companion started (a USB autopilot enumerating after the companion's boot)."""
    log = tmp_path / "sim.log"
    sim = SimProcess(["--lockstep", "--seed", "5", "--serial", "--no-out"], log_path=str(log), udp=False)
    dev = tmp_path / "ttyACM0"
    with sim:
        line = wait_for_file_line(str(log), "serial /dev/", timeout_s=120, proc=sim)
        pty = line.split("serial ", 1)[1].split()[0]
        p = spawn([sys.executable, "-m", "mavobs", "run", "--connect", str(dev), "--baud", "115200",
                   "--heartbeat-timeout", "120", "--duration", "2", "--quiet"])
        lines = []
        try:
            assert read_until(p, lines, "trying again", timeout=120), lines
            dev.symlink_to(pty)
            out, err = finish(p, timeout=180)
        finally:
            kill(p)
    text = "".join(lines) + out + err
    assert "Traceback" not in text and p.returncode == 0, text[-3000:]
    assert "no such serial device" in text and "autopilot 1/1" in text
