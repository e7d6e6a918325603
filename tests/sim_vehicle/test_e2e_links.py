"""Several --out at once, and --listen answering whoever sends (real UDP loopback)."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import SimProc, connect, free_udp_port, set_mode, wait_msg

pytestmark = pytest.mark.e2e


def test_several_outs_and_a_listen_port():
    p1, p2, pl = free_udp_port(), free_udp_port(), free_udp_port()
    c1 = connect(f"udpin:127.0.0.1:{p1}")
    c2 = connect(f"udpin:127.0.0.1:{p2}")
    sim = SimProc(["--out", f"udpout:127.0.0.1:{p1}", "--out", f"127.0.0.1:{p2}",
                   "--listen", f"127.0.0.1:{pl}", "--speedup", "5"])
    c3 = None
    try:
        assert wait_msg(c1, "HEARTBEAT", 60).autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert wait_msg(c2, "HEARTBEAT", 30).autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        c3 = connect(f"udpout:127.0.0.1:{pl}")
        c3.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        wait_msg(c3, "HEARTBEAT", 30, cond=lambda m: m.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
        c3.target_system = 1
        assert set_mode(c3, 4) == mavlink.MAV_RESULT_ACCEPTED          # GUIDED via the listen port
        wait_msg(c1, "HEARTBEAT", 30, cond=lambda m: m.custom_mode == 4)   # seen on the outs too
        c3.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)  # SET_MODE: LOITER
        ack = wait_msg(c3, "COMMAND_ACK", 30, cond=lambda m: m.command == mavlink.MAVLINK_MSG_ID_SET_MODE)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        wait_msg(c2, "HEARTBEAT", 30, cond=lambda m: m.custom_mode == 5)
    finally:
        out, err = sim.stop()
        for c in (c1, c2, c3):
            if c is not None:
                c.close()
    assert "Traceback" not in err
