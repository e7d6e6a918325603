"""Links: UDP (like SITL's ``--out`` / a fixed local ``--listen`` port), a pty serial port, and
the tlog writer. Framing, CRC and parsing are pymavlink's: each link (and each UDP peer) owns a
``MAVLink`` object whose file-like writer is the link; input goes through ``parse_buffer`` in
robust mode, so garbage, truncated packets and bad CRCs come back as BAD_DATA and are counted.

URL forms: ``udpout:HOST:PORT`` or bare ``HOST:PORT`` (send there, answer whoever replies),
``udpin:HOST:PORT`` / ``udp:HOST:PORT`` (bind HOST:PORT, answer whoever sends).
"""

from __future__ import annotations

import errno
import os
import socket
import struct
import tty

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.errors import UserError


class LinkError(UserError):
    pass


def _mav(writer, sysid: int, compid: int, mav1: bool = False):
    m = mavlink.MAVLink(writer, srcSystem=sysid, srcComponent=compid)
    m.robust_parsing = True
    if mav1:
        m.WIRE_PROTOCOL_VERSION = "1.0"
    return m


def parse_hostport(s: str, what: str) -> tuple[str, int]:
    host, sep, port = s.rpartition(":")
    if not sep or not host:
        raise LinkError(f"{what} '{s}': expected HOST:PORT, udpout:HOST:PORT or udpin:HOST:PORT")
    try:
        p = int(port)
    except ValueError:
        raise LinkError(f"{what} '{s}': port '{port}' is not a number") from None
    if not 0 <= p <= 65535:
        raise LinkError(f"{what} '{s}': port must be 0..65535")
    return host, p


class _Writer:
    """File-like target of a pymavlink MAVLink object: bytes go to one destination."""

    def __init__(self, fn):
        self.write = fn


class UdpLink:
    """One UDP socket. ``out=(host, port)``: SITL ``--out`` (send there from an ephemeral
    port; replies are answered too). ``listen=(host, port)``: bind there, answer senders."""

    def __init__(self, sysid: int, compid: int = 1, out=None, listen=None, mav1: bool = False, name=""):
        self.name = name or (f"udpout:{out[0]}:{out[1]}" if out else f"udpin:{listen[0]}:{listen[1]}")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            if listen:
                self.sock.bind(listen)
            else:
                self.sock.bind(("0.0.0.0", 0))
        except OSError as exc:
            raise LinkError(f"{self.name}: cannot bind ({exc.strerror})") from None
        self.sock.setblocking(False)
        self.sysid, self.compid, self.mav1 = sysid, compid, mav1
        self.dest = None
        if out:
            try:
                self.dest = socket.getaddrinfo(out[0], out[1], socket.AF_INET, socket.SOCK_DGRAM)[0][4]
            except socket.gaierror:
                raise LinkError(f"{self.name}: unknown host '{out[0]}'") from None
        self.peers: dict = {}          # addr -> parser MAVLink
        self.send_errors = 0
        self.mav = _mav(_Writer(self._send_all), sysid, compid, mav1)

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def _targets(self):
        t = list(self.peers)
        if self.dest is not None and self.dest not in self.peers:
            t.append(self.dest)
        return t

    def _send_all(self, buf: bytes) -> None:
        for addr in self._targets():
            try:
                self.sock.sendto(buf, addr)
            except OSError:
                self.send_errors += 1   # nobody listening yet (ICMP refused), buffer full...

    def send_to(self, buf: bytes, peer) -> None:
        try:
            self.sock.sendto(buf, peer)
        except OSError:
            self.send_errors += 1

    def _new_parser(self, addr):
        p = _mav(_Writer(lambda b, a=addr: self.send_to(b, a)), self.sysid, self.compid, self.mav1)
        self.peers[addr] = p
        return p

    def read(self):
        """All datagrams now waiting -> list of (message, peer); BAD_DATA included."""
        out = []
        for _ in range(1000):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue          # e.g. ECONNREFUSED reported for an earlier send
            p = self.peers.get(addr)
            if p is None:
                p = self._new_parser(addr)
            try:
                msgs = p.parse_buffer(data) or []
            except Exception as exc:  # pymavlink raises on some malformed input even robust
                msgs = [mavlink.MAVLink_bad_data(bytearray(data), f"parser error: {exc}")]
            if p.buf_len() > 0:
                # a datagram ends every packet it carries: leftover bytes are a truncated
                # packet; start the next datagram with a fresh parser instead of gluing them
                msgs.append(mavlink.MAVLink_bad_data(bytearray(), "truncated packet at end of datagram"))
                self._new_parser(addr)
            out.extend((m, addr) for m in msgs)
        return out

    def close(self):
        self.sock.close()


