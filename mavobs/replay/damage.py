"""Damage accounting of one tlog: what pymavlink could not decode and what is odd about the
time stamps. Reported, never hidden, never fatal (issue 5).

A *record* is what pymavlink's tlog reader (``mavutil.mavlogfile``, robust parsing) returns
per call: a decoded message or a ``BAD_DATA`` (a run of bytes before a packet start, a packet
whose CRC fails, a bad MAVLink 2 header...). Counts here are in those records, so they are
comparable with ``mavlogdump.py`` and with the fixture README.

Tlog time stamps (the ground station's wall clock, microseconds since 1970, lowest two bits the
link id) of *decoded* records are checked after the pass:

- garbage: further than ``GARBAGE_S`` from the median stamp (a naive duration of such a log
  is astronomic);
- backwards: a stamp earlier than the previous non-garbage one by more than ``BACK_TOL_S``
  (the link-id bits alone move a stamp by 3 us);
- gaps: a forward step longer than ``gap_s``.

Observer time never comes from these stamps (it is the autopilot's ``time_boot_ms``, see
:mod:`mavobs.mavlink.measurement`); they are checked only to report the log's health.
"""

from __future__ import annotations

import math
import re
from array import array
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

GARBAGE_S = 86400.0          # one day from the median stamp
BACK_TOL_S = 1e-5            # beyond the 2 link-id bits (3 us)

_CRC_RE = re.compile(r"invalid MAVLink CRC in msgID (\d+)")
_NUM_RE = re.compile(r"(0x[0-9a-fA-F]+|\d+)")


def reason_kind(reason: str) -> str:
    """A BAD_DATA reason without its numbers: 'Bad prefix', 'invalid incompat_flags', ..."""
    return _NUM_RE.sub("", reason).split("  ")[0].strip().rstrip(",:")


