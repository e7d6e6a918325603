"""MAVLink links chosen by URL, as pymavlink and MAVProxy users know them, plus an in-memory
link for unit tests.

    link = open_link("udpin:0.0.0.0:14550")          # or udpout:HOST:PORT, tcp:HOST:PORT,
    link.wait_heartbeat(timeout_s=10)                 # /dev/ttyACM0 with baud=115200
    msg = link.recv(timeout_s=0.1)                    # a pymavlink message or None
    link.mav.command_long_send(link.target_system, link.target_component, ...)
    link.tick()                                       # our own HEARTBEAT at 1 Hz (wall clock)

Everything is built on :func:`pymavlink.mavutil.mavlink_connection` (framing, CRC, sockets,
serial); this module only adds what a companion needs around it: a clear :class:`LinkError`
naming the URL (never a traceback), waiting for the *autopilot's* HEARTBEAT (a GCS or another
companion is not the vehicle), targeting its system and component id, our own HEARTBEAT
(MAV_TYPE_ONBOARD_CONTROLLER) at 1 Hz, link statistics and an optional tlog of both directions.

The wall clock is used here only for link health (heartbeat period, timeouts), never for control.
"""

from __future__ import annotations

import os
import struct
import time
from collections import deque
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")  # MAVLink 2 like ArduPilot and sim_vehicle, before mavutil loads

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from mavobs.errors import UserError  # noqa: E402
from mavobs.mavlink import signing  # noqa: E402
from mavobs.mavlink.vehicle_types import NON_VEHICLE_TYPES  # noqa: E402,F401

#: the tlog is flushed to the OS at least this often (wall s), so a kill -9 loses at most this
TLOG_FLUSH_S = 1.0


DEFAULT_SOURCE_SYSTEM = 1
DEFAULT_SOURCE_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER  # 191


class LinkError(UserError):
    """The link cannot be opened, no autopilot answers, or the link died (one clear line)."""

    exit_code = 3


@dataclass
class LinkStats:
    """Counts over the life of a link (messages, bad data, sequence losses)."""

    rx: int = 0
    tx: int = 0
    bad: int = 0
    rx_by_type: dict = field(default_factory=dict)
    tx_by_type: dict = field(default_factory=dict)
    #: packets refused for their signature, by kind: unsigned, signature, replay, stale
    sig_rejected: dict = field(default_factory=dict)

    def count_rx(self, t: str) -> None:
        self.rx += 1
        self.rx_by_type[t] = self.rx_by_type.get(t, 0) + 1

    def count_tx(self, t: str) -> None:
        self.tx += 1
        self.tx_by_type[t] = self.tx_by_type.get(t, 0) + 1


def is_serial_url(url: str) -> bool:
    """True for a serial device (``/dev/ttyUSB0``, ``COM3``, a pty path): no transport prefix."""
    u = url.strip()
    if any(u.startswith(p) for p in ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "udpbcast:", "mcast:")):
        return False
    return u.startswith("/dev/") or u.upper().startswith("COM") or (":" not in u)


