"""sim_vehicle --signing-key, in process through the byte-level receive path: what a signed
autopilot accepts, refuses and counts; the guard against pymavlink recording a forged
packet's timestamp; the persisted timestamp."""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import signing
from sv_inproc import PEER, InProcSim

KEY_TEXT = "correct horse battery staple"


@pytest.fixture
def keyfile(tmp_path):
    p = tmp_path / "key"
    p.write_text(KEY_TEXT + "\n")
    return p


def signed_client(key: bytes, sysid=255, link_id=0):
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
    signing.setup(m, key, link_id=link_id)
    return m


def forge_timestamp(buf: bytes, ts: int = 2**48 - 1) -> bytes:
    """The same packet (CRC still valid: it does not cover the signature) with a huge
    timestamp and therefore a wrong signature."""
    b = bytearray(buf)
    b[-12:-6] = struct.pack("<IH", ts & 0xFFFFFFFF, ts >> 32)
    return bytes(b)


def test_pymavlink_weakness_and_the_guard():
    key = signing.load_key.__globals__["hashlib"].sha256(b"k").digest()
    tx = signed_client(key)
    msg = mavlink.MAVLink_param_request_read_message(1, 1, b"X", -1)
    forged = forge_timestamp(bytes(msg.pack(tx)))
    genuine = bytes(msg.pack(tx))
    plain = mavlink.MAVLink(None)
    plain.robust_parsing = True
    plain.signing.secret_key, plain.signing.timestamp = key, signing.now_timestamp()
    plain.parse_buffer(forged)
    if plain.parse_buffer(genuine)[0].get_type() != "BAD_DATA":
        pytest.skip("this pymavlink no longer records a forged timestamp; the guard is harmless")
    guarded = mavlink.MAVLink(None)
    guarded.robust_parsing = True
    signing.setup(guarded, key)
    assert guarded.parse_buffer(forged)[0].get_type() == "BAD_DATA"
    assert guarded.signing.last_failure == "signature"
    assert guarded.parse_buffer(genuine)[0].get_type() == "PARAM_REQUEST_READ"


def test_signed_autopilot_accepts_signed_refuses_the_rest(keyfile):
    s = InProcSim("--signing-key", str(keyfile))
    key = signing.load_key(keyfile)
    try:
        unsigned = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
        # unsigned: heartbeat accepted; arm, setpoint, parameter write refused and counted
        s.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), unsigned)
        assert s.sim.ap.last_gcs_hb_us is not None
        s.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, mav=unsigned)
        s.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=unsigned)
        s.send(mavlink.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 9.0, 9), unsigned)
        s.send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.9), unsigned)
        assert not s.sim.ap.armed and s.sim.ap.mode != 4 and s.sim.params["GUID_TIMEOUT"] == 3.0
        assert s.sim.stats["unsigned_rejected"] == 4
        # a wrong key: refused as badly signed
        s.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=signed_client(bytes(32), sysid=251))
        assert s.sim.stats["sig_bad"] == 1 and not s.sim.ap.armed
        # the right key flies
        client = signed_client(key)
        s.fly(client)
        assert s.sim.stats["sig_bad"] == 1 and s.sim.stats["unsigned_rejected"] == 4
        # a forged timestamp (bad signature) does not lock the stream out
        ok = mavlink.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 4.0, 9)
        s.feed(forge_timestamp(bytes(ok.pack(client))))
        assert s.sim.stats["sig_bad"] == 2 and s.sim.params["GUID_TIMEOUT"] == 3.0
        four = s.send(ok, client)
        assert s.sim.params["GUID_TIMEOUT"] == 4.0
        s.send(mavlink.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 5.0, 9), client)
        # replayed: same address, and from another port (one signing state for all peers)
        s.feed(four)
        s.feed(four, peer=(PEER[0], PEER[1] + 1))
        assert s.sim.params["GUID_TIMEOUT"] == 5.0
        assert s.sim.stats["sig_replayed"] == 2
        # everything the vehicle sends is signed and verifies with the key
        rx = mavlink.MAVLink(None)
        rx.robust_parsing = True
        signing.setup(rx, key)
        types = {m.get_type() for b in s.sent[-200:] for m in rx.parse_buffer(b) or []}
        assert "BAD_DATA" not in types and "ATTITUDE" in types
        assert all(b[0] == 0xFD and b[2] & 1 for b in s.sent)
    finally:
        s.close()
    st = s.sim.stats
    assert st["signed_ok"] == 6 and st["unsigned_accepted"] >= 1   # fly(): 4, two PARAM_SETs


def test_timestamp_is_persisted_and_never_reused(keyfile):
    s = InProcSim("--signing-key", str(keyfile))
    s.step(2000)
    s.close()
    last = int((keyfile.parent / "key.ts").read_text())
    assert last >= s.sim.signing.state.timestamp - 1
    again = InProcSim("--signing-key", str(keyfile))
    try:
        assert again.sim.signing.state.timestamp > last
    finally:
        again.close()


def test_bad_key_files_are_one_line_errors(tmp_path, capsys):
    from sim_vehicle.cli import main
    (tmp_path / "empty").write_text("  \n")
    (tmp_path / "bin").write_bytes(b"\xff\xfe" * 7)
    for f, why in (("missing", "no such file"), ("empty", "empty passphrase"), ("bin", "neither a 32-byte key")):
        assert main(["--signing-key", str(tmp_path / f), "--no-out", "--lockstep", "--duration", "1"]) == 2
        err = capsys.readouterr().err
        assert why in err and "Traceback" not in err and err.count("\n") == 1
