"""Tlog reading through pymavlink only (no hand-written framing, CRC or tlog parsing).

:func:`read_tlog` yields every record pymavlink's ``mavutil.mavlogfile`` decodes from a tlog
(8-byte big-endian microsecond stamp before each raw MAVLink packet), MAVLink 1, 2 or both
mixed, with robust parsing so corrupt bytes come back as ``BAD_DATA`` records and are counted
in a :class:`~mavobs.replay.damage.Damage` instead of stopping the read.

The parser is pymavlink's MAVLink 2 ``ardupilotmega`` dialect (a superset of ``common``; it
parses MAVLink 1 frames as well), set on the reader explicitly rather than through
``mavutil``'s process-wide ``MAVLINK20`` environment switch, so reading a log never changes the
dialect of other links in the process.

A file that decodes to no MAVLink at all is one clear :class:`NotATlogError`.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable, Iterator

from pymavlink import mavutil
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


class ReplayError(UserError):
    """A replay input the user must fix (missing file, not a tlog, ambiguous vehicle...)."""


class NotATlogError(ReplayError):
    """The file is not a MAVLink telemetry log."""


def _sniff(path: str) -> str:
    """A hint about what a non-tlog file is, from its first bytes ('' if nothing obvious)."""
    with open(path, "rb") as f:
        head = f.read(512)
    if head.startswith(b"ULog"):
        return " (it looks like a PX4 ULog: convert it, or replay the tlog the ground station wrote)"
    if head[:2] == b"\xa3\x95":
        return " (it looks like an ArduPilot DataFlash .bin log, not a telemetry log)"
    if head.startswith(b"\x89PNG"):
        return " (it is a PNG image)"
    try:
        head.decode("utf-8")
        return " (it is text)"
    except UnicodeDecodeError:
        return ""


class _TlogFile(mavutil.mavlogfile):
    """pymavlink's tlog reader with the dialect fixed to MAVLink 2 ardupilotmega and a lean
    post_message."""

    def __init__(self, path: str):
        super().__init__(path, robust_parsing=True)
        self.mav = mavlink2.MAVLink(self, srcSystem=255, srcComponent=0)
        self.mav.robust_parsing = True
        self.first_byte = False            # no auto-switch of the process-wide dialect
        self.WIRE_PROTOCOL_VERSION = "2.0"
        self._run = 0          # decoded records in a row agreeing on a new reference stamp
        self._cand = 0.0

    @property
    def record_start(self) -> int:
        """File offset where the current record began: mavlogfile.pre_message keeps it as
        ``percent = 100 * offset / filesize`` (exact back to the byte for any real file)."""
        return int(round(self.percent * self.filesize / 100.0))

    def post_message(self, msg):
        """What replay needs of ``mavlogfile.post_message``: the tlog stamp on the message and
        the last message/stamp that ``pre_message``'s garbage-stamp scan reads. The link
        bookkeeping of ``mavfile.post_message`` (per-system message tables, sequence loss,
        flight mode) is not needed for a log and is skipped.

        The scan's reference stamp is only moved to a stamp within SCAN_WINDOW_S of it (or to a
        new one that REFERENCE_RUN decoded records in a row agree on): a single packet whose
        stamp bytes were damaged (they carry no CRC) would otherwise become the reference, and
        after the next corrupt record pymavlink's scan would skip the rest of the file looking
        for a stamp near that garbage."""
        t = self._timestamp
        msg._posted = True
        msg._timestamp = t
        msg._link = self._link
        self.timestamp = t
        self._last_message = msg
        if msg._type != "BAD_DATA":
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


def check_path(path: str) -> None:
    """One clear error for a missing, unreadable, directory or empty path."""
    if not os.path.exists(path):
        raise ReplayError(f"{path}: no such file")
    if os.path.isdir(path):
        raise ReplayError(f"{path}: is a directory, not a tlog")
    if not os.access(path, os.R_OK):
        raise ReplayError(f"{path}: not readable")
    if not stat.S_ISREG(os.stat(path).st_mode):
        # a FIFO or process substitution <(...) has no size and reads once: "empty file" was
        # the answer
        raise ReplayError(f"{path}: is a pipe or device, not a file; save the log to a file "
                          "first (replay reads it more than once)")
    if os.path.getsize(path) == 0:
        raise NotATlogError(f"{path}: empty file, not a tlog")


def read_tlog(path: str, damage: Damage | None = None,
              progress: Callable[[int], None] | None = None,
              progress_every: int = 4096) -> Iterator:
    """Yield every decoded pymavlink message of the tlog at ``path`` (BAD_DATA records are
    counted into ``damage`` and not yielded). Each message carries ``_timestamp`` (tlog
    seconds). ``progress(bytes_read)`` is called every ``progress_every`` records.

    Raises :class:`ReplayError` / :class:`NotATlogError` for a file that cannot be a tlog;
    everything else (corruption, truncation) is counted, never raised."""
    check_path(str(path))
    path = str(path)
    dmg = damage if damage is not None else Damage(path)
    dmg.file_bytes = os.path.getsize(path)
    try:
        tlog = _TlogFile(path)
    except OSError as exc:
        raise ReplayError(f"{path}: cannot open ({exc.strerror or exc})") from None
    stamps = dmg._stamps
    append = stamps.append
    recv = tlog.recv_msg
    n = decoded = decoded_bytes = 0
    last_err_pos = -1
    try:
        while True:
            try:
                msg = recv()
            except Exception:                     # pymavlink raised on odd bytes: count, go on
                dmg.decode_errors += 1
                pos = tlog.f.tell()
                if pos == last_err_pos or pos >= dmg.file_bytes:
                    break
                last_err_pos = pos
                continue
            if msg is None:
                rest = dmg.file_bytes - tlog.record_start
                dmg.truncated_bytes = rest if rest > 0 else 0
                break
            n += 1
            if progress is not None and n % progress_every == 0:
                progress(tlog.f.tell())
            mtype = msg._type
            if mtype == "BAD_DATA":
                dmg.add_bad(msg)
                if decoded == 0 and tlog.f.tell() > PROBE_BYTES:
                    raise NotATlogError(f"{path}: not a tlog: no MAVLink packet in the first "
                                        f"{PROBE_BYTES // 1024} KiB{_sniff(path)}")
                continue
            decoded += 1
            decoded_bytes += len(msg._msgbuf) + 8
            append(msg._timestamp)
            if mtype.startswith("UNKNOWN_"):
                dmg.unknown_ids[msg.get_msgId()] += 1
            yield msg
    finally:
        tlog.close()
        dmg.decoded += decoded
        dmg.records += decoded
        dmg.decoded_bytes += decoded_bytes
        if progress is not None:
            progress(dmg.file_bytes)
    # a handful of packets found by chance in random bytes (a CRC matches 1 in 65536) is not a
    # log: fewer than MIN_DECODED packets that are under 1 % of the records OR of the file's
    # bytes (a 2 MB PNG decoded 1 "packet" in 70 records, 237 bytes: it was "no vehicle sends
    # ATTITUDE")
    few = dmg.decoded < MIN_DECODED
    if few and (dmg.decoded < 0.01 * max(dmg.records, 1)
                or dmg.decoded_bytes < 0.01 * max(dmg.file_bytes, 1)):
        what = ("no MAVLink packet found" if dmg.decoded == 0 else
                f"{dmg.decoded} MAVLink packet{'s' if dmg.decoded != 1 else ''} "
                f"({dmg.decoded_bytes} bytes, by chance)")
        garbage = max(dmg.file_bytes - dmg.decoded_bytes, 0)
        raise NotATlogError(f"{path}: not a tlog: {what} in {dmg.file_bytes} bytes, {garbage} "
                            f"bytes of garbage{_sniff(path)}")
    dmg.finish_stamps()


def scan_damage(path: str, gap_s: float = 1.0) -> Damage:
    """Read the whole file and return its damage report (the messages are discarded)."""
    dmg = Damage(str(path), gap_s=gap_s)
    for _ in read_tlog(path, dmg):
        pass
    return dmg