class Link:
    """A MAVLink connection to one autopilot. Wraps a pymavlink ``mavfile`` (``self.conn``) or
    anything with the same small surface (``mav``, ``recv_msg``, ``select``, ``close``), such as
    :class:`MemoryConn`.

    url              the URL, for messages
    heartbeat_hz     our own HEARTBEAT rate (0 disables)
    """

    def __init__(self, conn, url: str, heartbeat_hz: float = 1.0, clock=time.monotonic):
        self.conn = conn
        self.url = url
        self.heartbeat_hz = heartbeat_hz
        self.clock = clock
        self.stats = LinkStats()
        self.target_system: int | None = None
        self.target_component: int | None = None
        self.autopilot_heartbeat = None
        self.last_rx_wall: float | None = None
        self.last_hb_wall: float | None = None
        self._next_hb = 0.0
        self._tlog = None
        self._tlog_flush_at = 0.0
        self._closed = False
        self._sign_store = None
        self._next_sign_save = 0.0
        self.signed = False
        self.require_signed = False
        self._wrap_send()

    # -- sending ------------------------------------------------------------------------
    @property
    def mav(self):
        """The pymavlink ``MAVLink`` encoder: ``link.mav.<message>_send(...)``."""
        return self.conn.mav

    def _wrap_send(self) -> None:
        def on_send(msg, *_a, **_k):
            self.stats.count_tx(msg.get_type())
            if self._tlog is not None:
                self._write_tlog(msg)
        self.conn.mav.set_send_callback(on_send)

    def send_heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                0, 0, mavlink2.MAV_STATE_ACTIVE)

    def tick(self) -> None:
        """Send our HEARTBEAT when due (wall clock, link health only)."""
        now = self.clock()
        if self.signed and now >= self._next_sign_save:
            self._next_sign_save = now + 1.0
            signing.refresh(self.conn, self._sign_store)
        if self._tlog is not None and now >= self._tlog_flush_at:
            self._flush_tlog(now)
        if self.heartbeat_hz <= 0:
            return
        if now >= self._next_hb:
            self._next_hb = now + 1.0 / self.heartbeat_hz
            try:
                self.send_heartbeat()
            except OSError as exc:
                raise LinkError(f"{self.url}: cannot send ({exc})") from None

    # -- receiving ----------------------------------------------------------------------
    def recv(self, timeout_s: float = 0.0):
        """The next message (pymavlink object) or None after ``timeout_s`` of nothing. BAD_DATA
        is counted and skipped. Raises :class:`LinkError` when the port is dead."""
        deadline = None
        while True:
            try:
                msg = self.conn.recv_msg()
            except (OSError, ValueError) as exc:
                raise LinkError(f"{self.url}: link lost ({exc})") from None
            if msg is not None:
                t = msg.get_type()
                if t == "BAD_DATA":
                    self.stats.bad += 1
                    if self.signed:
                        kind = signing.rejection_kind(str(getattr(msg, "reason", "")))
                        if kind is not None:
                            self.stats.sig_rejected[kind] = self.stats.sig_rejected.get(kind, 0) + 1
                    continue
                self.stats.count_rx(t)
                self.last_rx_wall = self.clock()
                if self._tlog is not None:
                    self._write_tlog(msg)
                if t == "HEARTBEAT" and self.is_autopilot(msg):
                    self.last_hb_wall = self.last_rx_wall
                    if self.target_system is not None and msg.get_srcSystem() == self.target_system:
                        self.autopilot_heartbeat = msg
                return msg
            if getattr(self.conn, "portdead", False):
                raise LinkError(f"{self.url}: link lost (port closed)")
            if timeout_s <= 0:
                return None
            now = self.clock()
            if deadline is None:
                deadline = now + timeout_s
            if now >= deadline:
                return None
            try:
                self.conn.select(min(0.05, deadline - now))
            except (OSError, ValueError) as exc:
                raise LinkError(f"{self.url}: link lost ({exc})") from None

    @staticmethod
    def is_autopilot(msg) -> bool:
        return msg.get_type() == "HEARTBEAT" and msg.type not in NON_VEHICLE_TYPES and \
            msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID

    def wait_heartbeat(self, timeout_s: float = 10.0, sysid: int | None = None):
        """Block until an autopilot HEARTBEAT arrives (from ``sysid`` when given), sending our
        own heartbeat meanwhile (a udpout peer learns our address from it); target its system
        and component id. Raises :class:`LinkError` naming the URL on timeout."""
        deadline = self.clock() + timeout_s
        while True:
            self.tick()
            left = deadline - self.clock()
            if left <= 0:
                raise LinkError(f"no autopilot HEARTBEAT on {self.url} within {timeout_s:g} s "
                                "(is the autopilot running and sending to this address?)")
            msg = self.recv(timeout_s=min(0.2, left))
            if msg is None or not self.is_autopilot(msg):
                continue
            if sysid is not None and msg.get_srcSystem() != sysid:
                continue
            self.target_system = msg.get_srcSystem()
            self.target_component = msg.get_srcComponent()
            self.autopilot_heartbeat = msg
            # a udpin link learns the peer's address only now: introduce ourselves at once
            self._next_hb = 0.0
            self.tick()
            try:
                self.conn.target_system = self.target_system
                self.conn.target_component = self.target_component
            except AttributeError:
                pass
            return msg

    def seconds_since_rx(self) -> float:
        """Wall seconds since anything was received (inf if never)."""
        return float("inf") if self.last_rx_wall is None else self.clock() - self.last_rx_wall

    # -- signing ------------------------------------------------------------------------
    def enable_signing(self, key: bytes, store: "signing.TimestampStore | None" = None,
                       require_signed: bool = False) -> None:
        """MAVLink 2 signing through pymavlink (:func:`mavobs.mavlink.signing.setup`, hardened
        against forged timestamps): everything sent is signed with ``key``, the outgoing
        timestamp is refreshed and persisted in ``store`` about once a second and on close.

        Received packets with a signature must verify (a wrong key, a forgery or a replayed
        timestamp is refused and counted in ``stats.sig_rejected``). Unsigned packets are
        accepted unless ``require_signed``; then only an unsigned RADIO_STATUS (a radio, which
        cannot sign) passes, and unsigned telemetry, commands and heartbeats are refused."""

        def allow(mav, msg_id: int) -> bool:
            if getattr(mav.signing, "last_failure", None) is not None:
                return False            # it carried a signature and that signature failed
            return (not require_signed) or msg_id == 109   # RADIO_STATUS

        signing.setup(self.conn, key, store, allow_unsigned_cb=allow)
        self._sign_store = store
        self.signed = True
        self.require_signed = require_signed
        if store is not None:
            store.save(self.conn.mav.signing.timestamp)

    def signing_counts(self) -> dict:
        """Signed packets accepted, unsigned accepted, and refusals by kind."""
        sg = self.conn.mav.signing
        return {"signed_ok": int(getattr(sg, "goodsig_count", 0)),
                "unsigned_accepted": int(getattr(sg, "unsigned_count", 0)),
                **{f"rejected_{k}": v for k, v in sorted(self.stats.sig_rejected.items())}}

    # -- tlog ---------------------------------------------------------------------------
    def start_tlog(self, path: str) -> None:
        """Record both directions to ``path`` in the tlog format pymavlink reads (a
        ``mavutil.mavlogfile`` opened for writing; each packet after its big-endian uint64
        time in microseconds, as ``mavfile.recv_msg`` logs). pymavlink's own ``setup_logfile``
        is not used: its UDP and TCP links never call it and it skips sent packets."""
        try:
            self._tlog = mavutil.mavlogfile(path, write=True)
        except OSError as exc:
            raise UserError(f"cannot write tlog {path}: {exc.strerror or exc}") from None

    def _write_tlog(self, msg) -> None:
        usec = int(time.time() * 1.0e6) & ~3
        try:
            self._tlog.write(struct.pack(">Q", usec) + msg.get_msgbuf())
        except (OSError, ValueError):
            self._tlog = None
            return
        now = self.clock()
        if now >= self._tlog_flush_at:
            self._flush_tlog(now)

    def _flush_tlog(self, now: float) -> None:
        """Hand the tlog's buffer to the OS (survives a kill -9 of this process)."""
        self._tlog_flush_at = now + TLOG_FLUSH_S
        try:
            self._tlog.f.flush()
        except (OSError, ValueError, AttributeError):
            pass

    # -- closing ------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.signed:
            try:
                signing.refresh(self.conn, self._sign_store)
            except Exception:  # noqa: BLE001 - saving a timestamp must not stop a close
                pass
        try:
            if self._tlog is not None:
                self._tlog.close()
                self._tlog = None
        except (OSError, ValueError):
            pass
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001 - closing a dead link must not raise
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


