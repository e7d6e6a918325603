"""sim-vehicle --signing-key as a subprocess, a pymavlink client over UDP loopback: the signed
client flies; the unsigned client's arm, setpoints and parameter write are refused and counted
while its heartbeat is accepted; a replayed signed packet and a forged-timestamp packet are
rejected, and the forged one does not lock the genuine client out."""

from __future__ import annotations

import struct
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_security import stats_of
from mavobs.mavlink import signing
from sv_flight import param, takeoff
from sv_helpers import wait_msg

pytestmark = pytest.mark.e2e


def test_signed_vehicle_over_udp(sim_client, tmp_path):
    keyfile = tmp_path / "fleet.key"
    keyfile.write_text("a passphrase only the fleet knows\n")
    key = signing.load_key(keyfile)
    sim, conn = sim_client("--speedup", "4", "--signing-key", str(keyfile),
                           setup=lambda c: signing.setup(c, key))
    assert wait_msg(conn, "HEARTBEAT", 10).get_signed()           # what the vehicle sends is signed
    addr = next(iter(conn.clients))
    unsigned = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)

    def raw(msg, mav=unsigned) -> bytes:
        buf = bytes(msg.pack(mav))
        conn.port.sendto(buf, addr)
        return buf

    for _ in range(3):
        raw(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    raw(mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    raw(mavlink.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 0.5, mavlink.MAV_PARAM_TYPE_REAL32))
    for _ in range(3):
        raw(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 1.0))
    t_end = time.monotonic() + 1.5                      # no ACK for the unsigned arm
    while time.monotonic() < t_end:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        assert m is None, m
    assert param(conn, "GUID_TIMEOUT") == pytest.approx(3.0)      # the unsigned write did nothing
    hb = wait_msg(conn, "HEARTBEAT", 5)
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED

    top = takeoff(conn, 3.0)                            # the signed client: GUIDED, armed, 3 m
    assert top.z < -2.9

    four = raw(mavlink.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 4.0, mavlink.MAV_PARAM_TYPE_REAL32),
               conn.mav)
    echo = lambda v: wait_msg(conn, "PARAM_VALUE", 10, cond=lambda m: m.param_id == "GUID_TIMEOUT"  # noqa: E731
                              and m.param_value == pytest.approx(v))
    echo(4.0)
    conn.mav.param_set_send(1, 1, b"GUID_TIMEOUT", 5.0, mavlink.MAV_PARAM_TYPE_REAL32)
    echo(5.0)
    conn.port.sendto(four, addr)                        # replayed: old timestamp
    forged = bytearray(conn.mav.param_set_encode(1, 1, b"GUID_TIMEOUT", 1.0, 9).pack(conn.mav))
    forged[-12:-6] = struct.pack("<IH", 0xFFFFFFFF, 0xFFFF)      # huge timestamp, wrong signature
    conn.port.sendto(bytes(forged), addr)
    assert param(conn, "GUID_TIMEOUT") == pytest.approx(5.0)      # and the genuine client still talks
    out, err = sim.stop()
    assert "Traceback" not in err
    st = stats_of(out)
    assert st["unsigned_rejected"] == 5, st             # arm, PARAM_SET, 3 setpoints
    assert st["unsigned_accepted"] >= 3
    assert st.get("sig_replayed") == 1 and st.get("sig_bad") == 1, (st, out)
    assert st["signed_ok"] >= 10
    assert int((tmp_path / "fleet.key.ts").read_text()) > 0
