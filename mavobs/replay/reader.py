"""Tlog reading through pymavlink only (no hand-written framing, CRC or tlog parsing).

:func:`read_tlog` yields every record pymavlink's ``mavutil.mavlogfile`` decodes from a tlog
(8-byte big-endian microsecond stamp before each raw MAVLink packet), MAVLink 1, 2 or both
mixed, with robust parsing so corrupt bytes come back as ``BAD_DATA`` records and are counted
in a :class:`~mavobs.replay.damage.Damage` instead of stopping the read. It reads them as
mavlogfile does (:class:`_TlogFile`: the same stamp steps, the dialect's parser fed the same
chunks) on a memory map of the file, without importing ``mavutil``.

The parser is pymavlink's MAVLink 2 ``ardupilotmega`` dialect (a superset of ``common``; it
parses MAVLink 1 frames as well), set on the reader explicitly rather than through
``mavutil``'s process-wide ``MAVLINK20`` environment switch, so reading a log never changes the
dialect of other links in the process.

pymavlink skips bytes after a corrupt record until it finds an 8-byte stamp within 3 days of
the last decoded record's (its reference). The read starts with a reference found first: the
stamp of the first three CRC-checked records that agree (:func:`_find_reference`), so leading
junk (a chance packet there has a garbage stamp) is skipped as pymavlink skips junk between
records, instead of becoming the reference and hiding the log; the skipped bytes are counted.
Trailing zero bytes are counted as padding, not as a truncated record.

Records of message types replay does not read (everything but :data:`EAGER_TYPES`) are
not decoded: pymavlink frames them as always, their header gives the id, and pymavlink's own CRC
(``x25crc`` with the type's CRC extra) is checked as its ``decode`` checks it; when that check
passes the record comes back as a :class:`LazyMessage`, which decodes itself with pymavlink on
the first access to a field, so a consumer sees the same message either way. Anything that does
not pass (a CRC failure, a length that disagrees, an unknown id, a bad header) goes through
pymavlink's ``decode`` unchanged, so every BAD_DATA record, CRC failure and unknown id is
counted exactly as before. On the 2015 fixture (83 % of its records are types replay does not
read) this cut the read by about a third.

A file that decodes to no MAVLink at all (no packet whose CRC was checked: an unknown message
id is decoded without one) is one clear :class:`NotATlogError`.
"""

from __future__ import annotations

import mmap
import os
import stat
import struct
from collections.abc import Callable, Collection, Iterator

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.errors import UserError
from mavobs.replay.damage import Damage

#: decide "not a tlog" after this many bytes without one decoded message
PROBE_BYTES = 64 * 1024
#: or at the end, when fewer than this many records decoded and under 1 % of records
MIN_DECODED = 20
#: pymavlink's scan_timestamp window (3 days) and the run that moves the reference stamp
SCAN_WINDOW_S = 3 * 24 * 60 * 60
REFERENCE_RUN = 3
#: look this far into the file for the first REFERENCE_RUN records that agree (the reference
#: stamp of the read); leading junk longer than this is read at face value
RESYNC_BYTES = 1024 * 1024
#: a trailing run of zero bytes this long or longer, from a record boundary, is padding
#: (a preallocated or zero-filled file), not a truncated record
MIN_PADDING = 16


class ReplayError(UserError):
    """A replay input the user must fix (missing file, not a tlog, ambiguous vehicle...)."""


class NotATlogError(ReplayError):
    """The file is not a MAVLink telemetry log."""


def _sniff(path: str) -> str:
    """A hint about what a non-tlog file is, from its first bytes ('' if nothing obvious)."""
    with open(path, "rb") as f:
        head = f.read(512)
    if not head.strip(b"\0"):
        return " (it is all zero bytes)"
    if head.startswith(b"ULog"):
        return " (it is a PX4 ULog: `mavobs replay` reads it as one; read_tlog reads tlogs only)"
    if head[:2] == b"\xa3\x95":
        return " (it looks like an ArduPilot DataFlash .bin log, not a telemetry log)"
    if head.startswith(b"\x89PNG"):
        return " (it is a PNG image)"
    try:
        head.decode("utf-8")
        return " (it is text)"
    except UnicodeDecodeError:
        return ""


def _crc_checked(msg) -> bool:
    """A decoded message whose CRC pymavlink checked: not BAD_DATA, not an unknown id (those
    are returned without a CRC check, as MAVLink_unknown with type 'UNKNOWN_<id>')."""
    return msg._type != "BAD_DATA" and not msg._type.startswith("UNKNOWN_")


