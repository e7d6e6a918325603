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
    """Enable signing on a pymavlink ``MAVLink`` object (or a mavutil connection's ``.mav``).

    A mavutil connection that has not seen a MAVLink 2 packet yet replaces its ``.mav`` with a
    new one on the first (``mavfile.auto_mavlink_version``), which would silently drop the
    key; given the connection itself, the signing state is carried over to the new object."""
    conn = mav if hasattr(mav, "mav") else None
    mav = getattr(mav, "mav", mav)
    if conn is not None and hasattr(conn, "auto_mavlink_version") and \
            not getattr(conn, "_mavobs_keeps_signing", False):
        switch = conn.auto_mavlink_version

        def auto_mavlink_version(buf):
            before = conn.mav
            switch(buf)
            if conn.mav is not before:
                share(conn.mav, before)
        conn.auto_mavlink_version = auto_mavlink_version
        conn._mavobs_keeps_signing = True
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
    behind, "signature": wrong key or forged); the BAD_DATA reason of a refused packet names
    the kind (see :func:`rejection_kind`)."""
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

    decode = mav.decode

    def decode_annotated(msgbuf):
        """pymavlink's decode; a refused signature names why in the error (and so in the
        BAD_DATA reason): 'Invalid signature (replay|stale|signature|unsigned)'."""
        mav.signing.last_failure = None
        try:
            return decode(msgbuf)
        except Exception as exc:
            if str(getattr(exc, "message", exc)) == "Invalid signature":
                why = mav.signing.last_failure or "unsigned"
                raise type(exc)(f"Invalid signature ({why})") from None
            raise

    mav.check_signature = check_signature
    mav.decode = decode_annotated
    mav._mavobs_hardened = True


def rejection_kind(reason: str) -> str | None:
    """'replay', 'stale', 'signature' or 'unsigned' from a hardened parser's BAD_DATA reason;
    None if the packet was not refused for its signature."""
    if not reason.startswith("Invalid signature"):
        return None
    return reason[len("Invalid signature ("):-1] if reason.endswith(")") else "unsigned"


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
