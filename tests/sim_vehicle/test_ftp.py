"""MAVFTP server (sim_vehicle.ftp) as ArduCopter 4.x's GCS_FTP, without a link: the packed
@PARAM/param.pck, the download a ground station makes, the session rules and the NACK for every
malformed request (and no exception for any payload, seeded fuzz)."""

import errno
import random
import struct
import zlib

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from mavobs.model.params import load_vehicle
from sim_vehicle import ftp as F
from sim_vehicle.params import default_table

PARAM_PATH = b"@PARAM/param.pck"


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def table():
    return default_table(load_vehicle("ekbf_smc"))


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def srv(table, clock):
    return F.FtpServer(table, now=clock)


def req(opcode, seq=0, session=7, size=None, offset=0, data=b"", burst_complete=0, req_opcode=0):
    size = len(data) if size is None else size
    return F.Frame(seq, session, opcode, size, req_opcode, burst_complete, offset, data).pack()


def ask(srv, *args, **kw):
    """Send one request from 255:190; the replies as Frames."""
    return [F.Frame.parse(p) for p in srv.handle(255, 190, req(*args, **kw))]


def one(srv, *args, **kw):
    out = ask(srv, *args, **kw)
    assert len(out) == 1, out
    return out[0]


def nack(reply):
    assert reply.opcode == M.MAV_FTP_OPCODE_NAK, reply
    return tuple(reply.data[:reply.size])


def download_burst(srv, path=PARAM_PATH, session=7, burst=239):
    """OpenFileRO, BurstReadFile until EOF (more bursts if one ends full), TerminateSession,
    each request numbered one after the last as MAVProxy does: the client side of 'param ftp'.
    Returns (file bytes, every reply, the TerminateSession's reply)."""
    seq = 0
    r = one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=seq, session=session, data=path)
    assert r.opcode == M.MAV_FTP_OPCODE_ACK and r.size == 4, r
    log = [r]
    buf = bytearray()
    offset = 0
    while True:
        seq += 1
        rs = ask(srv, M.MAV_FTP_OPCODE_BURSTREADFILE, seq=seq, session=session, size=burst, offset=offset)
        log += rs
        done = False
        for r in rs:
            if r.opcode == M.MAV_FTP_OPCODE_ACK:
                assert r.offset == len(buf)
                buf += r.data[:r.size]
            else:
                # at the end after a short packet; at the last full packet's offset otherwise
                assert nack(r) == (M.MAV_FTP_ERR_EOF,) and r.offset <= len(buf)
                done = True
        if done:
            break
        offset = len(buf)
    seq += 1
    t = one(srv, M.MAV_FTP_OPCODE_TERMINATESESSION, seq=seq, session=session)
    return bytes(buf), log, t


def walk(data, read_size):
    """An independent decoder of param.pck that also checks the pad rule: no value crosses a
    ``read_size`` block. Returns (magic, num, total, [(name, type, value, default | None)])."""
    magic, num, total = struct.unpack_from("<HHH", data)
    i, last, out = 6, b"", []
    fmt = {1: "<b", 2: "<h", 3: "<i", 4: "<f"}
    while i < len(data):
        if data[i] == 0:
            i += 1
            continue
        t, flags = data[i] & 0x0F, data[i] >> 4
        common, nlen = data[i + 1] & 0x0F, (data[i + 1] >> 4) + 1
        name = last[:common] + data[i + 2:i + 2 + nlen]
        j = i + 2 + nlen
        size = struct.calcsize(fmt[t])
        if size > 1:
            end = j + size
            assert j // read_size == (end - 1) // read_size, f"{name} value crosses a block"
        v = struct.unpack_from(fmt[t], data, j)[0]
        j += size
        d = None
        if flags & 1:
            d = struct.unpack_from(fmt[t], data, j)[0]
            j += size
        out.append((name.decode(), t, v, d))
        last, i = name, j
    return magic, num, total, out


def f32(v):
    return struct.unpack("<f", struct.pack("<f", v))[0]