def unknown_id(msg) -> int:
    """The message id of an unknown message (its get_msgId() is -2 for every id)."""
    try:
        return int(msg._type[len("UNKNOWN_"):])
    except ValueError:
        return msg.get_msgId()


#: message types decoded as they are read (what replay's collector reads: its _WANTED); any
#: other type is a :class:`LazyMessage`, decoded on first use. Only speed depends on this set,
#: never a result
EAGER_TYPES = frozenset(("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "HEARTBEAT",
                         "SERVO_OUTPUT_RAW", "ATTITUDE_TARGET", "PARAM_VALUE", "STATUSTEXT",
                         "EXTENDED_SYS_STATE", "ODOMETRY"))
_STAMP_AT = struct.Struct(">Q").unpack_from
_MAP = mavlink2.mavlink_map
_X25 = mavlink2.x25crc
_V2 = mavlink2.PROTOCOL_MARKER_V2
_SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
_SIG_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN


class LazyMessage(mavlink2.MAVLink_message):
    """A record whose header and CRC pymavlink's checks passed, not decoded yet: ``_type``,
    ``_msgbuf``, ``get_type()``, ``get_msgId()``, ``get_srcSystem()``/``get_srcComponent()``
    (and the tlog's ``_timestamp``) without decoding; any other attribute decodes it with
    pymavlink's ``MAVLink.decode``, after which it *is* that message (its class and fields)."""

    def __init__(self, mav, msgbuf: bytearray, msgtype, msgid: int, sysid: int, compid: int):
        # MAVLink_message.__init__ is skipped on purpose: its fields come from the decode
        self._lazy = (mav, msgid, sysid, compid)
        self._msgbuf = msgbuf
        self._type = msgtype.msgname

    def get_type(self) -> str:
        return self._type

    def get_msgId(self) -> int:
        return self._lazy[1]

    def get_srcSystem(self) -> int:
        return self._lazy[2]

    def get_srcComponent(self) -> int:
        return self._lazy[3]

    def __getattr__(self, name: str):
        # only called for an attribute the object does not have: decode, become the message
        d = self.__dict__
        if name.startswith("__") or "_lazy" not in d:
            raise AttributeError(name)
        real = mavlink2.MAVLink.decode(d["_lazy"][0], d["_msgbuf"])
        kept = {k: d[k] for k in ("_timestamp", "_posted", "_link") if k in d}
        d.clear()
        d.update(real.__dict__)
        d.update(kept)
        self.__class__ = real.__class__
        return getattr(self, name)


class _Parser(mavlink2.MAVLink):
    """pymavlink's parser; a record of a type outside ``eager`` whose CRC checks is returned
    as a :class:`LazyMessage` instead of being decoded (see the module's docstring)."""

    def __init__(self, eager: frozenset[int]):
        super().__init__(None, srcSystem=255, srcComponent=0)
        self.robust_parsing = True
        self._eager = eager

    def decode(self, msgbuf: bytearray):
        n = len(msgbuf)
        if msgbuf[0] == _V2:
            if n < 12:
                return super().decode(msgbuf)
            msgid = msgbuf[7] | (msgbuf[8] << 8) | (msgbuf[9] << 16)
            sig = _SIG_LEN if msgbuf[2] & _SIGNED else 0
            head, sysid, compid = 10, msgbuf[5], msgbuf[6]
        else:
            if n < 8:
                return super().decode(msgbuf)
            msgid, sig, head, sysid, compid = msgbuf[5], 0, 6, msgbuf[3], msgbuf[4]
        msgtype = _MAP.get(msgid)
        if msgtype is None or msgid in self._eager or msgbuf[1] != n - head - 2 - sig \
                or self.signing.secret_key is not None:
            return super().decode(msgbuf)
        end = n - sig
        crcbuf = msgbuf[1:end - 2]
        crcbuf.append(msgtype.crc_extra)
        if _X25(crcbuf).crc != msgbuf[end - 2] | (msgbuf[end - 1] << 8):
            return super().decode(msgbuf)      # pymavlink's own verdict (BAD_DATA, or accepted)
        return LazyMessage(self, msgbuf, msgtype, msgid, sysid, compid)


def _ids(types) -> frozenset[int]:
    """Message ids of the type names ``types`` (None: every id, nothing lazy)."""
    if types is None:
        return frozenset(_MAP)
    return frozenset(i for i, c in _MAP.items() if c.msgname in types)


