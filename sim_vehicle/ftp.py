"""MAVFTP (FILE_TRANSFER_PROTOCOL) as ArduCopter 4.x's GCS_FTP serves it, with the one file a
ground station fetches: ``@PARAM/param.pck``, the parameters packed as AP_Filesystem_Param
packs them. MAVProxy, Mission Planner and QGroundControl download parameters this way first;
an autopilot that never answers made MAVProxy wait out its FTP retries (about 12 s) before it
fell back to PARAM_REQUEST_LIST.

The request and the reply share one layout (mavlink.io services/ftp; the 251-byte payload):
seq uint16, session, opcode, size, req_opcode, burst_complete, pad, offset uint32, data[239].
A reply carries seq + 1, the request's session, req_opcode = the request's opcode.

ArduPilot 4.x behaviour kept here (GCS_FTP.cpp):
- one session at a time: a file open for session S refuses another session with
  NACK InvalidSession while S was answered in the last 3 s, and is closed for a newcomer after
  that; TerminateSession / ResetSessions of another session are ACKed and change nothing;
- a request repeated with the seq just answered gets the cached last reply again (the cache
  follows the burst's own numbering: after a one-packet burst a client's next request, numbered
  burst + 1, collides with it and gets the EOF NACK back, as from ArduCopter);
- size > 239: NACK InvalidDataSize; a path whose NUL does not match ``size``:
  InvalidDataSize; an unknown opcode: NACK Fail; ACK / NACK sent to the vehicle: no reply;
- OpenFileRO ACKs with the size estimate ``12 * parameters`` (AP_Filesystem_Param::stat);
  ``?start=N&count=C&withdefaults=0|1`` as AP_Filesystem_Param::open parses them (a bad
  value: NACK FailErrno EINVAL);
- reads: the first read fixes the read size, a later read of another size fails (EINVAL),
  so the pad bytes that keep a value inside one block never move; ReadFile past the end:
  NACK EndOfFile; BurstReadFile sends up to 500 packets, seq + 1 each, burst_complete on a
  short one or the last, then NACK EndOfFile when the file ended (at the end after a short
  packet, at the last full packet's offset otherwise);
- CalcFileCRC32: crc_crc32 (zlib's table, seed 0, no final inversion) over the file read in
  64-byte blocks; ListDirectory of the root lists ``D@PARAM``; @PARAM itself cannot be listed.
Divergence: nothing is writable (no SD card, no parameter upload): CreateFile, OpenFileWO,
CreateDirectory and removing or renaming the parameter file get NACK FailErrno EROFS; other
paths do not exist (FileNotFound). The file is packed from the live values at its first read.
"""

from __future__ import annotations

import errno as E
import re
import struct
import time
import zlib

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
HEADER = struct.Struct("<HBBBBBxI")        # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
PAYLOAD_LEN = 251
DATA_LEN = PAYLOAD_LEN - HEADER.size       # 239
SESSION_TIMEOUT_S = 3.0                    # FTP_SESSION_TIMEOUT (3000 ms)
BURST_PACKETS = 500                        # packets per BurstReadFile (transfer_size)
CRC_BLOCK = 64                             # AP_Filesystem::crc32 read size
PARAM_DIR = "@PARAM"
PARAM_FILE = "param.pck"
MAGIC, MAGIC_DEFAULTS = 0x671B, 0x671C
#: MAV_PARAM_TYPE -> AP_Param type (INT8 1, INT16 2, INT32 3, FLOAT 4) and its little-endian form
AP_TYPE = {M.MAV_PARAM_TYPE_INT8: 1, M.MAV_PARAM_TYPE_INT16: 2, M.MAV_PARAM_TYPE_INT32: 3,
           M.MAV_PARAM_TYPE_REAL32: 4}
AP_FORMAT = {1: "<b", 2: "<h", 3: "<i", 4: "<f"}
AP_RANGE = {1: (-128, 127), 2: (-32768, 32767), 3: (-2 ** 31, 2 ** 31 - 1)}
FLT_EPSILON = 1.1920929e-07                # is_equal() of two floats

