"""The companion's MAVLink 2 signing (``mavobs run --signing-key FILE [--require-signed]``):
in memory against a signing fake autopilot, and end to end against a signed sim_vehicle."""

import hashlib

import pytest

from mavobs.cli import main
from mavobs.companion.report import Console
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import SimProcess
from mavobs.mavlink import signing
from mavobs.mavlink.link import memory_link

KEY = hashlib.sha256(b"mavobs test key").digest()
OTHER = hashlib.sha256(b"somebody else").digest()


def _signed_ap(conn, key, ts=None):
    signing.setup(conn.mav, key)
    if ts is not None:
        conn.mav.signing.timestamp = ts
    return conn.mav


def _drain(link):
    out = []
    while True:
        m = link.recv(0.0)
        if m is None:
            return out
        out.append(m)


def _attitude(mav, t_ms):
    mav.attitude_send(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("require", [False, True])
def test_signed_unsigned_forged_and_replayed_telemetry(require, tmp_path):
    link, ap = memory_link(heartbeat_hz=0)
    key_file = tmp_path / "key"
    key_file.write_bytes(KEY)
    link.enable_signing(KEY, signing.TimestampStore(key_file), require_signed=require)
    mav = _signed_ap(ap, KEY)
    _attitude(mav, 1000)                                   # genuine
    captured = ap._tx.q[-1]
    ap.mav.signing.secret_key = None                       # unsigned
    ap.mav.signing.sign_outgoing = False
    _attitude(mav, 1010)
    ap.mav.signing.sign_outgoing = True                    # forged: wrong key, huge timestamp
    ap.mav.signing.secret_key = OTHER
    ts = ap.mav.signing.timestamp
    ap.mav.signing.timestamp = 2 ** 47
    _attitude(mav, 1020)
    ap.mav.signing.secret_key = KEY                        # genuine again: must still pass
    ap.mav.signing.timestamp = ts + 10
    _attitude(mav, 1030)
    ap._tx.q.append(captured)                              # a replay of the first packet
    got = [m.time_boot_ms for m in _drain(link) if m.get_type() == "ATTITUDE"]
    want = [1000, 1030] if require else [1000, 1010, 1030]
    assert got == want
    rej = link.stats.sig_rejected
    assert rej.get("signature") == 1 and rej.get("replay") == 1
    assert rej.get("unsigned", 0) == (1 if require else 0)
    assert link.signing_counts()["signed_ok"] == 2
    # everything the companion sends is signed (incompat flag bit 0 of a MAVLink 2 frame)
    link.send_heartbeat()
    sent = link.conn._tx.q[-1]
    assert sent[0] == 0xFD and sent[2] & 1 == 1
    link.close()
    assert int((tmp_path / "key.ts").read_text()) >= link.conn.mav.signing.timestamp - 1


@pytest.mark.parametrize("content, words", [
    (None, "no such file"), (b"", "empty passphrase"), (b"\xff\xfe\x00" * 5, "neither a 32-byte key"),
])
def test_bad_key_file_is_one_line(tmp_path, capsys, content, words):
    path = tmp_path / "key"
    if content is not None:
        path.write_bytes(content)
    rc = main(["run", "--connect", "udpin:127.0.0.1:9", "--signing-key", str(path)])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and words in err and len(err.splitlines()) == 1, err


def test_require_signed_needs_a_key(capsys):
    rc = main(["run", "--connect", "udpin:127.0.0.1:9", "--require-signed"])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and "--require-signed needs --signing-key" in err


def tlog_all(path):
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    out = []
    while True:
        m = log.recv_match()
        if m is None:
            return out
        out.append(m)


@pytest.mark.e2e
def test_signed_flight_against_a_signed_sim_vehicle(tmp_path):
    key = tmp_path / "link.key"
    key.write_text("correct horse battery staple\n")           # a passphrase, as MAVProxy
    tlog = tmp_path / "sim.tlog"
    sim = SimProcess(["--lockstep", "--seed", "4", "--stream-rate", "0", "--lockstep-timeout", "2",
                      "--signing-key", str(key), "--tlog", str(tlog)],
                     log_path=str(tmp_path / "sim.log"))
    opts = SessionOptions(url=sim.url, observer="hgo", controller="backstepping", mission="hold@2",
                          control=True, quiet=True, signing_key=str(key), require_signed=True,
                          heartbeat_timeout_s=60.0)   # a cold numba cache under load: 20 s seen
    console = Console(quiet=True)
    with sim:
        session = Session(opts, console=console)
        res = session.run()
    assert res.exit_code == 0 and "landed and disarmed" in console.events, console.events
    assert res.loop.stats.setpoints > 100
    sc = session.link.signing_counts()
    log = [m for m in tlog_all(tlog) if m.get_type() != "BAD_DATA"]
    # nearly all the vehicle sent (its tlog records each once) reached us signed and checked; the
    # companion stops reading after its last step, so the tail of the log may be unread
    from_vehicle = sum(1 for m in log if m.get_srcSystem() == 1 and m.get_srcComponent() == 1)
    assert from_vehicle > 500
    assert sc["signed_ok"] >= 0.9 * from_vehicle and sc["unsigned_accepted"] == 0, (sc, from_vehicle)
    assert not session.link.stats.sig_rejected
    assert "signing" in session.summary()
    # on the vehicle's side: every packet from the companion carried a signature
    ours = [m for m in log if m.get_srcComponent() == 191]
    assert len(ours) > 100
    assert all(m.get_msgbuf()[0] == 0xFD and m.get_msgbuf()[2] & 1 for m in ours)
    assert {"SET_ATTITUDE_TARGET", "COMMAND_LONG", "PARAM_SET", "HEARTBEAT"} <= {m.get_type() for m in ours}
    assert int((tmp_path / "link.key.ts").read_text()) > 0


@pytest.mark.e2e
def test_wrong_key_no_autopilot_heard_with_require_signed(tmp_path):
    key = tmp_path / "wrong.key"
    key.write_bytes(OTHER)
    right = tmp_path / "right.key"
    right.write_bytes(KEY)
    sim = SimProcess(["--lockstep", "--seed", "4", "--stream-rate", "4", "--signing-key", str(right)],
                     log_path=str(tmp_path / "sim.log"))
    opts = SessionOptions(url=sim.url, observer="hgo", quiet=True, signing_key=str(key),
                          require_signed=True, heartbeat_timeout_s=8.0)
    session = Session(opts, console=Console(quiet=True))
    from mavobs.mavlink.link import LinkError
    with sim:
        with pytest.raises(LinkError, match="no autopilot HEARTBEAT"):
            session.run()
    assert session.link.stats.sig_rejected.get("signature", 0) >= 2
    assert session.link.stats.rx_by_type.get("ATTITUDE", 0) == 0