_EAGER_IDS = _ids(EAGER_TYPES)


class _TlogFile:
    """A tlog read record by record the way pymavlink's ``mavutil.mavlogfile`` reads one
    (its ``pre_message`` / ``recv_msg`` / ``scan_timestamp`` / ``post_message``, tlog format),
    on a memory map of the file instead of a file object, with the dialect's parser
    (:class:`_Parser`, robust parsing) fed exactly the chunks mavlogfile feeds it
    (``bytes_needed()`` at a time). ``mavutil`` itself is not imported: it loads its default
    MAVLink 1 dialect and the link machinery a log does not use (docs/replay_speed.md).

    Records of types outside ``eager`` (ids) are left undecoded (:class:`LazyMessage`)."""

    def __init__(self, path: str, eager: frozenset[int] = _EAGER_IDS):
        self._fh = open(path, "rb")
        self.filesize = os.fstat(self._fh.fileno()).st_size
        self.data = (mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
                     if self.filesize else b"")
        self.pos = 0            # file offset of the next byte to read
        self.mav = _Parser(eager)
        self._last_timestamp: float | None = None      # the scan's reference stamp
        self._last_bad = False                          # the last record was BAD_DATA
        self._timestamp = 0.0
        self._link = 0
        self._run = 0          # decoded records in a row agreeing on a new reference stamp
        self._cand = 0.0
        self.skipped = 0       # bytes the stamp scan skipped (not in any record)
        self.pad_from = self.filesize   # where trailing zero padding starts (see read_tlog)
        self.padding_skipped = 0
        self._start = 0        # file offset of the current record's stamp, after any scan

    def close(self) -> None:
        if isinstance(self.data, mmap.mmap):
            self.data.close()
        self._fh.close()

    def start_at(self, reference: float, scan_first: bool) -> None:
        """Start reading with ``reference`` as the scan's reference stamp (found by
        :func:`_find_reference`). ``scan_first``: the file does not start with a trusted
        record, so the first stamp is scanned like one after a BAD_DATA record."""
        self._last_timestamp = reference
        self._last_bad = scan_first

    def recv_msg(self):
        """The next record (a message or BAD_DATA), None at the end of the file: mavlogfile's
        ``pre_message``, mavfile's ``recv_msg`` and what replay needs of ``post_message``, in
        one call (this runs once a record).

        The stamp (``pre_message``, tlog format): 8 bytes big-endian microseconds; after a
        BAD_DATA record, one further than SCAN_WINDOW_S from the reference is looked for byte
        by byte, as pymavlink's ``scan_timestamp`` does (up to the end of the file; ``_link``
        stays the first stamp's low bits, as there); the bytes skipped are counted. Then the
        parser is fed ``bytes_needed()`` bytes at a time until it returns a record (no raw
        log, no dialect switch, no output log).

        The message gets its tlog stamp; the link bookkeeping of ``mavfile.post_message``
        (per-system message tables, sequence loss, flight mode) is not needed for a log and
        is skipped. The scan's reference stamp is only moved to a stamp within SCAN_WINDOW_S
        of it (or to a new one that REFERENCE_RUN decoded records in a row agree on): a
        single packet whose stamp bytes were damaged (they carry no CRC) would otherwise
        become the reference, and after the next corrupt record the scan would skip the rest
        of the file looking for a stamp near that garbage. Only CRC-checked records move it:
        an unknown message id is decoded without a CRC check, so random bytes make one every
        few hundred bytes."""
        pos = self.pos
        size = self.filesize
        data = self.data
        if pos + 8 <= size:
            tusec = _STAMP_AT(data, pos)[0]
            t = tusec * 1.0e-6
            start = pos
            ref = self._last_timestamp
            if self._last_bad and ref is not None and abs(t - ref) > SCAN_WINDOW_S:
                while start + 8 < size:
                    start += 1
                    t = _STAMP_AT(data, start)[0] * 1.0e-6
                    if abs(t - ref) <= SCAN_WINDOW_S:
                        break
            self._link = tusec & 0x3
            self._timestamp = t
            p = start + 8
        else:
            t = self._timestamp                  # a short stamp: read to the end, no record
            start = pos
            p = size
        self._start = start
        if start > pos:                          # [pos, start) skipped: junk, or padding
            pad = max(0, start - max(pos, self.pad_from))
            self.padding_skipped += pad
            self.skipped += start - pos - pad
        mav = self.mav
        parse = mav.parse_char
        need = mav.bytes_needed
        while True:
            s = data[p:p + need()]
            p += len(s)
            self.pos = p                         # before parsing: pymavlink may raise
            msg = parse(s)
            if msg:
                break
            if not s:
                return None
        msg._posted = True
        msg._timestamp = t
        msg._link = self._link
        mtype = msg._type
        bad = self._last_bad = mtype == "BAD_DATA"
        if not bad and not mtype.startswith("UNKNOWN_"):        # _crc_checked
            ref = self._last_timestamp
            if ref is None or abs(t - ref) <= SCAN_WINDOW_S:
                self._last_timestamp = t
                self._run = 0
            elif self._run and abs(t - self._cand) <= SCAN_WINDOW_S:
                self._run += 1
                self._cand = t
                if self._run >= REFERENCE_RUN:
                    self._last_timestamp = t
                    self._run = 0
            else:
                self._run, self._cand = 1, t
        return msg

    @property
    def record_start(self) -> int:
        """File offset where the current record's stamp began (after any scan)."""
        return self._start