NETWORK_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")


class LinkURLError(LinkError):
    """A connection string that cannot name a link (a typo, a directory, a log file): a user
    mistake, exit 2, not a link that failed (exit 3)."""

    exit_code = 2


_TRY = "try udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT or a serial device"
_UNKNOWN = "unknown connection type"


def _bad_network_url(url: str) -> str | None:
    """Why a network URL (SCHEME:HOST:PORT or HOST:PORT) cannot be opened, or None: checked
    here so the user reads "port 'bar' is not a number", not pymavlink's int() error."""
    if is_serial_url(url) or url.lower().startswith("mcast:"):
        return None
    parts = url.split(":")
    if parts[0].lower() in NETWORK_SCHEMES:
        if len(parts) != 3:
            return f"expected {parts[0]}:HOST:PORT"
        port = parts[2]
    elif len(parts) == 2 and parts[1].isdigit():
        port = parts[1]
    else:
        return _UNKNOWN
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        return f"port '{port}' is not a number in 0..65535"
    return None


def check_url(url: str) -> str:
    """``url`` stripped, or :class:`LinkURLError` (one line, exit 2) for what cannot name a link:
    empty, a log file, a directory or other non-device file, an unknown scheme, a bad port. A
    serial device path that does not exist is a :class:`DeviceAbsentError` (it may appear: a USB
    autopilot enumerates after the companion boots; :func:`open_link_retrying` waits for it)."""
    import stat

    url = (url or "").strip()
    if not url:
        raise LinkURLError(f"empty connection URL ({_TRY})")
    if url.lower().endswith((".tlog", ".bin", ".log")):
        raise LinkURLError(f"{url}: is a log file, not a live link (use `mavobs replay` for logs)")
    if is_serial_url(url):
        if not os.path.exists(url):
            raise DeviceAbsentError(f"{url}: no such serial device")
        if os.path.isdir(url):
            raise LinkURLError(f"--connect {url}: is a directory, not a serial device")
        try:
            mode = os.stat(url).st_mode
        except OSError:
            mode = None
        if mode is not None and not stat.S_ISCHR(mode):
            raise LinkURLError(f"--connect {url}: is a regular file, not a serial device")
        return url
    bad = _bad_network_url(url)
    if bad is _UNKNOWN:
        raise LinkURLError(f"unknown connection string '{url}' ({_TRY})")
    if bad:
        raise LinkURLError(f"cannot open {url}: {bad} ({_TRY})")
    return url


