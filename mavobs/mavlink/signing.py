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