@dataclass
class Damage:
    """Counters of one file. ``records`` = decoded + bad; bytes are file bytes."""

    path: str
    file_bytes: int = 0
    records: int = 0
    decoded: int = 0
    bad: int = 0
    bad_bytes: int = 0
    decoded_bytes: int = 0                          # 8-byte stamp + packet of decoded records
    crc_fail: Counter = field(default_factory=Counter)   # msgid -> count
    bad_kinds: Counter = field(default_factory=Counter)  # other BAD_DATA reasons -> count
    unknown_ids: Counter = field(default_factory=Counter)  # decoded ids absent from the dialect
    decode_errors: int = 0                          # pymavlink raised instead of BAD_DATA
    truncated_bytes: int = 0                        # an incomplete last record
    zero_padding_bytes: int = 0                     # trailing zeros from a record boundary
    skipped_bytes: int = 0                          # skipped looking for a plausible stamp
    garbage_stamps: int = 0
    backwards: int = 0
    max_back_s: float = 0.0
    stamp_gaps: int = 0
    max_stamp_gap_s: float = 0.0
    span_s: float = 0.0                             # tlog time covered by non-garbage stamps
    naive_span_s: float = 0.0                       # max - min stamp, garbage included
    gap_s: float = 1.0
    notes: list = field(default_factory=list)       # what the file is, where its name says otherwise
    _stamps: array = field(default_factory=lambda: array("d"), repr=False)

    # -- accumulation (called by the reader) --------------------------------------------
    def add_bad(self, msg) -> None:
        self.bad += 1
        self.records += 1
        self.bad_bytes += len(getattr(msg, "data", b"")) + 8
        reason = str(getattr(msg, "reason", ""))
        m = _CRC_RE.match(reason)
        if m:
            self.crc_fail[int(m.group(1))] += 1
        else:
            self.bad_kinds[reason_kind(reason)] += 1

    def finish_stamps(self) -> None:
        """Analyse the collected tlog stamps (call once after the pass)."""
        t = np.frombuffer(self._stamps, dtype=float) if len(self._stamps) else np.zeros(0)
        if t.size == 0:
            return
        self.naive_span_s = float(t.max() - t.min())
        med = median(t)
        good = np.abs(t - med) <= GARBAGE_S
        self.garbage_stamps = int((~good).sum())
        tg = t[good]
        if tg.size >= 2:
            d = np.diff(tg)
            back = d < -BACK_TOL_S
            self.backwards = int(back.sum())
            self.max_back_s = float(-d[back].min()) if back.any() else 0.0
            fwd = d > self.gap_s
            self.stamp_gaps = int(fwd.sum())
            self.max_stamp_gap_s = float(d.max())
            self.span_s = float(tg.max() - tg.min())

    # -- summaries ------------------------------------------------------------------------
    @property
    def crc_fail_total(self) -> int:
        return sum(self.crc_fail.values())

    @property
    def usable_fraction(self) -> float:
        """Share of the file's bytes in decoded records (8-byte stamp + packet)."""
        return self.decoded_bytes / self.file_bytes if self.file_bytes else 0.0

    def records_text(self) -> str:
        """How much of the file decoded, for the summary's 'usable' line."""
        return (f"{self.decoded} of {self.records} records decoded "
                f"({100 * self.usable_fraction:.1f} % of the bytes)")

    def as_dict(self) -> dict:
        return {
            "path": self.path, "format": "tlog", "file_bytes": self.file_bytes, "records": self.records,
            "decoded": self.decoded, "bad": self.bad, "bad_bytes": self.bad_bytes,
            "crc_fail": {str(k): v for k, v in sorted(self.crc_fail.items())},
            "crc_fail_total": self.crc_fail_total, "bad_kinds": dict(self.bad_kinds),
            "unknown_ids": {str(k): v for k, v in sorted(self.unknown_ids.items())},
            "decode_errors": self.decode_errors, "truncated_bytes": self.truncated_bytes,
            "zero_padding_bytes": self.zero_padding_bytes, "skipped_bytes": self.skipped_bytes,
            "garbage_stamps": self.garbage_stamps, "backwards": self.backwards,
            "max_back_s": self.max_back_s, "stamp_gaps": self.stamp_gaps,
            "max_stamp_gap_s": self.max_stamp_gap_s, "span_s": self.span_s,
            "naive_span_s": self.naive_span_s, "usable_fraction": self.usable_fraction,
            "notes": list(self.notes),
        }

    def lines(self) -> list[str]:
        """Human-readable report, one fact a line."""
        out = [f"records: {self.records} ({self.decoded} decoded, {self.bad} corrupt); "
               f"{100 * self.usable_fraction:.1f} % of {counted(self.file_bytes, 'byte')} decoded"]
        if self.crc_fail:
            per = ", ".join(f"{k}:{v}" for k, v in sorted(self.crc_fail.items()))
            out.append(f"CRC failures: {self.crc_fail_total} over "
                       f"{counted(len(self.crc_fail), 'message id')} (id:count {per})")
        for kind, n in sorted(self.bad_kinds.items()):
            out.append(f"corrupt records '{kind}': {n}")
        if self.unknown_ids:
            per = ", ".join(f"{k}:{v}" for k, v in sorted(self.unknown_ids.items())[:10])
            more = ", ..." if len(self.unknown_ids) > 10 else ""
            out.append(f"unknown message ids (not in the dialect, likely corrupt): "
                       f"{counted(sum(self.unknown_ids.values()), 'packet')} over "
                       f"{counted(len(self.unknown_ids), 'id')} (id:count {per}{more})")
        if self.decode_errors:
            out.append(f"decode errors raised by pymavlink: {self.decode_errors}")
        if self.skipped_bytes:
            out.append(f"skipped looking for a plausible tlog timestamp (junk before or "
                       f"between records): {counted(self.skipped_bytes, 'byte')}")
        if self.truncated_bytes:
            out.append(f"truncated last record: {counted(self.truncated_bytes, 'byte')}")
        if self.zero_padding_bytes:
            out.append(f"zero padding at the end (not a record): "
                       f"{counted(self.zero_padding_bytes, 'byte')}")
        if self.garbage_stamps:
            out.append(f"garbage tlog timestamps: {self.garbage_stamps} (naive duration "
                       f"{self.naive_span_s:.3g} s, real {self.span_s:.1f} s)")
        if self.backwards:
            out.append(f"tlog time going backwards: {counted(self.backwards, 'time')} "
                       f"(max {self.max_back_s:.3g} s)")
        if self.stamp_gaps:
            out.append(f"tlog time gaps > {self.gap_s:g} s: {self.stamp_gaps} "
                       f"(longest {self.max_stamp_gap_s:.1f} s)")
        out += self.notes
        return out


def median(x) -> float:
    """``np.median`` of the finite values ``x`` (1-D; NaN when empty): the middle element, or
    the mean of the two middle ones, of a partition, as numpy computes it, without its NaN
    check (which imports ``numpy.ma``: 20 ms of a short replay's start-up)."""
    a = np.asarray(x, dtype=float).ravel()
    n = a.size
    if n == 0:
        return math.nan
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, (k - 1, k))
    return float((p[k - 1] + p[k]) / 2.0)


def counted(count: int, noun: str) -> str:
    """'1 byte', '2 bytes'."""
    return f"{count} {noun}{'' if count == 1 else 's'}"
