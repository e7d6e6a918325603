"""The same GUIDED flight over the pseudo-terminal serial link (a real pty, opened by pymavlink
at a baud rate as a user would open /dev/ttyACM0)."""

import math

import pytest

from sv_flight import hold, takeoff, tilt
from sv_helpers import SimProc, connect, wait_msg

pytestmark = pytest.mark.e2e


def test_guided_flight_over_pty_serial():
    # --quiet: the pty's path is printed all the same (nobody could connect without it)
    sim = SimProc(["--lockstep", "--serial", "--no-noise", "--stream-rate", "0", "--lockstep-timeout", "1.0",
                   "--quiet"])
    conn = None
    try:
        line = sim.read_line_with("serial /dev/")
        path = line.split("serial ", 1)[1].strip()
        conn = connect(path, baud=115200)
        hb = wait_msg(conn, "HEARTBEAT", 30)
        conn.target_system = hb.get_srcSystem()
        assert hb.autopilot == 3 and hb.type == 2          # ARDUPILOTMEGA, QUADROTOR
        takeoff(conn, 5.0)
        ref, end, dev, drv = hold(conn, False, seconds=10.0)
        assert dev < 0.5
        p0, p1, att = tilt(conn, drv, pitch_ned=math.radians(-10), seconds=2.0)
        assert p1.vx > 1.0
    finally:
        out, err = sim.stop()
        if conn is not None:
            conn.close()
    assert "Traceback" not in err