# --- the packed file -------------------------------------------------------------------------
def test_burst_download_is_every_parameter_as_mavproxy_decodes_it(srv, table):
    param_ftp = pytest.importorskip("MAVProxy.modules.lib.param_ftp")
    data, log, term = download_burst(srv)
    assert term.opcode == M.MAV_FTP_OPCODE_ACK and srv.fd is None
    # OpenFileRO's ACK: AP_Filesystem_Param::stat's estimate, 12 bytes a parameter (only an
    # estimate: a client reads to the end of file)
    assert struct.unpack("<I", bytes(log[0].data[:4]))[0] == 12 * len(table)
    pd = param_ftp.ftp_param_decode(data)
    assert pd is not None and pd.defaults is None
    got = {n.decode(): v for n, v, _ in pd.params}
    assert list(got) == table.names()
    for n in table.names():
        p = table.param(n)
        assert got[n] == (f32(p.value) if p.ptype == F.M.MAV_PARAM_TYPE_REAL32 else int(p.value)), n
    # types as AP_Param's: INT8 1, INT16 2, INT32 3, FLOAT 4
    types = {n.decode(): t for n, _, t in pd.params}
    assert types["FRAME_CLASS"] == 1 and types["SYSID_THISMAV"] == 2 and types["GUID_OPTIONS"] == 3
    assert types["SIM_MASS"] == 4
    # the burst: sequence numbers follow the request's, the short packet completes it, then
    # NACK EndOfFile at the file's end
    acks = [r for r in log[1:] if r.opcode == M.MAV_FTP_OPCODE_ACK]
    assert [r.seq for r in acks] == list(range(2, 2 + len(acks)))
    assert all(r.session == 7 and r.req_opcode == M.MAV_FTP_OPCODE_BURSTREADFILE for r in acks)
    assert [r.burst_complete for r in acks] == [0] * (len(acks) - 1) + [1]
    eof = log[-1]
    assert eof.seq == acks[-1].seq + 1 and eof.offset == len(data) and eof.burst_complete == 1


@pytest.mark.parametrize("read_size", [239, 200, 64, 17, 7, 5])
def test_pad_bytes_keep_every_value_inside_one_read_block(table, clock, read_size):
    srv = F.FtpServer(table, now=clock)
    data, _, _ = download_burst(srv, burst=read_size)
    magic, num, total, entries = walk(data, read_size)
    assert magic == F.MAGIC and num == total == len(table)
    assert [e[0] for e in entries] == table.names()


def test_name_prefix_compression_and_header(table):
    entries = [("ATC_RAT_RLL_P", 4, 1.0, 1.0), ("ATC_RAT_RLL_I", 4, 2.0, 2.0), ("ATC_RAT", 4, 3.0, 3.0),
               ("ATC_RAT", 4, 4.0, 4.0)]
    b = F.pack_entries(entries, 239, False)
    # second: 12 bytes shared with the first, 'I'; third: a prefix of the second resends its
    # last letter; the same name again likewise
    assert b[0] == 4 and b[1] == 12 << 4 and b[2:15] == b"ATC_RAT_RLL_P"
    j = 2 + 13 + 4
    assert b[j] == 4 and b[j + 1] == 12 and b[j + 2:j + 3] == b"I"
    j += 2 + 1 + 4
    assert b[j + 1] == 6 and b[j + 2:j + 3] == b"T"
    j += 2 + 1 + 4
    assert b[j + 1] == 6 and b[j + 2:j + 3] == b"T" and len(b) == j + 2 + 1 + 4
    _, _, _, got = walk(struct.pack("<HHH", F.MAGIC, 4, 4) + b, 239)
    assert [(n, v) for n, _, v, _ in got] == [(e[0], e[2]) for e in entries]


def test_withdefaults_carries_a_default_only_for_changed_values(srv, table):
    param_ftp = pytest.importorskip("MAVProxy.modules.lib.param_ftp")
    old = table["GUID_TIMEOUT"]
    table.set("GUID_TIMEOUT", 1.5)
    table.set("DISARM_DELAY", 5)
    data, _, _ = download_burst(srv, path=PARAM_PATH + b"?withdefaults=1")
    magic, _, _, entries = walk(data, 239)
    assert magic == F.MAGIC_DEFAULTS
    with_default = {n: d for n, _, _, d in entries if d is not None}
    assert with_default == {"GUID_TIMEOUT": pytest.approx(old), "DISARM_DELAY": 10}
    pd = param_ftp.ftp_param_decode(data)
    vals = {n.decode(): v for n, v, _ in pd.params}
    defs = {n.decode(): v for n, v, _ in pd.defaults}
    assert vals["GUID_TIMEOUT"] == 1.5 and defs["GUID_TIMEOUT"] == pytest.approx(old)
    assert vals["SIM_MASS"] == defs["SIM_MASS"]


