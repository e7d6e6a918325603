"""Bad input over real UDP: garbage, truncated packets, bad CRCs, messages for another system,
NaN and out-of-range setpoint fields, unknown commands. Each is counted and logged once, nothing
reaches the plant, the emulator keeps answering."""

import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_flight import param, takeoff
from sv_helpers import command, level_quat, wait_msg

pytestmark = pytest.mark.e2e


def _packet(msg, sysid=255):
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    return bytes(msg.pack(m))


def test_bad_input_is_counted_dropped_and_harmless(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    top = takeoff(conn, 5.0)
    addr = next(iter(conn.clients))
    sock = conn.port
    rng = np.random.default_rng(7)
    crazy = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, list(level_quat(pitch_ned=1.0)), 0, 0, 0, 1.0)
    for _ in range(2):                                     # twice: each is logged only once
        sock.sendto(rng.integers(0, 256, 300, dtype=np.uint8).tobytes(), addr)     # garbage
        good = _packet(crazy)
        sock.sendto(good[: len(good) // 2], addr)                                   # truncated
        bad = bytearray(good)
        bad[-1] ^= 0xFF
        sock.sendto(bytes(bad), addr)                                               # bad CRC
        other = mavlink.MAVLink_set_attitude_target_message(0, 42, 1, 7, list(level_quat(pitch_ned=1.0)),
                                                            0, 0, 0, 1.0)
        sock.sendto(_packet(other), addr)                                           # another sysid
    # NaN / out-of-range setpoints in GUIDED: dropped, the position hold is untouched
    conn.mav.set_attitude_target_send(0, 1, 1, 7, [float("nan"), 0, 0, 0], 0, 0, 0, 0.5)
    conn.mav.set_attitude_target_send(0, 1, 1, 7, list(level_quat()), 0, 0, 0, float("nan"))
    conn.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                1e9, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    conn.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                float("nan"), 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    assert command(conn, 31337) == mavlink.MAV_RESULT_UNSUPPORTED
    assert command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, float("nan")) == mavlink.MAV_RESULT_DENIED
    # still alive and answering, still hovering where it was
    assert param(conn, "GUID_TIMEOUT") == pytest.approx(3.0)
    time.sleep(0.5)
    lp = wait_msg(conn, "LOCAL_POSITION_NED", 10)
    assert math.dist((lp.x, lp.y, lp.z), (top.x, top.y, top.z)) < 0.1
    at = wait_msg(conn, "ATTITUDE", 10)
    assert abs(at.pitch) < 0.01 and abs(at.roll) < 0.01
    out, err = sim.stop()
    assert "Traceback" not in err
    stats = dict(kv.split("=") for kv in out.split("stats ", 1)[1].split()[:-1])
    assert int(stats["bad"]) >= 4
    assert int(stats["other_sysid"]) == 2
    assert int(stats["bad_setpoint"]) == 4
    assert int(stats["unsupported"]) == 1
    assert out.count("bad data on") == 1 and out.count("for system 42 ignored") == 1