OP_NAMES = {v: k[len("MAV_FTP_OPCODE_"):] for k, v in vars(M).items()
            if k.startswith("MAV_FTP_OPCODE_") and k != "MAV_FTP_OPCODE_ENUM_END"}
# opcodes that write: nothing here can be written
WRITE_OPS = {M.MAV_FTP_OPCODE_CREATEFILE, M.MAV_FTP_OPCODE_OPENFILEWO, M.MAV_FTP_OPCODE_CREATEDIRECTORY,
             M.MAV_FTP_OPCODE_REMOVEFILE, M.MAV_FTP_OPCODE_REMOVEDIRECTORY}


class Frame:
    """One FTP payload (request or reply); ``data`` is always the whole 239 bytes."""

    __slots__ = ("seq", "session", "opcode", "size", "req_opcode", "burst_complete", "offset", "data")

    def __init__(self, seq=0, session=0, opcode=0, size=0, req_opcode=0, burst_complete=0, offset=0,
                 data=b""):
        self.seq, self.session, self.opcode, self.size = seq, session, opcode, size
        self.req_opcode, self.burst_complete, self.offset = req_opcode, burst_complete, offset
        self.data = bytearray(bytes(data)[:DATA_LEN].ljust(DATA_LEN, b"\0"))

    @classmethod
    def parse(cls, payload) -> "Frame":
        """From a FILE_TRANSFER_PROTOCOL payload (pymavlink's list of 251 ints; anything shorter,
        e.g. a MAVLink 2 packet trimmed by a sender, is zero-extended as the wire format says)."""
        raw = bytes(bytearray(payload))[:PAYLOAD_LEN].ljust(PAYLOAD_LEN, b"\0")
        f = cls(*HEADER.unpack_from(raw))
        f.data[:] = raw[HEADER.size:]
        return f

    def pack(self) -> bytes:
        return HEADER.pack(self.seq & 0xFFFF, self.session & 0xFF, self.opcode, self.size & 0xFF,
                           self.req_opcode & 0xFF, 1 if self.burst_complete else 0,
                           self.offset & 0xFFFFFFFF) + bytes(self.data)

    def __repr__(self) -> str:
        return (f"Frame(seq={self.seq}, session={self.session}, op={OP_NAMES.get(self.opcode, self.opcode)}, "
                f"size={self.size}, req={OP_NAMES.get(self.req_opcode, self.req_opcode)}, "
                f"bc={self.burst_complete}, offset={self.offset})")


# --- the packed parameter file ------------------------------------------------------------
def pack_entries(entries, read_size: int, with_defaults: bool) -> bytes:
    """The per-parameter part of param.pck (after its 6-byte header). ``entries``: (name,
    AP type, value, default). Each entry: type | flags << 4 (bit 0: a default follows the
    value), common_len | (name_len - 1) << 4 (name bytes shared with the previous name, then
    the rest), the name's rest, the value (and the default when it differs). Zero pad bytes
    go before an entry whose value would straddle a ``read_size`` block boundary."""
    out = bytearray()
    last = b""
    for name, t, value, default in entries:
        nb = name.encode("ascii")[:16]
        common = 0
        while common < min(len(nb), len(last)) and nb[common] == last[common]:
            common += 1
        if common == len(nb):           # nothing left of the name: resend its last byte
            common -= 1
        tail = nb[common:]
        fmt = AP_FORMAT[t]
        tlen = struct.calcsize(fmt)
        add_default = with_defaults and abs(float(value) - float(default)) > FLT_EPSILON
        plen = 2 + len(tail) + tlen * (2 if add_default else 1)
        if tlen > 1:
            end_mod = (len(out) + 6 + plen) % read_size
            if 0 < end_mod < tlen:
                out += bytes(tlen - end_mod)
        out += bytes([t | (int(add_default) << 4), common | ((len(tail) - 1) << 4)]) + tail
        out += _pack_value(t, value)
        if add_default:
            out += _pack_value(t, default)
        last = nb
    return bytes(out)