def _find_reference(path: str) -> tuple[float | None, bool]:
    """The reference stamp to start a read with: that of the first of REFERENCE_RUN
    CRC-checked records in a row (BAD_DATA between them allowed: a chance CRC match is 1 in
    65536) whose stamps increase by at most SCAN_WINDOW_S, within RESYNC_BYTES. Also whether
    the file's first record is untrusted (BAD_DATA or an unknown id: leading junk), so that
    the read scans its first stamp too.

    Without it the first decoded record was the reference even when it was a chance packet
    in leading junk (an unknown id, no CRC check) with a garbage stamp, and pymavlink's scan
    then skipped the whole log looking for a stamp near that garbage. (None, False) when no
    such run is found: the read then goes as pymavlink's would."""
    try:
        tlog = _TlogFile(path)
    except OSError:
        return None, False
    run: list[float] = []
    first_untrusted = None
    last_err_pos = -1
    try:
        while tlog.pos <= RESYNC_BYTES:
            try:
                msg = tlog.recv_msg()
            except Exception:
                pos = tlog.pos
                if pos == last_err_pos or pos >= tlog.filesize:
                    break
                last_err_pos = pos
                continue
            if msg is None:
                break
            tlog._last_timestamp = None          # no scan here: every record at face value
            trusted = _crc_checked(msg)
            if first_untrusted is None:
                first_untrusted = not trusted
            if msg._type == "BAD_DATA":
                continue
            t = msg._timestamp
            if not trusted or (run and not 0.0 <= t - run[-1] <= SCAN_WINDOW_S):
                run = []
            if trusted:
                run.append(t)
                if len(run) >= REFERENCE_RUN:
                    return run[0], bool(first_untrusted)
    finally:
        tlog.close()
    return None, False


def _zero_tail(path: str, size: int) -> int:
    """File offset where the file's trailing run of zero bytes starts (``size`` if none)."""
    pos = size
    with open(path, "rb") as f:
        while pos > 0:
            n = min(65536, pos)
            f.seek(pos - n)
            chunk = f.read(n)
            stripped = chunk.rstrip(b"\0")
            pos -= n - len(stripped)
            if stripped:
                break
    return pos


def check_path(path: str) -> None:
    """One clear error for a missing, unreadable, directory or empty path."""
    what = "ULog" if str(path).lower().endswith(".ulg") else "tlog"
    if not os.path.exists(path):
        raise ReplayError(f"{path}: no such file")
    if os.path.isdir(path):
        raise ReplayError(f"{path}: is a directory, not a {what}")
    if not os.access(path, os.R_OK):
        raise ReplayError(f"{path}: not readable")
    if not stat.S_ISREG(os.stat(path).st_mode):
        # a FIFO or process substitution <(...) has no size and reads once: "empty file" was
        # the answer
        raise ReplayError(f"{path}: is a pipe or device, not a file; save the log to a file "
                          "first (replay reads it more than once)")
    if os.path.getsize(path) == 0:
        raise NotATlogError(f"{path}: empty file, not a {what}")


