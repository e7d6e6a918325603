import hashlib

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import signing


def test_raw_key_and_passphrase(tmp_path):
    raw = bytes(range(32))
    (tmp_path / "k").write_bytes(raw)
    assert signing.load_key(tmp_path / "k") == raw
    (tmp_path / "p").write_text("correct horse\n")
    assert signing.load_key(tmp_path / "p") == hashlib.sha256(b"correct horse").digest()


@pytest.mark.parametrize("content", [b"", b"\xff\xfe\x00" * 5])
def test_unusable_key_files_are_one_clear_error(tmp_path, content):
    (tmp_path / "k").write_bytes(content)
    with pytest.raises(signing.SigningError, match="signing key"):
        signing.load_key(tmp_path / "k")
    with pytest.raises(signing.SigningError, match="no such file"):
        signing.load_key(tmp_path / "missing")


def test_timestamps_are_monotonic_across_runs(tmp_path):
    store = signing.TimestampStore(tmp_path / "k")
    future = signing.now_timestamp() + 10**9
    store.save(future)
    assert signing.TimestampStore(tmp_path / "k").initial() == future + 1


def test_signed_messages_verify_and_unsigned_commands_are_refused():
    key = bytes(32)
    tx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    signing.setup(tx, key)
    rx = mavlink.MAVLink(None)
    signing.setup(rx, key, sign_outgoing=False)
    cmd = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    buf = cmd.pack(tx)
    assert rx.decode(bytearray(buf)).get_type() == "COMMAND_LONG"
    # the same packet again is a replay (old timestamp): refused by pymavlink
    with pytest.raises(mavlink.MAVError):
        rx.decode(bytearray(buf))
    plain = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    with pytest.raises(mavlink.MAVError):
        rx.decode(bytearray(cmd.pack(plain)))
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert rx.decode(bytearray(hb.pack(plain))).get_type() == "HEARTBEAT"
