"""MAVFTP end to end: a pymavlink client downloads @PARAM/param.pck from sim-vehicle over UDP
loopback (framing by pymavlink), the values agree with PARAM_VALUE, AUTOPILOT_VERSION says FTP,
and malformed requests are NACKed without stopping the vehicle."""

import struct
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sim_vehicle import ftp as F
from sv_helpers import command, wait_msg

pytestmark = pytest.mark.e2e


class Client:
    def __init__(self, conn, session=42):
        self.conn, self.session, self.seq = conn, session, 0

    def send(self, opcode, size=None, offset=0, data=b"", session=None):
        size = len(data) if size is None else size
        f = F.Frame(self.seq, self.session if session is None else session, opcode, size, 0, 0, offset, data)
        self.conn.mav.file_transfer_protocol_send(0, self.conn.target_system, self.conn.target_component,
                                                  list(f.pack()))
        self.seq += 1

    def replies(self, until, timeout=20.0):
        """FTP replies to us until ``until(frame)`` is true for one."""
        out = []
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            m = self.conn.recv_match(type="FILE_TRANSFER_PROTOCOL", blocking=True, timeout=0.2)
            if m is None:
                continue
            assert (m.target_system, m.target_component) == (255, 190)
            r = F.Frame.parse(m.payload)
            out.append(r)
            if until(r):
                return out
        raise AssertionError(f"no FTP reply to end {out}")

    def ask(self, *a, **kw):
        want = (self.seq + 1) & 0xFFFF
        self.send(*a, **kw)
        return self.replies(lambda r: r.seq == want)[-1]


def _param_list(conn):
    conn.mav.param_request_list_send(conn.target_system, conn.target_component)
    got, count = {}, None
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and (count is None or len(got) < count):
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None:
            got[m.param_id] = m.param_value
            count = m.param_count
    assert count is not None and len(got) == count
    return got


def _walk(data):
    _, num, total = struct.unpack_from("<HHH", data)
    fmt = {1: "<b", 2: "<h", 3: "<i", 4: "<f"}
    i, last, out = 6, b"", {}
    while i < len(data):
        if data[i] == 0:
            i += 1
            continue
        t, common, nlen = data[i] & 0x0F, data[i + 1] & 0x0F, (data[i + 1] >> 4) + 1
        name = last[:common] + data[i + 2:i + 2 + nlen]
        j = i + 2 + nlen
        out[name.decode()] = struct.unpack_from(fmt[t], data, j)[0]
        last, i = name, j + struct.calcsize(fmt[t])
    assert num == total == len(out)
    return out


@pytest.mark.parametrize("lockstep", [False, True])
def test_param_file_download_matches_param_value(udp_sim, lockstep):
    sim, conn = udp_sim(lockstep=lockstep)
    assert command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    av = wait_msg(conn, "AUTOPILOT_VERSION", 10)
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    values = _param_list(conn)
    c = Client(conn)
    r = c.ask(M.MAV_FTP_OPCODE_OPENFILERO, data=b"@PARAM/param.pck")
    assert r.opcode == M.MAV_FTP_OPCODE_ACK and r.size == 4
    c.send(M.MAV_FTP_OPCODE_BURSTREADFILE, size=239)
    rs = c.replies(lambda r: r.opcode == M.MAV_FTP_OPCODE_NAK)
    assert rs[-1].data[0] == M.MAV_FTP_ERR_EOF
    buf = bytearray()
    for r in rs[:-1]:
        assert r.opcode == M.MAV_FTP_OPCODE_ACK and r.offset == len(buf)
        buf += r.data[:r.size]
    assert c.ask(M.MAV_FTP_OPCODE_TERMINATESESSION).opcode == M.MAV_FTP_OPCODE_ACK
    got = _walk(bytes(buf))
    assert got.keys() == values.keys()
    for n, v in values.items():
        assert got[n] == pytest.approx(v, rel=1e-6, abs=1e-9), n
    out, err = sim.stop()
    assert "Traceback" not in err


def test_malformed_ftp_is_nacked_and_the_vehicle_goes_on(udp_sim):
    sim, conn = udp_sim(lockstep=False)
    c = Client(conn, session=3)
    assert c.ask(M.MAV_FTP_OPCODE_READFILE, size=240).data[0] == M.MAV_FTP_ERR_INVALIDDATASIZE
    assert c.ask(M.MAV_FTP_OPCODE_READFILE, size=239).data[0] == M.MAV_FTP_ERR_FILENOTFOUND
    assert c.ask(M.MAV_FTP_OPCODE_OPENFILERO, data=b"/APM/LOGS/00000001.BIN").data[0] == M.MAV_FTP_ERR_FILENOTFOUND
    assert c.ask(M.MAV_FTP_OPCODE_OPENFILERO, data=b"@PARAM/param.pck", size=3).data[0] \
        == M.MAV_FTP_ERR_INVALIDDATASIZE
    assert c.ask(200).data[0] == M.MAV_FTP_ERR_FAIL
    assert c.ask(M.MAV_FTP_OPCODE_OPENFILERO, data=b"@PARAM/param.pck").opcode == M.MAV_FTP_OPCODE_ACK
    r = c.ask(M.MAV_FTP_OPCODE_READFILE, size=239, session=9)
    assert r.opcode == M.MAV_FTP_OPCODE_NAK and r.data[0] == M.MAV_FTP_ERR_INVALIDSESSION
    # on the wire this payload is 3 bytes (MAVLink 2 trims trailing zeros): zero-extended
    # again, a request with opcode None: ACK
    conn.mav.file_transfer_protocol_send(0, 1, 1, [77, 0, 3, 0, 0, 0, 0] + [0] * 244)
    r = c.replies(lambda r: r.seq == 78)[-1]
    assert r.opcode == M.MAV_FTP_OPCODE_ACK
    wait_msg(conn, "HEARTBEAT", 10)           # still alive
    out, err = sim.stop()
    assert "Traceback" not in err and "handler_error" not in out
    assert "bad_ftp=" in out and "NACK InvalidDataSize" in out