def test_start_and_count_arguments(srv, table):
    data, log, term = download_burst(srv, path=PARAM_PATH + b"?start=10&count=5")
    _, num, total, entries = walk(data, 239)
    assert (num, total) == (5, len(table))
    assert [e[0] for e in entries] == table.names()[10:15]
    # ArduCopter 4.x's reply cache: a one-packet burst used seq 2 (data) and 3 (EOF), so the
    # TerminateSession numbered 2 looks like a repeat of the burst and gets its EOF NACK again;
    # the file stays open (no longer than 3 s idle)
    assert log[-1].seq == 3 and nack(term) == (M.MAV_FTP_ERR_EOF,) and term.req_opcode == 15
    assert srv.fd is not None
    srv.handle(255, 190, req(M.MAV_FTP_OPCODE_RESETSESSION, seq=9, session=7))
    # AP_Filesystem_Param::open scans char by char: unknown keys are skipped
    data, _, _ = download_burst(srv, path=PARAM_PATH + b"?foo=1&count=2", session=8)
    assert [e[0] for e in walk(data, 239)[3]] == table.names()[:2]


@pytest.mark.parametrize("query", [b"?start=65535", b"?count=70000", b"?withdefaults=2", b"?start=-1"])
def test_bad_arguments_are_einval(srv, query):
    r = one(srv, M.MAV_FTP_OPCODE_OPENFILERO, data=PARAM_PATH + query)
    assert nack(r) == (M.MAV_FTP_ERR_FAILERRNO, errno.EINVAL)
    assert srv.fd is None


def test_start_beyond_the_parameters_fails_the_read(srv, table):
    assert one(srv, M.MAV_FTP_OPCODE_OPENFILERO, data=PARAM_PATH + b"?start=%d" % len(table)).opcode \
        == M.MAV_FTP_OPCODE_ACK
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=1, size=239)
    assert nack(r) == (M.MAV_FTP_ERR_FAILERRNO, errno.EINVAL)


# --- reads -----------------------------------------------------------------------------------
def test_readfile_download_gap_reads_and_end_of_file(srv):
    whole, _, _ = download_burst(srv)
    assert one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=10, session=9, data=PARAM_PATH).opcode == M.MAV_FTP_OPCODE_ACK
    buf = bytearray(len(whole))
    seq = 11
    # out of order, as a client filling gaps does
    offsets = list(range(0, len(whole), 239))[::-1]
    for ofs in offsets:
        r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=seq, session=9, size=239, offset=ofs)
        seq += 1
        assert r.opcode == M.MAV_FTP_OPCODE_ACK and r.offset == ofs and r.seq == seq
        buf[ofs:ofs + r.size] = r.data[:r.size]
    assert bytes(buf) == whole
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=seq, session=9, size=239, offset=len(whole))
    assert nack(r) == (M.MAV_FTP_ERR_EOF,)
    # the first read fixed the read size: another one is EINVAL (pads must not move)
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=seq + 1, session=9, size=100, offset=0)
    assert nack(r) == (M.MAV_FTP_ERR_FAILERRNO, errno.EINVAL)
    # ... even size 0; before the first read, size 0 reads nothing: end of file
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=seq + 2, session=9, size=0, offset=0)
    assert nack(r) == (M.MAV_FTP_ERR_FAILERRNO, errno.EINVAL)
    one(srv, M.MAV_FTP_OPCODE_TERMINATESESSION, seq=seq + 3, session=9)
    one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=seq + 4, session=9, data=PARAM_PATH)
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=seq + 5, session=9, size=0, offset=0)
    assert nack(r) == (M.MAV_FTP_ERR_EOF,)


