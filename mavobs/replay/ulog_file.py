"""A PX4 ULog file as pyulog reads it: what it is, and what is damaged in it.

:func:`parse` hands the file to pyulog (only the topics of
:data:`~mavobs.replay.ulog_topics.TOPICS`) and fills a :class:`UlogDamage`: pyulog's own verdict
(``file_corruption``; the warnings it prints, captured here so that stdout stays clean for
``--json``), a file that ends inside a message (pyulog stops there without a word: seen on the
file object it reads, :class:`_Watched`) and the logger's dropouts. A file that is not a ULog,
or one pyulog cannot read at all, is one :class:`~mavobs.replay.reader.ReplayError`.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from collections import Counter
from dataclasses import dataclass, field

from mavobs.replay.damage import counted
from mavobs.replay.reader import ReplayError
from mavobs.replay.ulog_topics import TOPICS

#: the first bytes of every ULog (its file magic: 'ULog', 0x01, 0x12, 0x35)
ULOG_MAGIC = b"ULog\x01\x12\x35"
_NUM_RE = re.compile(r"\d+")


class NotAULogError(ReplayError):
    """The file is not a PX4 ULog."""


def is_ulog(path: str) -> bool:
    """True when the file starts with the ULog magic bytes."""
    try:
        with open(path, "rb") as f:
            return f.read(len(ULOG_MAGIC)) == ULOG_MAGIC
    except OSError:
        return False


@dataclass
class UlogDamage:
    """What a ULog lacks or has damaged; the counterpart of :class:`~mavobs.replay.damage.Damage`
    (same ``lines()``, ``as_dict()``, ``records_text()``, ``records``, ``usable_fraction``).
    ``records``: data samples of the topics read; ``decoded``: those not dropped as damaged
    (garbage timestamps, non-unit quaternions)."""

    path: str
    gap_s: float = 1.0
    file_bytes: int = 0
    records: int = 0
    decoded: int = 0
    corrupt: bool = False                      # pyulog's file_corruption
    warnings: Counter = field(default_factory=Counter)   # pyulog's printed warnings, by kind
    truncated_bytes: int = 0                   # an incomplete last message
    dropouts: int = 0
    dropout_ms: int = 0
    garbage_stamps: Counter = field(default_factory=Counter)   # topic -> samples dropped
    bad_quats: Counter = field(default_factory=Counter)        # topic -> samples dropped
    topics_used: dict = field(default_factory=dict)            # what -> topic.field
    topics_missing: list = field(default_factory=list)         # text: missing -> instead
    px4_version: str = ""
    span_s: float = 0.0
    notes: list = field(default_factory=list)

    @property
    def usable_fraction(self) -> float:
        return self.decoded / self.records if self.records else 0.0

    def records_text(self) -> str:
        return (f"{self.decoded} of {self.records} ULog samples of the topics read undamaged "
                f"({100 * self.usable_fraction:.1f} %)")

    def as_dict(self) -> dict:
        return {"path": self.path, "format": "ulog", "file_bytes": self.file_bytes,
                "records": self.records, "decoded": self.decoded,
                "usable_fraction": self.usable_fraction, "file_corruption": self.corrupt,
                "pyulog_warnings": dict(self.warnings), "truncated_bytes": self.truncated_bytes,
                "dropouts": self.dropouts, "dropout_ms": self.dropout_ms,
                "garbage_stamps": dict(self.garbage_stamps), "bad_quaternions": dict(self.bad_quats),
                "topics_used": dict(self.topics_used), "topics_missing": list(self.topics_missing),
                "px4_version": self.px4_version, "span_s": self.span_s}

    def lines(self) -> list[str]:
        out = [f"ULog{' ' + self.px4_version if self.px4_version else ''}: "
               f"{counted(self.file_bytes, 'byte')}, {self.span_s:.1f} s; "
               f"{self.records_text()}"]
        out.append("topics used: " + "; ".join(f"{k} from {v}" for k, v in self.topics_used.items()))
        out += [f"topic missing: {m}" for m in self.topics_missing]
        if self.corrupt:
            out.append("pyulog: file corruption detected (it skipped to the next sync marker; "
                       "values in the damaged stretch may be wrong)")
        for kind, n in sorted(self.warnings.items()):
            out.append(f"pyulog warning '{kind}': {n}")
        if self.truncated_bytes:
            out.append(f"truncated: the file ends inside a message "
                       f"({counted(self.truncated_bytes, 'byte')} of it)")
        if self.dropouts:
            out.append(f"logger dropouts: {self.dropouts} ({self.dropout_ms} ms lost)")
        for topic, n in sorted(self.garbage_stamps.items()):
            out.append(f"garbage timestamps: {counted(n, 'sample')} of {topic} dropped")
        for topic, n in sorted(self.bad_quats.items()):
            out.append(f"non-unit quaternions (corrupt): {counted(n, 'sample')} of {topic} dropped")
        out += self.notes
        return out


class _Watched(io.RawIOBase):
    """The file as pyulog reads it, remembering its last two reads (requested, got): pyulog
    stops without a word at a message the file ends inside."""

    def __init__(self, path: str):
        self._f = open(path, "rb")
        self.reads: list[tuple[int, int]] = []

    def read(self, n=-1):
        b = self._f.read(n)
        self.reads = (self.reads + [(n, len(b))])[-2:]
        return b

    def seek(self, off, whence=0):
        return self._f.seek(off, whence)

    def tell(self):
        return self._f.tell()

    def readable(self):
        return True

    def seekable(self):
        return True

    def close(self):
        self._f.close()
        super().close()

    def truncated_bytes(self) -> int:
        """Bytes of an incomplete last message (its 3-byte header and what of its body is there)."""
        if not self.reads:
            return 0
        n, got = self.reads[-1]
        if 0 < got < n:
            prev = self.reads[0] if len(self.reads) == 2 else (0, 0)
            return got + (3 if prev == (3, 3) and n != 3 else 0)
        return 0


def parse(path: str, dmg: UlogDamage):
    """pyulog's ULog of ``path`` (only TOPICS), its printed warnings captured into ``dmg``."""
    from pyulog import ULog
    from pyulog.core import ULogException

    buf = io.StringIO()
    watched = _Watched(path)
    try:
        with contextlib.redirect_stdout(buf):
            u = ULog(watched, message_name_filter_list=list(TOPICS))
    except ULogException as exc:
        if is_ulog(path):
            raise ReplayError(f"{path}: a damaged ULog that pyulog cannot read: '{exc}' "
                              f"({counted(os.path.getsize(path), 'byte')}: cut short?)") from None
        raise NotAULogError(f"{path}: not a ULog: pyulog says '{exc}'{sniff(path)}") from None
    except Exception as exc:      # pyulog on damaged bytes it does not expect: said, not a traceback
        raise ReplayError(f"{path}: a damaged ULog that pyulog cannot read "
                          f"({type(exc).__name__}: {exc})") from None
    finally:
        watched.close()
    for line in buf.getvalue().splitlines():
        line = line.strip()
        if line:
            dmg.warnings[_NUM_RE.sub("N", line)[:120]] += 1
    dmg.truncated_bytes = watched.truncated_bytes()
    dmg.corrupt = bool(u.file_corruption)
    dmg.dropouts = len(u.dropouts)
    dmg.dropout_ms = int(sum(d.duration for d in u.dropouts))
    ver = u.msg_info_dict.get("ver_sw_release")
    if isinstance(ver, int) and ver:
        dmg.px4_version = f"PX4 v{(ver >> 24) & 0xFF}.{(ver >> 16) & 0xFF}.{(ver >> 8) & 0xFF}"
    return u


def sniff(path: str) -> str:
    """A hint about what a non-ULog file is, from its first bytes ('' if nothing obvious)."""
    from mavobs.replay.reader import _sniff as sniff_tlog
    with open(path, "rb") as f:
        head = f.read(16)
    if len(head) > 9 and head[8:9] in (b"\xfe", b"\xfd"):
        return " (it looks like a MAVLink tlog)"
    return sniff_tlog(path)


def why_empty(dmg: UlogDamage) -> str:
    why = []
    if dmg.corrupt:
        why.append("pyulog found corrupt data")
    if dmg.truncated_bytes:
        why.append("it ends inside a message: cut short?")
    elif dmg.file_bytes < 64 * 1024:
        why.append(f"it holds only {counted(dmg.file_bytes, 'byte')}: cut short?")
    return f" ({'; '.join(why)})" if why else ""