def read_tlog(path: str, damage: Damage | None = None,
              progress: Callable[[int], None] | None = None,
              progress_every: int = 4096,
              eager_types: Collection[str] | None = EAGER_TYPES) -> Iterator:
    """Yield every decoded pymavlink message of the tlog at ``path`` (BAD_DATA records are
    counted into ``damage`` and not yielded). Each message carries ``_timestamp`` (tlog
    seconds). ``progress(bytes_read)`` is called every ``progress_every`` records. Types
    outside ``eager_types`` come as :class:`LazyMessage` (decoded on first use); None decodes
    every record as it is read.

    Raises :class:`ReplayError` / :class:`NotATlogError` for a file that cannot be a tlog;
    everything else (corruption, truncation) is counted, never raised."""
    check_path(str(path))
    path = str(path)
    dmg = damage if damage is not None else Damage(path)
    dmg.file_bytes = os.path.getsize(path)
    try:
        tlog = _TlogFile(path, _EAGER_IDS if eager_types is EAGER_TYPES else _ids(eager_types))
        ref, scan_first = _find_reference(path)
        zeros = _zero_tail(path, dmg.file_bytes)
    except OSError as exc:
        raise ReplayError(f"{path}: cannot open ({exc.strerror or exc})") from None
    if ref is not None:
        tlog.start_at(ref, scan_first)
    if dmg.file_bytes - zeros >= MIN_PADDING:
        tlog.pad_from = zeros
    stamps = dmg._stamps
    append = stamps.append
    recv = tlog.recv_msg
    n = decoded = decoded_bytes = checked = checked_bytes = 0
    last_err_pos = -1
    pad_start = dmg.file_bytes
    try:
        while True:
            try:
                msg = recv()
            except Exception:                     # pymavlink raised on odd bytes: count, go on
                dmg.decode_errors += 1
                pos = tlog.pos
                if pos == last_err_pos or pos >= dmg.file_bytes:
                    break
                last_err_pos = pos
                continue
            if msg is None:
                start = tlog.record_start
                if start >= tlog.pad_from:          # zero padding, not a truncated record
                    dmg.zero_padding_bytes = dmg.file_bytes - min(start, pad_start)
                else:
                    rest = dmg.file_bytes - start
                    dmg.truncated_bytes = rest if rest > 0 else 0
                break
            n += 1
            if progress is not None and n % progress_every == 0:
                progress(tlog.pos)
            mtype = msg._type
            if mtype == "BAD_DATA":
                if tlog.record_start >= tlog.pad_from:   # a record of the zero padding
                    pad_start = min(pad_start, tlog.record_start)
                else:
                    dmg.add_bad(msg)
                if checked == 0 and tlog.pos > PROBE_BYTES:
                    raise NotATlogError(f"{path}: not a tlog: no MAVLink packet with a valid "
                                        f"CRC in the first {PROBE_BYTES} bytes: {PROBE_BYTES} "
                                        f"bytes of garbage{_sniff(path)}")
                continue
            decoded += 1
            size = len(msg._msgbuf) + 8
            decoded_bytes += size
            append(msg._timestamp)
            if mtype.startswith("UNKNOWN_"):
                dmg.unknown_ids[unknown_id(msg)] += 1
            else:
                checked += 1
                checked_bytes += size
            yield msg
    finally:
        tlog.close()
        dmg.skipped_bytes += tlog.skipped
        dmg.decoded += decoded
        dmg.records += decoded
        dmg.decoded_bytes += decoded_bytes
        if progress is not None:
            progress(dmg.file_bytes)
    # a handful of packets found by chance in random bytes (a CRC matches 1 in 65536) is not a
    # log: fewer than MIN_DECODED packets that are under 1 % of the records OR of the file's
    # bytes (a 2 MB PNG decoded 1 "packet" in 70 records, 237 bytes: it was "no vehicle sends
    # ATTITUDE"). Only packets whose CRC was checked count: unknown ids are decoded without
    # one (random bytes give one every 3 KB)
    few = checked < MIN_DECODED
    if few and (checked < 0.01 * max(dmg.records, 1)
                or checked_bytes < 0.01 * max(dmg.file_bytes, 1)):
        what = ("no MAVLink packet with a valid CRC found" if checked == 0 else
                f"{checked} MAVLink packet{'s' if checked != 1 else ''} "
                f"({checked_bytes} bytes, by chance)")
        garbage = max(dmg.file_bytes - checked_bytes, 0)
        raise NotATlogError(f"{path}: not a tlog: {what} in {dmg.file_bytes} bytes, {garbage} "
                            f"bytes of garbage{_sniff(path)}")
    dmg.finish_stamps()


def scan_damage(path: str, gap_s: float = 1.0) -> Damage:
    """Read the whole file and return its damage report (the messages are discarded)."""
    dmg = Damage(str(path), gap_s=gap_s)
    for _ in read_tlog(path, dmg):
        pass
    return dmg