def test_a_repeated_request_gets_the_cached_reply(srv):
    a = srv.handle(255, 190, req(M.MAV_FTP_OPCODE_OPENFILERO, seq=4, data=PARAM_PATH))
    b = srv.handle(255, 190, req(M.MAV_FTP_OPCODE_OPENFILERO, seq=4, data=PARAM_PATH))
    assert a == b and F.Frame.parse(a[0]).opcode == M.MAV_FTP_OPCODE_ACK   # not 'already open'
    # a new seq opening again is refused: one file per session
    assert nack(one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=5, data=PARAM_PATH)) == (M.MAV_FTP_ERR_FAIL,)
    # the same seq from another system is a new request
    r = F.Frame.parse(srv.handle(1, 1, req(M.MAV_FTP_OPCODE_NONE, seq=5))[0])
    assert r.opcode == M.MAV_FTP_OPCODE_ACK and r.seq == 6


def test_burst_of_a_file_that_ends_on_a_packet_boundary(table, clock):
    def length(k):                   # the file as packed for reads of k bytes
        f = F.ParamFile(table, {}, "param.pck")
        f.read(0, k)
        return len(f.content())
    size = next(k for k in range(239, 1, -1) if (length(k) - 6) % k == 0)
    srv = F.FtpServer(table, now=clock)
    one(srv, M.MAV_FTP_OPCODE_OPENFILERO, data=PARAM_PATH)
    # from offset 6 in packets that divide the rest: full packets only, then NACK EndOfFile at
    # the last packet's offset (ArduPilot moves it to the end only after a short read)
    rs = ask(srv, M.MAV_FTP_OPCODE_BURSTREADFILE, seq=1, size=size, offset=6)
    acks = rs[:-1]
    assert len(acks) == (length(size) - 6) // size
    assert all(r.opcode == M.MAV_FTP_OPCODE_ACK and r.size == size and not r.burst_complete for r in acks)
    assert nack(rs[-1]) == (M.MAV_FTP_ERR_EOF,) and rs[-1].offset == acks[-1].offset


def test_crc32_is_ardupilots_over_64_byte_reads(srv, table):
    r = one(srv, M.MAV_FTP_OPCODE_CALCFILECRC, data=PARAM_PATH)
    assert r.opcode == M.MAV_FTP_OPCODE_ACK and r.size == 4
    f = F.ParamFile(table, srv.defaults, "param.pck")
    data = f.read(0, 64) + b"".join(f.read(o, 64) for o in range(64, 4096, 64))
    # MAVProxy's 'ftp crclocal' convention: zlib seeded 0xffffffff, result inverted
    crc = zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF
    assert struct.unpack("<I", bytes(r.data[:4]))[0] == crc
    assert nack(one(srv, M.MAV_FTP_OPCODE_CALCFILECRC, seq=1, data=b"/nope")) == (M.MAV_FTP_ERR_FILENOTFOUND,)
    assert srv.fd is None          # the CRC opens its own file, not the session's


def test_list_directory(srv):
    r = one(srv, M.MAV_FTP_OPCODE_LISTDIRECTORY, data=b"/")
    assert r.opcode == M.MAV_FTP_OPCODE_ACK and bytes(r.data[:r.size]) == b"D@PARAM\0"
    assert nack(one(srv, M.MAV_FTP_OPCODE_LISTDIRECTORY, seq=1, data=b"/", offset=1)) == (M.MAV_FTP_ERR_EOF,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_LISTDIRECTORY, seq=2, data=b"@PARAM/")) == (M.MAV_FTP_ERR_FILENOTFOUND,)