#: MAVSDK's connection URLs (v1 and v2) -> pymavlink's scheme; udp:// and tcpin:// listen
_MAVSDK_SCHEMES = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "tcp": "tcp",
                   "tcpout": "tcp", "tcpin": "tcpin"}


def normalize_url(url: str) -> tuple[str, int | None]:
    """The connection strings of MAVSDK and MAVProxy in pymavlink's form, with the baud rate
    a URL carries (else None): ``udp://:14540`` and ``udpin://0.0.0.0:14540`` ->
    ``udpin:0.0.0.0:14540``; ``udpout://HOST:P`` -> ``udpout:HOST:P``; ``tcp://HOST:P`` ->
    ``tcp:HOST:P``; ``serial:///dev/ttyUSB0:57600`` and MAVProxy's ``/dev/ttyUSB0,57600`` ->
    ``/dev/ttyUSB0`` at 57600. Anything else is returned as given (stripped)."""
    u = (url or "").strip()
    scheme, sep, rest = u.partition("://")
    if sep:
        scheme = scheme.lower()
        if scheme == "serial":
            dev, colon, b = rest.rpartition(":")
            if colon and b.isdigit():
                return dev, int(b)
            return rest, None
        if scheme not in _MAVSDK_SCHEMES:
            raise LinkURLError(f"unknown connection string '{url}' ({_TRY})")
        host, colon, port = rest.rpartition(":")
        if not colon:
            raise LinkURLError(f"cannot open {url}: expected {scheme}://HOST:PORT ({_TRY})")
        ours = _MAVSDK_SCHEMES[scheme]
        host = host or ("0.0.0.0" if ours in ("udpin", "tcpin") else "127.0.0.1")
        return f"{ours}:{host}:{port}", None
    dev, comma, b = u.rpartition(",")
    if comma and b.isdigit() and is_serial_url(dev):
        return dev, int(b)
    return u, None


class DeviceAbsentError(LinkError):
    """The serial device named does not exist (yet: a USB autopilot appears when it has booted)."""


