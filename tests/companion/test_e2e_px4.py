"""mavobs run against a PX4 autopilot (no PX4 here: a pymavlink stand-in over real UDP loopback
that speaks as PX4 does: HEARTBEAT with MAV_AUTOPILOT_PX4 and px4_custom_mode, ATTITUDE and
LOCAL_POSITION_NED at its onboard-mode rates, COMMAND_ACK for SET_MESSAGE_INTERVAL, no
parameters). Monitor mode works and names PX4's mode; control mode, which flies PX4 in OFFBOARD
(test_e2e_px4_offboard*.py), stops with one line when the parameters it needs do not come,
before anything is sent that could move the vehicle."""

import math
import socket
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

pytestmark = pytest.mark.e2e

PX4_POSCTL = 3 << 16


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakePX4(threading.Thread):
    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1)
        self.stop = threading.Event()
        self.received: list = []

    def run(self):
        t0 = time.monotonic()
        next_hb = next_att = next_pos = 0.0
        while not self.stop.is_set():
            now = time.monotonic() - t0
            ms = int(now * 1000)
            if now >= next_hb:
                next_hb = now + 0.5
                self.conn.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
                                             mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_POSCTL,
                                             mavlink2.MAV_STATE_STANDBY)
            if now >= next_att:                     # 100 Hz, PX4 onboard mode
                next_att = now + 0.01
                self.conn.mav.attitude_send(ms, 0.02 * math.sin(now), 0.01, 0.5, 0.02 * math.cos(now), 0, 0)
            if now >= next_pos:                     # 30 Hz
                next_pos = now + 1 / 30
                self.conn.mav.local_position_ned_send(ms, math.sin(0.5 * now), 0.0, -2.0,
                                                      0.5 * math.cos(0.5 * now), 0.0, 0.0)
            while True:
                m = self.conn.recv_match(blocking=False)
                if m is None:
                    break
                if m.get_type() == "BAD_DATA":
                    continue
                self.received.append(m)
                if m.get_type() == "COMMAND_LONG":
                    self.conn.mav.command_ack_send(m.command, mavlink2.MAV_RESULT_ACCEPTED)
            time.sleep(0.002)
        self.conn.close()


def _run(args, timeout=60):
    port = _free_port()
    px4 = FakePX4(port)
    p = subprocess.Popen([sys.executable, "-m", "mavobs", "run", "--connect",
                          f"udpin:127.0.0.1:{port}", "--observer", "hgo", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    px4.start()
    try:
        out, err = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
        px4.stop.set()
        px4.join(5)
    return p.returncode, out, err, px4.received


def test_monitor_mode_runs_against_px4_and_names_its_mode():
    rc, out, err, rx = _run(["--duration", "3"])
    assert rc == 0, out + err
    assert "autopilot 12" in out and "mode POSCTL" in out, out
    assert "Traceback" not in err
    # monitor mode moved nothing: no setpoint, mode change, arming or parameter write
    sent = {m.get_type() for m in rx}
    assert not sent & {"SET_ATTITUDE_TARGET", "SET_MODE", "PARAM_SET", "SET_POSITION_TARGET_LOCAL_NED"}
    assert not {m.command for m in rx if m.get_type() == "COMMAND_LONG"} & {
        mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_CMD_NAV_TAKEOFF}


def test_control_mode_on_a_px4_that_answers_no_parameter_stops_before_anything_moves():
    """--arm chooses the PX4 OFFBOARD dialect from the HEARTBEAT; this stand-in answers no
    parameter (not a PX4 multicopter firmware, or a dead link for parameters): one line, exit
    4, and nothing sent but telemetry requests and parameter reads."""
    rc, out, err, rx = _run(["--arm", "--controller", "backstepping", "--mission", "hold@2"])
    assert rc == 4, out + err
    assert "MPC_THR_HOVER" in err and "PX4" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert not {m.get_type() for m in rx} & {"SET_ATTITUDE_TARGET", "SET_MODE", "PARAM_SET"}
    assert not any(m.get_type() == "COMMAND_LONG" and m.command != mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
                   for m in rx)
