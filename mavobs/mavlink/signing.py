"""MAVLink 2 signing keys and timestamps, for ``--signing-key FILE`` on both sim-vehicle and
mavobs run. The signing itself is pymavlink's (``MAVLink.signing``); this module only loads
keys the way MAVProxy does and keeps the signing timestamp monotonic across runs.

Key file: exactly 32 raw bytes is the key itself; otherwise the file's text (stripped) is a
passphrase and the key is SHA-256 of it, as MAVProxy's ``signing setup PASSPHRASE`` does.

Timestamp: MAVLink's unit is 10 us since 2015-01-01 00:00 UTC. A run starts from
max(wall-clock now, last persisted + 1) and persists its latest timestamp in ``KEYFILE.ts`` so a
restarted link never reuses a timestamp (replay protection on the receiving side relies on it).
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

from mavobs.errors import UserError

EPOCH_2015 = 1420070400
#: unsigned messages a signed autopilot still accepts (ArduPilot, PX4): HEARTBEAT, RADIO_STATUS
UNSIGNED_ALLOWED = frozenset({0, 109})


class SigningError(UserError):
    """A signing key file is unusable (one clear line)."""


def load_key(path: str | os.PathLike) -> bytes:
    """The 32-byte secret key from ``path`` (raw key or passphrase file, see module doc)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise SigningError(f"signing key {p}: no such file") from None
    except IsADirectoryError:
        raise SigningError(f"signing key {p}: is a directory") from None
    except PermissionError:
        raise SigningError(f"signing key {p}: permission denied") from None
    if len(data) == 32:
        return data
    try:
        text = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise SigningError(
            f"signing key {p}: neither a 32-byte key ({len(data)} bytes) nor a text passphrase") from None
    if not text:
        raise SigningError(f"signing key {p}: empty passphrase")
    return hashlib.sha256(text.encode("utf-8")).digest()


def now_timestamp() -> int:
    """Current time in MAVLink signing units (10 us since 2015-01-01)."""
    return int(max(time.time() - EPOCH_2015, 0) * 100_000)


class TimestampStore:
    """Persists the latest signing timestamp next to the key (``KEYFILE.ts``)."""

    def __init__(self, key_path: str | os.PathLike):
        self.path = Path(str(key_path) + ".ts")

    def initial(self) -> int:
        last = 0
        try:
            last = int(self.path.read_text().strip() or 0)
        except (FileNotFoundError, ValueError, OSError):
            last = 0
        return max(now_timestamp(), last + 1)

    def save(self, timestamp: int) -> None:
        try:
            tmp = self.path.with_suffix(self.path.suffix + ".tmp")
            tmp.write_text(str(int(timestamp)))
            os.replace(tmp, self.path)
        except OSError:
            pass  # a read-only key folder must not stop a flight; the wall clock still advances


def allow_unsigned(_mav, msg_id: int) -> bool:
    """pymavlink ``allow_unsigned_callback``: accept only HEARTBEAT and RADIO_STATUS unsigned."""
    return msg_id in UNSIGNED_ALLOWED


def setup(mav, key: bytes, store: TimestampStore | None = None, link_id: int = 0,
          sign_outgoing: bool = True, allow_unsigned_cb=allow_unsigned) -> None:
    """Enable signing on a pymavlink ``MAVLink`` object (or a mavutil connection's ``.mav``)."""
    mav = getattr(mav, "mav", mav)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = sign_outgoing
    mav.signing.allow_unsigned_callback = allow_unsigned_cb
    mav.signing.link_id = link_id
    mav.signing.timestamp = store.initial() if store else now_timestamp()
    harden(mav)


def harden(mav) -> None:
    """Guard a pymavlink ``MAVLink`` object against a forged-timestamp denial of service.

    pymavlink (2.4.x) ``MAVLink.check_signature`` stores a packet's timestamp as the stream's
    latest BEFORE checking the signature, so one forged packet (valid CRC, garbage signature,
    timestamp near 2^48) makes every later genuine packet of that (link id, system, component)
    stream look "old". This wraps the instance's check so a failed check leaves
    ``stream_timestamps`` as it was, and records why it failed in ``mav.signing.last_failure``
    ("replay": timestamp not newer than the stream's, "stale": a new stream over a minute
    behind, "signature": wrong key or forged)."""
    mav = getattr(mav, "mav", mav)
    if getattr(mav, "_mavobs_hardened", False):
        return
    original = mav.check_signature

    def check_signature(msgbuf, src_system, src_component):
        sg = mav.signing
        key = (msgbuf[-13], src_system, src_component)
        had = key in sg.stream_timestamps
        before = sg.stream_timestamps.get(key)
        ok = original(msgbuf, src_system, src_component)
        if not ok:
            tlow, thigh = mav.mav_sign_unpacker.unpack(msgbuf[-12:-6])
            ts = tlow + (thigh << 32)
            if had and ts <= before:
                sg.last_failure = "replay"
            elif not had and ts + 6000 * 1000 < sg.timestamp:
                sg.last_failure = "stale"
            else:
                sg.last_failure = "signature"
            if had:
                sg.stream_timestamps[key] = before
            else:
                sg.stream_timestamps.pop(key, None)
        return ok

    mav.check_signature = check_signature
    mav._mavobs_hardened = True


def share(mav, source) -> None:
    """Make ``mav`` use ``source``'s signing state (key, outgoing timestamp, stream timestamps,
    counters), hardened: every parser of one vehicle then rejects a packet replayed from
    another address or port (pymavlink keeps stream timestamps per ``MAVLink`` object)."""
    mav = getattr(mav, "mav", mav)
    mav.signing = getattr(source, "mav", source).signing
    harden(mav)


def refresh(mav, store: TimestampStore | None = None) -> int:
    """Advance the outgoing timestamp to at least the wall clock (pymavlink only adds 1 per
    packet, so a long run falls behind real time and a peer joining later would take its
    stream for a stale one) and persist it. Call about once a second; returns the timestamp."""
    sg = getattr(mav, "mav", mav).signing
    sg.timestamp = max(sg.timestamp, now_timestamp())
    if store is not None:
        store.save(sg.timestamp)
    return sg.timestamp