#: wall seconds between two attempts to open a link that refused (TCP) or is absent (serial)
RETRY_S = 0.5


def serial_devices() -> list[str]:
    """The serial devices an autopilot is usually on here (Linux names; empty elsewhere)."""
    import glob
    found = []
    for pattern in ("/dev/serial/by-id/*", "/dev/ttyACM*", "/dev/ttyUSB*", "/dev/ttyAMA*",
                    "/dev/ttyTHS*", "/dev/tty.usb*", "/dev/cu.usb*"):
        found.extend(sorted(glob.glob(pattern)))
    return found


def open_link_retrying(url: str, timeout_s: float, say=None, clock=time.monotonic,
                       sleep=time.sleep, **kwargs) -> Link:
    """:func:`open_link`, tried again every :data:`RETRY_S` for up to ``timeout_s`` wall seconds
    while the link cannot be opened yet (TCP connection refused, serial device absent), as
    MAVProxy waits for its master: a companion computer often boots before its autopilot.
    ``say(text)`` is told once what is awaited. A wrong URL (:class:`LinkURLError`) is raised at
    once; a serial device still absent at the end is a user mistake (exit 2) listing the serial
    devices that do exist; any other failure is the last :class:`LinkError`."""
    deadline = clock() + timeout_s
    told = False
    while True:
        try:
            return open_link(url, **kwargs)
        except LinkURLError:
            raise
        except LinkError as exc:
            left = deadline - clock()
            if left <= 0:
                if isinstance(exc, DeviceAbsentError):
                    here = serial_devices()
                    raise LinkURLError(
                        f"{exc} (waited {timeout_s:g} s; serial devices here: "
                        f"{', '.join(here) if here else 'none'}; or use udpin:, udpout:, "
                        "tcp:HOST:PORT)") from None
                raise LinkError(f"{exc} (tried for {timeout_s:g} s)") from None
            if say is not None and not told:
                say(f"{exc}: waiting for the autopilot, trying again for up to {timeout_s:g} s "
                    "(--heartbeat-timeout)")
                told = True
            sleep(min(RETRY_S, left))


def open_link(url: str, baud: int = 115200, source_system: int = DEFAULT_SOURCE_SYSTEM,
              source_component: int = DEFAULT_SOURCE_COMPONENT, heartbeat_hz: float = 1.0) -> Link:
    """Open ``url`` (udpin:, udpout:, udp:, tcp:, tcpin:, HOST:PORT or a serial device with
    ``baud``; MAVSDK's and MAVProxy's forms too, see :func:`normalize_url`) with pymavlink. Raises :class:`LinkError` with one line naming the URL
    (:class:`LinkURLError`, exit 2, when the URL itself is wrong: see :func:`check_url`)."""
    url, url_baud = normalize_url(url)
    baud = url_baud or baud
    url = check_url(url)
    _check_udp_port_free(url)
    try:
        conn = mavutil.mavlink_connection(url, baud=baud, source_system=source_system,
                                          source_component=source_component, retries=1,
                                          autoreconnect=False)
    except Exception as exc:  # noqa: BLE001 - sockets, serial, parsing: all one line
        msg = str(exc).strip() or type(exc).__name__
        raise LinkError(f"cannot open {url}: {msg}") from None
    if getattr(conn, "portdead", False):
        raise LinkError(f"cannot open {url}: port is dead")
    _quiet_dead_serial(conn)
    _widen_receive_buffer(conn)
    return Link(conn, url, heartbeat_hz=heartbeat_hz)


def _quiet_dead_serial(conn) -> None:
    """pymavlink's mavserial.write prints "Device X is dead" on stdout, unprefixed, the first
    time a write fails (the device unplugged, the pty's other end gone) and marks the port
    dead. The same here, silently: :meth:`Link.recv` then raises one LinkError naming the
    URL, which the companion reports in its own words."""
    if not isinstance(conn, mavutil.mavserial):
        return

    def write(buf):
        if conn.portdead:
            return -1
        try:
            return conn.port.write(bytes(buf))
        except Exception:  # noqa: BLE001 - pyserial's and the OS's errors alike: the port is gone
            conn.portdead = True
            return -1
    conn.write = write


