"""Links: UDP (like SITL's ``--out`` / a fixed local ``--listen`` port), a pty serial port, and
the tlog writer. Framing, CRC and parsing are pymavlink's: each link (and each UDP peer) owns a
``MAVLink`` object whose file-like writer is the link; input goes through ``parse_buffer`` in
robust mode, so garbage, truncated packets and bad CRCs come back as BAD_DATA and are counted.

URL forms of ``--out``, as MAVProxy's ``--out`` (``mavutil.mavlink_connection(url, input=False)``):
``udpout:HOST:PORT``, ``udp:HOST:PORT`` or bare ``HOST:PORT`` (send there, answer whoever
replies), ``udpbcast:HOST:PORT`` (send there with SO_BROADCAST, e.g. to 192.168.1.255; once
someone replies, answer only the repliers, as pymavlink does) and ``udpin:HOST:PORT`` (bind
HOST:PORT, answer whoever sends). ``--listen`` always binds (``udpin:``, ``udp:`` or bare).

A listening socket is bound without SO_REUSEADDR: on Linux two sockets that both set it share
the port, each getting part of the traffic, so a second sim-vehicle (or a ground station) on the
same port would silently take commands away from the first. Without it the bind fails and the
user is told "UDP port P is already in use".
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


def _mav(writer, sysid: int, compid: int, mav1: bool = False, signer=None):
    m = mavlink.MAVLink(writer, srcSystem=sysid, srcComponent=compid)
    m.robust_parsing = True
    if mav1:
        m.WIRE_PROTOCOL_VERSION = "1.0"
    if signer is not None:
        signer(m)
    return m


ATTITUDE_ID = mavlink.MAVLINK_MSG_ID_ATTITUDE


class _Faults:
    """Fault injection and signing hooks shared by the link classes. ``now_us`` is the link's
    time (simulated under lock-step, wall otherwise), set by the simulator; ``track_attitude``
    makes the link remember which intact ATTITUDE frames reached which peer (the lock-step
    trigger when packets can be delayed or lost)."""

    signer = None
    faults_out = None
    faults_in = None
    track_attitude = False
    bypass_faults = False   # set while the lock-step re-sends a frame the faults already delivered

    def now_us(self) -> int:
        return 0

    def set_faults(self, out=None, inbound=None) -> None:
        self.faults_out, self.faults_in = out, inbound
        self.delivered_attitude: list = []
        self._check = mavlink.MAVLink(None)

    def _emit(self, buf: bytes, dest) -> None:
        if self.faults_out is None or self.bypass_faults:
            self._raw_send(buf, dest)
            return
        t = self.now_us()
        self.faults_out.send(t, buf, dest)
        self.pump(t)

    def pump(self, t_us: int) -> None:
        """Deliver the packets now due on the faulted output."""
        if self.faults_out is None:
            return
        for dest, pkt in self.faults_out.due(t_us):
            self._raw_send(pkt, dest)
            if self.track_attitude:
                self._note_attitude(pkt, dest)

    def next_due_us(self) -> int | None:
        ts = [f.next_due_us() for f in (self.faults_out, self.faults_in) if f is not None]
        ts = [t for t in ts if t is not None]
        return min(ts) if ts else None

    def _note_attitude(self, pkt: bytes, dest) -> None:
        if len(pkt) < 10:
            return
        msgid = pkt[7] | pkt[8] << 8 | pkt[9] << 16 if pkt[0] == 0xFD else pkt[5]
        if msgid != ATTITUDE_ID:
            return
        try:
            m = self._check.decode(bytearray(pkt))
        except Exception:
            return                    # corrupted: the peer's CRC check drops it too
        if m.get_type() == "ATTITUDE":
            self.delivered_attitude.append((dest, int(m.time_boot_ms)))

    def _inbound(self, data: bytes, addr) -> list:
        """A received chunk through the faulted input -> chunks now due (with their source)."""
        if self.faults_in is None:
            return [(addr, data)]
        t = self.now_us()
        self.faults_in.send(t, data, addr)
        return self.faults_in.due(t)

    def fault_counters(self) -> dict:
        out = {}
        for name, f in (("out", self.faults_out), ("in", self.faults_in)):
            if f is not None:
                out[name] = f.counters()
        return out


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


class UdpLink(_Faults):
    """One UDP socket. ``out=(host, port)``: SITL ``--out`` (send there from an ephemeral
    port; replies are answered too). ``listen=(host, port)``: bind there (no SO_REUSEADDR: a
    port someone holds is refused), answer senders. ``broadcast``: ``out`` is a broadcast
    address (SO_BROADCAST); after the first reply only the repliers are answered."""

    def __init__(self, sysid: int, compid: int = 1, out=None, listen=None, mav1: bool = False, name="",
                 signer=None, broadcast: bool = False):
        self.signer = signer
        self.set_faults()
        self.name = name or (f"udpout:{out[0]}:{out[1]}" if out else f"udpin:{listen[0]}:{listen[1]}")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.broadcast = bool(broadcast and out)
        if self.broadcast:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        try:
            if listen:
                self.sock.bind(listen)
            else:
                self.sock.bind(("0.0.0.0", 0))
        except OSError as exc:
            self.sock.close()
            if exc.errno == errno.EADDRINUSE:
                raise LinkError(f"{self.name}: UDP port {listen[1]} is already in use (another sim-vehicle, "
                                "SITL or ground station listens there)") from None
            raise LinkError(f"{self.name}: cannot bind ({exc.strerror})") from None
        self.sock.setblocking(False)
        self.sysid, self.compid, self.mav1 = sysid, compid, mav1
        self.dest = None
        if out:
            try:
                self.dest = socket.getaddrinfo(out[0], out[1], socket.AF_INET, socket.SOCK_DGRAM)[0][4]
            except socket.gaierror:
                self.sock.close()
                raise LinkError(f"{self.name}: unknown host '{out[0]}'") from None
        self.peers: dict = {}          # addr -> parser MAVLink
        self.send_errors = 0
        self.mav = _mav(_Writer(self._send_all), sysid, compid, mav1, signer)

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
            self._emit(buf, addr)

    def send_to(self, buf: bytes, peer) -> None:
        self._emit(buf, peer)

    def _raw_send(self, buf: bytes, addr) -> None:
        try:
            self.sock.sendto(buf, addr)
        except OSError:
            self.send_errors += 1   # nobody listening yet (ICMP refused), buffer full...

    def _new_parser(self, addr):
        if self.broadcast and addr != self.dest:
            # pymavlink's mavudp(broadcast=True): the first reply ends the broadcast; from
            # then on the repliers are answered (no second copy via the broadcast address)
            self.dest, self.broadcast = None, False
        p = _mav(_Writer(lambda b, a=addr: self.send_to(b, a)), self.sysid, self.compid, self.mav1,
                 self.signer)
        self.peers[addr] = p
        return p

    def read(self):
        """All datagrams now waiting (and, with inbound faults, those now due) -> list of
        (message, peer); BAD_DATA included."""
        out = []
        for _ in range(1000):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue          # e.g. ECONNREFUSED reported for an earlier send
            for a, d in self._inbound(data, addr):
                out.extend(self.feed(d, a))
        if self.faults_in is not None:
            for a, d in self.faults_in.due(self.now_us()):
                out.extend(self.feed(d, a))
        return out

    def feed(self, data: bytes, addr) -> list:
        """Parse one datagram from ``addr`` -> list of (message, addr); the byte-level entry
        of everything this link receives (what the fuzz tests drive)."""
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
        return [(m, addr) for m in msgs]

    def close(self):
        self.sock.close()


class SerialLink(_Faults):
    """A pseudo-terminal: the slave path (``/dev/pts/N``) is what a user opens at any baud
    rate. The master side is non-blocking with an output queue; when nobody reads, old output
    is dropped (counted) instead of blocking the simulation."""

    MAX_QUEUE = 256 * 1024

    def __init__(self, sysid: int, compid: int = 1, mav1: bool = False, signer=None):
        self.signer = signer
        self.set_faults()
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)            # no echo, no line discipline: bytes are bytes
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.name = f"serial:{self.path}"
        self.queue = bytearray()
        self.dropped = 0
        self.send_errors = 0
        self.mav = _mav(_Writer(lambda b: self._emit(b, "serial")), sysid, compid, mav1, signer)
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
        self._emit(buf, "serial")

    def _raw_send(self, buf: bytes, dest) -> None:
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
            for _, d in self._inbound(data, "serial"):
                out.extend(self.feed(d, "serial"))
        if self.faults_in is not None:
            for _, d in self.faults_in.due(self.now_us()):
                out.extend(self.feed(d, "serial"))
        return out

    def feed(self, data: bytes, addr="serial") -> list:
        """Parse a chunk of the serial byte stream -> list of (message, "serial")."""
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception as exc:
            msgs = [mavlink.MAVLink_bad_data(bytearray(data), f"parser error: {exc}")]
        return [(m, "serial") for m in msgs]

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


#: what ``--out`` accepts (one line of the errors and of --help)
OUT_FORMS = "udpout:HOST:PORT, udp:HOST:PORT or HOST:PORT (send), udpbcast:HOST:PORT (broadcast), udpin:HOST:PORT (bind)"


def make_udp_links(outs, listens, sysid, mav1=False, signer=None):
    """UdpLinks for ``--out`` URLs as MAVProxy's ``--out`` reads them (udpout:/udp:HOST:PORT or
    bare HOST:PORT: send there; udpbcast:HOST:PORT: broadcast there; udpin:HOST:PORT: bind)
    and ``--listen`` URLs (always bind). On a mistake the links made so far are closed."""
    links = []
    try:
        for o in outs:
            scheme, _, rest = o.partition(":")
            if scheme in ("udpout", "udp"):
                links.append(UdpLink(sysid, out=parse_hostport(rest, "--out"), mav1=mav1, name=o, signer=signer))
            elif scheme == "udpbcast":
                links.append(UdpLink(sysid, out=parse_hostport(rest, "--out"), mav1=mav1, name=o, signer=signer,
                                     broadcast=True))
            elif scheme == "udpin":
                links.append(UdpLink(sysid, listen=parse_hostport(rest, "--out"), mav1=mav1, name=o, signer=signer))
            elif scheme in ("tcp", "tcpin", "serial", "file", "mcast", "udpmcast", "ws", "wsserver"):
                raise LinkError(f"--out '{o}': only {OUT_FORMS} are accepted (use --serial for a serial port)")
            elif rest.count(":") == 1:      # SCHEME:HOST:PORT with a scheme not above
                raise LinkError(f"--out '{o}': unknown scheme '{scheme}:'; accepted: {OUT_FORMS}")
            else:
                links.append(UdpLink(sysid, out=parse_hostport(o, "--out"), mav1=mav1, name=o, signer=signer))
        _add_listens(links, listens, sysid, mav1, signer)
    except BaseException:
        for ln in links:
            ln.close()
        raise
    return links


def _add_listens(links, listens, sysid, mav1, signer):
    for li in listens:
        scheme, _, rest = li.partition(":")
        hp = rest if scheme in ("udpin", "udp") else li
        links.append(UdpLink(sysid, listen=parse_hostport(hp, "--listen"), mav1=mav1, name=f"udpin:{hp}",
                             signer=signer))
    return links