def _pack_value(t: int, v: float) -> bytes:
    if t == 4:
        return struct.pack("<f", float(v))
    lo, hi = AP_RANGE[t]
    return struct.pack(AP_FORMAT[t], max(lo, min(hi, int(v))))


_ULONG = re.compile(r"\s*([+-]?)(\d*)")


def _strtoul(s: str) -> int:
    """C's strtoul: leading digits, 0 when none; a negative number wraps (here: huge)."""
    sign, digits = _ULONG.match(s).groups()
    v = int(digits) if digits else 0
    return 2 ** 64 - v if sign == "-" and v else v


class ParamFile:
    """One open @PARAM/param.pck: its URI arguments, the read size of its first read and the
    bytes packed then. ``open`` raises OSError(EINVAL) for a bad argument."""

    def __init__(self, table, defaults: dict, query: str):
        self.table, self.defaults = table, defaults
        self.start = self.count = 0
        self.with_defaults = False
        self.read_size = None
        self._data = None
        i = query.find("?")
        while 0 <= i < len(query):          # AP_Filesystem_Param::open's scan, char by char
            i += 1
            rest = query[i:]
            key = next((k for k in ("start=", "count=", "withdefaults=") if rest.startswith(k)), None)
            if key is None:
                continue
            v = _strtoul(rest[len(key):])
            if (key == "withdefaults=" and v > 1) or v >= 0xFFFF:
                raise OSError(E.EINVAL, "bad param.pck argument")
            if key == "start=":
                self.start = v
            elif key == "count=":
                self.count = v
            else:
                self.with_defaults = v == 1
            i = query.find("&", i + len(key))

    def content(self) -> bytes:
        if self._data is None:
            t = self.table
            names = t.names()[self.start:]
            if self.count:
                names = names[:self.count]
            entries = [(n, AP_TYPE.get(t.param(n).ptype, 4), t[n], self.defaults.get(n, t[n])) for n in names]
            total = len(t)
            hdr = struct.pack("<HHH", MAGIC_DEFAULTS if self.with_defaults else MAGIC,
                              len(entries), total)
            self._data = hdr + pack_entries(entries, self.read_size or DATA_LEN, self.with_defaults)
        return self._data

    def read(self, offset: int, count: int) -> bytes:
        """AP_Filesystem_Param::read at ``offset``; OSError(EINVAL) for a second read size or a
        start beyond the parameters."""
        if self.read_size is None and count > 0:
            self.read_size = count
        if self.read_size is not None and count != self.read_size:
            raise OSError(E.EINVAL, "another read size")
        if offset < 6 and len(self.table) <= self.start:
            raise OSError(E.EINVAL, "start beyond the parameters")
        if count == 0:
            return b""
        return self.content()[offset:offset + count]


def crc_crc32(data: bytes) -> int:
    """ArduPilot's crc_crc32(0, ...): the reflected CRC-32 table, seed 0, no final inversion."""
    return zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF


# --- the server ----------------------------------------------------------------------------
class FtpServer:
    """ArduCopter 4.x's single-session MAVFTP server over the parameter table ``params``.
    :meth:`handle` takes a request payload and gives the reply payloads (251 bytes each) in
    the order they are sent; it never raises for any payload. ``now`` is the wall clock the
    3 s session timeout runs on (a ground station's, not simulated, time)."""

    def __init__(self, params, now=time.monotonic):
        self.params = params
        self.defaults = {n: params[n] for n in params.names()}   # the boot values
        self._now = now
        self.fd: ParamFile | None = None
        self.session = -1               # the session that opened fd
        self.last_send = None           # wall time of the last reply (None: idle, terminated)
        self._last = None               # (sysid, compid, Frame): the last reply, for repeats
        self.problem: tuple[str, str] | None = None  # (reason, text): the last request refused

    # replies ---------------------------------------------------------------------------
    def _push(self, reply: Frame) -> bytes:
        self.last_send = None if reply.req_opcode == M.MAV_FTP_OPCODE_TERMINATESESSION else self._now()
        return reply.pack()

    @staticmethod
    def _nack(reply: Frame, err: int, os_errno: int = 0) -> None:
        """GCS_FTP::ftp_error: ENOENT -> FileNotFound, EEXIST -> FileExists, other errnos
        travel after FailErrno."""
        if err == M.MAV_FTP_ERR_FAILERRNO and os_errno == E.ENOENT:
            err = M.MAV_FTP_ERR_FILENOTFOUND
        elif err == M.MAV_FTP_ERR_FAILERRNO and os_errno == E.EEXIST:
            err = M.MAV_FTP_ERR_FILEEXISTS
        reply.opcode = M.MAV_FTP_OPCODE_NAK
        reply.data[0] = err
        reply.size = 1
        if err == M.MAV_FTP_ERR_FAILERRNO:
            reply.data[1] = os_errno & 0xFF
            reply.size = 2

    def _close(self) -> None:
        self.fd = None
        self.session = -1

    # requests --------------------------------------------------------------------------
    def handle(self, sysid: int, compid: int, payload) -> list[bytes]:
        self.problem = None
        try:
            req = Frame.parse(payload)
        except (TypeError, ValueError, OverflowError):
            self.problem = ("payload", "payload is not 251 bytes")
            return []
        last = self._last
        if (last is not None and last[0] == sysid and last[1] == compid
                and last[2].session == req.session and req.seq + 1 == last[2].seq):
            return [self._push(last[2])]          # a repeat of the request just answered
        reply = Frame(seq=(req.seq + 1) & 0xFFFF, session=req.session, req_opcode=req.opcode)
        self._last = (sysid, compid, reply)
        if req.size > DATA_LEN:
            self.problem = ("size", f"size {req.size} > {DATA_LEN}: NACK InvalidDataSize")
            self._nack(reply, M.MAV_FTP_ERR_INVALIDDATASIZE)
            return [self._push(reply)]
        now = self._now()
        active = self.last_send is not None and now - self.last_send < SESSION_TIMEOUT_S
        other = req.session != self.session
        if other and req.opcode in (M.MAV_FTP_OPCODE_TERMINATESESSION, M.MAV_FTP_OPCODE_RESETSESSION):
            reply.opcode = M.MAV_FTP_OPCODE_ACK   # another session's end: nothing to do
        elif self.fd is not None and other and active:
            self.problem = ("session", f"session {req.session} while session {self.session} is open: "
                                       "NACK InvalidSession")
            self._nack(reply, M.MAV_FTP_ERR_INVALIDSESSION)
        else:
            if self.fd is not None and other:
                self._close()                     # the old session went quiet: taken over
            out = self._dispatch(req, reply, now)
            if out is not None:
                return out
            if reply.opcode == 0:                 # an ACK / NACK sent to us: eaten
                return []
        return [self._push(reply)]

    def _dispatch(self, req: Frame, reply: Frame, now: float) -> list[bytes] | None:
        """Run ``req`` into ``reply``; a list when the replies were pushed here (bursts)."""
        op = req.opcode
        if op == M.MAV_FTP_OPCODE_NONE:
            reply.opcode = M.MAV_FTP_OPCODE_ACK
        elif op in (M.MAV_FTP_OPCODE_TERMINATESESSION, M.MAV_FTP_OPCODE_RESETSESSION):
            self._close()
            reply.opcode = M.MAV_FTP_OPCODE_ACK
        elif op == M.MAV_FTP_OPCODE_LISTDIRECTORY:
            self._list_dir(req, reply)
        elif op == M.MAV_FTP_OPCODE_OPENFILERO:
            self._open_ro(req, reply, now)
        elif op == M.MAV_FTP_OPCODE_READFILE:
            if self._readable(reply):
                try:
                    data = self.fd.read(req.offset, min(DATA_LEN, req.size))
                except OSError as exc:
                    self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, exc.errno)
                    return None
                if not data:
                    self._nack(reply, M.MAV_FTP_ERR_EOF)
                    return None
                reply.opcode, reply.offset, reply.size = M.MAV_FTP_OPCODE_ACK, req.offset, len(data)
                reply.data[:] = data.ljust(DATA_LEN, b"\0")
        elif op == M.MAV_FTP_OPCODE_BURSTREADFILE:
            return self._burst(req, reply)
        elif op in (M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK):
            pass                                  # not expected from a client: no reply
        elif op == M.MAV_FTP_OPCODE_WRITEFILE:
            # never open for writing: FileNotFound without a file, Fail in read mode
            self._nack(reply, M.MAV_FTP_ERR_FILENOTFOUND if self.fd is None else M.MAV_FTP_ERR_FAIL)
        elif op in WRITE_OPS:
            self._write_op(req, reply)
        elif op == M.MAV_FTP_OPCODE_RENAME:
            self._rename(req, reply)
        elif op == M.MAV_FTP_OPCODE_CALCFILECRC:
            self._crc(req, reply)
        else:                                     # TruncateFile, unknown opcodes
            self.problem = (f"op{op}", f"unsupported opcode {op}: NACK Fail")
            self._nack(reply, M.MAV_FTP_ERR_FAIL)
        return None

    def _path(self, req: Frame, reply: Frame) -> str | None:
        """The request's path (GCS_FTP's check_name_len: ``size`` is the name's length, or its
        length with the NUL when the data's last byte is NUL), else NACK InvalidDataSize."""
        d = req.data
        n = d.find(0)
        n = DATA_LEN if n < 0 else n
        if req.size == 0 or not (n == req.size or (req.size - n == 1 and d[DATA_LEN - 1] == 0)):
            self.problem = ("path", f"{OP_NAMES.get(req.opcode, req.opcode)} path length {n} != size {req.size}: "
                                     "NACK InvalidDataSize")
            self._nack(reply, M.MAV_FTP_ERR_INVALIDDATASIZE)
            return None
        return bytes(d[:min(n, DATA_LEN - 1)]).decode("latin-1")

    @staticmethod
    def _param_query(path: str) -> str | None:
        """'param.pck?...' for a path of the parameter file (AP_Filesystem_Param's
        check_file_name after the backend's '@PARAM/' prefix), else None."""
        pre = PARAM_DIR + "/"
        if not path.startswith(pre):
            return None
        rest = path[len(pre):]
        if rest == PARAM_FILE or rest.startswith(PARAM_FILE + "?"):
            return rest
        return None

    def _exists(self, path: str) -> bool:
        return self._param_query(path) is not None or path.rstrip("/") == PARAM_DIR

    def _param_file(self, req: Frame, reply: Frame) -> "ParamFile | None":
        """The parameter file the request's path names, or None with the NACK already in
        ``reply`` (a bad path, a file that is not there, a bad query)."""
        path = self._path(req, reply)
        if path is None:
            return None
        query = self._param_query(path)
        if query is None:
            self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, E.ENOENT)
            return None
        try:
            return ParamFile(self.params, self.defaults, query)
        except OSError as exc:
            self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, exc.errno)
            return None

    def _open_ro(self, req: Frame, reply: Frame, now: float) -> None:
        if self.fd is not None and (self.last_send is None or now - self.last_send > SESSION_TIMEOUT_S):
            self._close()            # the client never took its open reply: close it
        if self.fd is not None:
            self._nack(reply, M.MAV_FTP_ERR_FAIL)
            return
        f = self._param_file(req, reply)
        if f is None:
            return
        self.fd, self.session = f, req.session
        reply.opcode, reply.size = M.MAV_FTP_OPCODE_ACK, 4
        reply.data[:4] = struct.pack("<I", 12 * len(self.params))   # stat's size estimate

    def _readable(self, reply: Frame) -> bool:
        if self.fd is None:
            self._nack(reply, M.MAV_FTP_ERR_FILENOTFOUND)
            return False
        return True                  # the only file that opens is read-only

    def _burst(self, req: Frame, reply: Frame) -> list[bytes] | None:
        max_read = req.size or DATA_LEN
        if not self._readable(reply):
            return None
        out = []
        pos = req.offset
        for i in range(BURST_PACKETS):
            try:
                data = self.fd.read(pos, min(DATA_LEN, max_read))
            except OSError as exc:
                self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, exc.errno)
                break
            reply.data[:] = data.ljust(DATA_LEN, b"\0")
            if not data:
                self._nack(reply, M.MAV_FTP_ERR_EOF)
                break
            reply.opcode = M.MAV_FTP_OPCODE_ACK
            reply.offset = req.offset + i * max_read
            reply.burst_complete = int(len(data) < max_read or i == BURST_PACKETS - 1)
            reply.size = len(data)
            out.append(self._push(reply))
            pos += len(data)
            if len(data) < max_read:
                reply.offset += len(data)        # the EOF NACK that follows names the end
            reply.seq = (reply.seq + 1) & 0xFFFF
        if reply.opcode == M.MAV_FTP_OPCODE_NAK:
            out.append(self._push(reply))
        return out

    def _list_dir(self, req: Frame, reply: Frame) -> None:
        reply.offset = req.offset
        path = self._path(req, reply)
        if path is None:
            return
        if len(path) > 1 and path.endswith("/"):
            path = path[:-1]
        if path not in ("", "/"):
            # @PARAM has no opendir (AP_Filesystem_Param), nothing else exists
            self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, E.ENOENT)
            return
        entries = [f"D{PARAM_DIR}"][req.offset:]   # offset: entries to skip
        buf = bytearray()
        for e in entries:
            b = e.encode("ascii")
            if len(buf) + len(b) >= DATA_LEN:
                break
            buf += b + b"\0"
        if not buf:
            self._nack(reply, M.MAV_FTP_ERR_EOF)
            return
        reply.opcode, reply.size = M.MAV_FTP_OPCODE_ACK, len(buf)
        reply.data[:] = bytes(buf).ljust(DATA_LEN, b"\0")

    def _write_op(self, req: Frame, reply: Frame) -> None:
        op = req.opcode
        if op in (M.MAV_FTP_OPCODE_CREATEFILE, M.MAV_FTP_OPCODE_OPENFILEWO) and self.fd is not None:
            self._nack(reply, M.MAV_FTP_ERR_FAIL)    # one file per session
            return
        path = self._path(req, reply)
        if path is None:
            return
        removes = op in (M.MAV_FTP_OPCODE_REMOVEFILE, M.MAV_FTP_OPCODE_REMOVEDIRECTORY)
        if removes and not self._exists(path):
            self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, E.ENOENT)
        else:
            self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, E.EROFS)

    def _rename(self, req: Frame, reply: Frame) -> None:
        d = req.data
        n1 = d.find(0, 0, DATA_LEN - 2)
        n1 = DATA_LEN - 2 if n1 < 0 else n1
        n2 = d.find(0, n1 + 1)
        n2 = (DATA_LEN if n2 < 0 else n2) - (n1 + 1)
        with_nul = req.size - (n1 + n2) == 2 and d[DATA_LEN - 1] == 0
        if d[n1] != 0 or (n1 + n2 + 1 != req.size and not with_nul) or req.size == 0:
            self.problem = ("path", f"RENAME names do not match size {req.size}: NACK InvalidDataSize")
            self._nack(reply, M.MAV_FTP_ERR_INVALIDDATASIZE)
            return
        src = bytes(d[:n1]).decode("latin-1")
        self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, E.EROFS if self._exists(src) else E.ENOENT)

    def _crc(self, req: Frame, reply: Frame) -> None:
        f = self._param_file(req, reply)
        if f is None:
            return
        try:
            data = bytearray()
            while chunk := f.read(len(data), CRC_BLOCK):
                data += chunk
        except OSError as exc:
            self._nack(reply, M.MAV_FTP_ERR_FAILERRNO, exc.errno)
            return
        reply.data[:] = bytes(DATA_LEN)
        reply.data[:4] = struct.pack("<I", crc_crc32(bytes(data)))
        reply.opcode, reply.size = M.MAV_FTP_OPCODE_ACK, 4