class SerialLink:
    """A pseudo-terminal: the slave path (``/dev/pts/N``) is what a user opens at any baud
    rate. The master side is non-blocking with an output queue; when nobody reads, old output
    is dropped (counted) instead of blocking the simulation."""

    MAX_QUEUE = 256 * 1024

    def __init__(self, sysid: int, compid: int = 1, mav1: bool = False):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)            # no echo, no line discipline: bytes are bytes
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.name = f"serial:{self.path}"
        self.queue = bytearray()
        self.dropped = 0
        self.send_errors = 0
        self.mav = _mav(_Writer(self._send), sysid, compid, mav1)
        self.peers = {"serial": self.mav}

    def fileno(self) -> int:
        return self.master

    def _send(self, buf: bytes) -> None:
        self.queue += buf
        self.flush()
        if len(self.queue) > self.MAX_QUEUE:
            cut = len(self.queue) - self.MAX_QUEUE
            del self.queue[:cut]
            self.dropped += cut

    def flush(self) -> None:
        while self.queue:
            try:
                n = os.write(self.master, self.queue)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.send_errors += 1
                return
            del self.queue[:n]

    def send_to(self, buf: bytes, peer) -> None:
        self._send(buf)

    def read(self):
        out = []
        self.flush()
        for _ in range(100):
            try:
                data = os.read(self.master, 65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                if exc.errno == errno.EIO:
                    break
                raise
            if not data:
                break
            try:
                msgs = self.mav.parse_buffer(data) or []
            except Exception as exc:
                msgs = [mavlink.MAVLink_bad_data(bytearray(data), f"parser error: {exc}")]
            out.extend((m, "serial") for m in msgs)
        return out

    def close(self):
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class TlogWriter:
    """A tlog as pymavlink writes and reads it (mavutil.mavfile.recv_msg with setup_logfile):
    each packet preceded by its big-endian uint64 time in microseconds since the epoch, low two
    bits cleared. Opened through ``mavutil.mavlogfile(write=True)``; records both directions."""

    def __init__(self, path: str):
        try:
            self.log = mavutil.mavlogfile(path, write=True)
        except OSError as exc:
            raise LinkError(f"--tlog {path}: cannot write ({exc.strerror})") from None
        self.count = 0

    def record(self, buf: bytes, unix_us: int) -> None:
        self.log.write(struct.pack(">Q", int(unix_us) & ~3) + bytes(buf))
        self.count += 1

    def close(self) -> None:
        try:
            self.log.f.flush()
            self.log.close()
        except (OSError, ValueError):
            pass


def make_udp_links(outs, listens, sysid, mav1=False):
    """UdpLinks for ``--out`` URLs (udpout:HOST:PORT or bare HOST:PORT: send there;
    udpin:/udp:HOST:PORT: bind) and ``--listen`` URLs (always bind)."""
    links = []
    for o in outs:
        scheme, _, rest = o.partition(":")
        if scheme == "udpout":
            links.append(UdpLink(sysid, out=parse_hostport(rest, "--out"), mav1=mav1, name=o))
        elif scheme in ("udpin", "udp"):
            links.append(UdpLink(sysid, listen=parse_hostport(rest, "--out"), mav1=mav1, name=o))
        elif scheme in ("tcp", "tcpin", "serial", "file"):
            raise LinkError(f"--out '{o}': only udpout:HOST:PORT, udpin:HOST:PORT or HOST:PORT are accepted "
                            "(use --serial for a serial port)")
        else:
            links.append(UdpLink(sysid, out=parse_hostport(o, "--out"), mav1=mav1, name=o))
    for li in listens:
        scheme, _, rest = li.partition(":")
        hp = rest if scheme in ("udpin", "udp") else li
        links.append(UdpLink(sysid, listen=parse_hostport(hp, "--listen"), mav1=mav1, name=f"udpin:{hp}"))
    return links