# --- sessions --------------------------------------------------------------------------------
def test_one_session_at_a_time_and_a_quiet_one_is_taken_over(srv, clock):
    assert one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=0, session=1, data=PARAM_PATH).opcode == M.MAV_FTP_OPCODE_ACK
    clock.t += 1.0
    assert nack(one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=0, session=2, data=PARAM_PATH)) \
        == (M.MAV_FTP_ERR_INVALIDSESSION,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_READFILE, seq=1, session=2, size=239)) == (M.MAV_FTP_ERR_INVALIDSESSION,)
    # ending another session is ACKed and changes nothing
    assert one(srv, M.MAV_FTP_OPCODE_TERMINATESESSION, seq=2, session=2).opcode == M.MAV_FTP_OPCODE_ACK
    assert one(srv, M.MAV_FTP_OPCODE_RESETSESSION, seq=3, session=2).opcode == M.MAV_FTP_OPCODE_ACK
    assert srv.fd is not None and srv.session == 1
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=1, session=1, size=239)
    assert r.opcode == M.MAV_FTP_OPCODE_ACK
    # 3 s without a reply to session 1: session 2 takes the file over
    clock.t += 3.0
    assert one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=4, session=2, data=PARAM_PATH).opcode == M.MAV_FTP_OPCODE_ACK
    assert srv.session == 2
    assert nack(one(srv, M.MAV_FTP_OPCODE_READFILE, seq=5, session=1, size=239)) == (M.MAV_FTP_ERR_INVALIDSESSION,)
    # its own reset closes it; then reads have no file
    assert one(srv, M.MAV_FTP_OPCODE_RESETSESSION, seq=6, session=2).opcode == M.MAV_FTP_OPCODE_ACK
    assert nack(one(srv, M.MAV_FTP_OPCODE_READFILE, seq=7, session=2, size=239)) == (M.MAV_FTP_ERR_FILENOTFOUND,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_BURSTREADFILE, seq=8, session=2, size=239)) \
        == (M.MAV_FTP_ERR_FILENOTFOUND,)


def test_an_open_never_followed_up_is_closed_for_the_next_open(srv, clock):
    one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=0, session=3, data=PARAM_PATH)
    clock.t += 3.5
    r = one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=9, session=3, data=PARAM_PATH)
    assert r.opcode == M.MAV_FTP_OPCODE_ACK


# --- malformed and unsupported requests ------------------------------------------------------
def test_malformed_requests_get_ardupilots_nack(srv):
    # size beyond the 239 data bytes
    r = one(srv, M.MAV_FTP_OPCODE_READFILE, seq=0, size=240)
    assert nack(r) == (M.MAV_FTP_ERR_INVALIDDATASIZE,) and srv.problem[0] == "size"
    # a path whose length is not 'size' (or size with its NUL)
    assert nack(one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=1, data=PARAM_PATH, size=5)) \
        == (M.MAV_FTP_ERR_INVALIDDATASIZE,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=2, data=b"", size=0)) == (M.MAV_FTP_ERR_INVALIDDATASIZE,)
    # ... but the name with its NUL counted is accepted
    assert one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=3, data=PARAM_PATH + b"\0").opcode == M.MAV_FTP_OPCODE_ACK
    one(srv, M.MAV_FTP_OPCODE_TERMINATESESSION, seq=4)
    # unknown files, other names in @PARAM
    for seq, path in enumerate([b"@PARAM/param.pckx", b"@PARAM/other", b"/APM/LOGS/1.BIN", b"param.pck"], 5):
        assert nack(one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=seq, data=path)) == (M.MAV_FTP_ERR_FILENOTFOUND,)
    # TruncateFile and opcodes ArduPilot does not know: Fail
    for seq, op in enumerate([M.MAV_FTP_OPCODE_TRUNCATEFILE, 16, 17, 100, 127, 130, 255], 20):
        r = one(srv, op, seq=seq, data=PARAM_PATH)
        assert nack(r) == (M.MAV_FTP_ERR_FAIL,) and r.req_opcode == op
    # ACK / NACK sent to the vehicle: eaten, no reply
    assert ask(srv, M.MAV_FTP_OPCODE_ACK, seq=40) == []
    assert ask(srv, M.MAV_FTP_OPCODE_NAK, seq=41) == []
    # None: always ACKed
    assert one(srv, M.MAV_FTP_OPCODE_NONE, seq=42).opcode == M.MAV_FTP_OPCODE_ACK