def _check_udp_port_free(url: str) -> None:
    """A listening UDP URL (udpin:, udp:, bare HOST:PORT) whose port another program already
    listens on is a :class:`LinkURLError` (exit 2: two programs on one port is a set-up
    mistake). pymavlink binds with SO_REUSEADDR, and on Linux two
    such sockets share a port, each getting part of the traffic; a second companion (or a
    ground station) on the same port would silently take telemetry away from the first. A
    probe bound without SO_REUSEADDR fails when anyone holds the port."""
    import errno
    import socket

    low = url.lower()
    for prefix in ("udpin:", "udp:"):
        if low.startswith(prefix):
            rest = url[len(prefix):]
            break
    else:
        if is_serial_url(url) or ":" not in url or low.split(":", 1)[0] in (*NETWORK_SCHEMES, "mcast"):
            return
        rest = url
    host, _, port = rest.rpartition(":")
    try:
        port_n = int(port)
    except ValueError:
        return
    if port_n == 0:
        return
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind((host or "0.0.0.0", port_n))
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise LinkURLError(f"cannot open {url}: UDP port {port_n} is already in use (another "
                            "mavobs, MAVProxy or ground station listening there would share "
                            "the autopilot's telemetry with us)") from None
    finally:
        probe.close()


#: socket receive buffer asked for (the kernel caps it at net.core.rmem_max)
RCVBUF_BYTES = 4 << 20


def _widen_receive_buffer(conn) -> None:
    """A telemetry burst (an autopilot's parameter list, a lock-stepped simulator running far
    faster than real time) overflows the default ~200 kB UDP buffer while Python is busy, and a
    datagram lost there is lost for good; best effort, as a kernel may cap or refuse it."""
    sock = getattr(conn, "port", None)
    if not hasattr(sock, "setsockopt"):
        return
    import socket
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    except OSError:
        pass


# --- in-memory link for unit tests -------------------------------------------------------------
class _Pipe:
    def __init__(self):
        self.q: deque[bytes] = deque()


class MemoryConn:
    """A pymavlink-like connection over in-memory byte queues (one end of a pair). Encoding and
    decoding are pymavlink's ``MAVLink`` objects; only the transport is replaced."""

    def __init__(self, tx: _Pipe, rx: _Pipe, source_system: int, source_component: int):
        self._tx, self._rx = tx, rx
        self.mav = mavlink2.MAVLink(self, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self.portdead = False
        self.logfile = None
        self.target_system = 0
        self.target_component = 0

    def write(self, buf) -> None:
        if self.portdead:
            raise OSError("memory link closed")
        self._tx.q.append(bytes(buf))

    def recv_msg(self):
        while True:
            msg = self.mav.parse_char(b"")
            if msg is not None:
                return self._log(msg)
            if not self._rx.q:
                return None
            msg = self.mav.parse_char(self._rx.q.popleft())
            if msg is not None:
                return self._log(msg)

    def _log(self, msg):
        if self.logfile is not None and msg.get_type() != "BAD_DATA":
            self.logfile.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + msg.get_msgbuf())
        return msg

    def select(self, timeout: float) -> bool:
        if not self._rx.q:
            time.sleep(min(timeout, 0.001))
        return bool(self._rx.q)

    def setup_logfile(self, path: str, mode: str = "wb") -> None:
        self.logfile = open(path, mode)

    def close(self) -> None:
        self.portdead = True


def memory_pair(a_ids=(DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT), b_ids=(1, 1)):
    """Two connected :class:`MemoryConn` ends: (companion side, autopilot side)."""
    p1, p2 = _Pipe(), _Pipe()
    return MemoryConn(p1, p2, *a_ids), MemoryConn(p2, p1, *b_ids)


def memory_link(heartbeat_hz: float = 1.0, autopilot_ids=(1, 1)):
    """(Link for the companion, MemoryConn for a fake autopilot) joined in memory."""
    a, b = memory_pair(b_ids=autopilot_ids)
    return Link(a, "memory:", heartbeat_hz=heartbeat_hz), b