def test_nothing_is_writable(srv):
    rofs = (M.MAV_FTP_ERR_FAILERRNO, errno.EROFS)
    assert nack(one(srv, M.MAV_FTP_OPCODE_CREATEFILE, seq=0, data=PARAM_PATH)) == rofs
    assert nack(one(srv, M.MAV_FTP_OPCODE_OPENFILEWO, seq=1, data=b"/x.txt")) == rofs
    assert nack(one(srv, M.MAV_FTP_OPCODE_CREATEDIRECTORY, seq=2, data=b"/d")) == rofs
    assert nack(one(srv, M.MAV_FTP_OPCODE_REMOVEFILE, seq=3, data=PARAM_PATH)) == rofs
    assert nack(one(srv, M.MAV_FTP_OPCODE_REMOVEFILE, seq=4, data=b"/x.txt")) == (M.MAV_FTP_ERR_FILENOTFOUND,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_REMOVEDIRECTORY, seq=5, data=b"@PARAM")) == rofs
    assert nack(one(srv, M.MAV_FTP_OPCODE_RENAME, seq=6, data=PARAM_PATH + b"\0@PARAM/b")) == rofs
    assert nack(one(srv, M.MAV_FTP_OPCODE_RENAME, seq=7, data=b"/a\0/b")) == (M.MAV_FTP_ERR_FILENOTFOUND,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_RENAME, seq=8, data=b"/a\0/b", size=3)) == (M.MAV_FTP_ERR_INVALIDDATASIZE,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_WRITEFILE, seq=9, data=b"abc")) == (M.MAV_FTP_ERR_FILENOTFOUND,)
    one(srv, M.MAV_FTP_OPCODE_OPENFILERO, seq=10, data=PARAM_PATH)
    assert nack(one(srv, M.MAV_FTP_OPCODE_WRITEFILE, seq=11, data=b"abc")) == (M.MAV_FTP_ERR_FAIL,)
    assert nack(one(srv, M.MAV_FTP_OPCODE_CREATEFILE, seq=12, data=b"/x")) == (M.MAV_FTP_ERR_FAIL,)


def test_truncated_and_odd_payloads(srv):
    # a payload shorter than 251 bytes (trimmed zeros): zero-extended, a valid request
    full = req(M.MAV_FTP_OPCODE_OPENFILERO, seq=0, data=PARAM_PATH)
    r = [F.Frame.parse(p) for p in srv.handle(255, 190, list(full[:12 + len(PARAM_PATH)]))]
    assert r[0].opcode == M.MAV_FTP_OPCODE_ACK
    # a header cut short: zeros, opcode None -> ACK
    # (session 7, the open one: another session would be InvalidSession)
    assert F.Frame.parse(srv.handle(255, 190, [5, 0, 7])[0]).opcode == M.MAV_FTP_OPCODE_ACK
    # not bytes at all: no reply, no exception
    assert srv.handle(255, 190, [300] * 251) == [] and srv.problem[0] == "payload"
    assert srv.handle(255, 190, None) == []
    # longer than 251: the rest is ignored
    assert len(srv.handle(255, 190, list(req(M.MAV_FTP_OPCODE_NONE, seq=9)) + [1] * 10)[0]) == F.PAYLOAD_LEN


def test_seeded_fuzz_never_raises_and_every_reply_is_a_whole_payload(table, clock):
    rng = random.Random(20261218)
    srv = F.FtpServer(table, now=clock)
    ops = list(range(17)) + [128, 129, 200]
    for i in range(4000):
        clock.t += rng.choice([0.0, 0.01, 0.5, 4.0])
        if rng.random() < 0.3:
            payload = [rng.randrange(256) for _ in range(rng.randrange(0, 260))]
        else:
            data = rng.choice([PARAM_PATH, PARAM_PATH + b"?withdefaults=1", b"/", b"@PARAM", b"",
                               bytes(rng.randrange(256) for _ in range(rng.randrange(0, 239)))])
            payload = req(rng.choice(ops), seq=rng.randrange(65536), session=rng.randrange(4),
                          size=rng.choice([len(data), rng.randrange(256)]), offset=rng.choice(
                              [0, 6, 239, rng.randrange(2 ** 32)]), data=data)
        out = srv.handle(rng.randrange(256), rng.randrange(256), payload)
        assert all(len(p) == F.PAYLOAD_LEN for p in out)
        for p in out:
            r = F.Frame.parse(p)
            assert r.opcode in (M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK, 0) and r.size <= F.DATA_LEN
