"""Seeded link-fault injection for any sim_vehicle link (issue 6): loss, delay, jitter,
duplication, reordering, corruption and blackouts, applied to whole packets.

Pure and clock-free: the caller passes the send time (simulated or wall, in integer
microseconds) with each packet and asks which packets are due at a later time, so the same
injector serves lock-step and real-time runs and is deterministic for a seed.

    faults = FaultSpec.parse_args(loss=0.2, delay_ms=0, jitter_ms=50, ...)
    inj = FaultInjector(faults, seed=1)
    inj.send(t_us, packet_bytes)        # queue a packet
    for pkt in inj.due(t_us): sock.send(pkt)

Reordering follows from jitter (independent per-packet delays) and, with ``reorder``, from
holding a packet back behind the next one. Corruption flips one random bit of the packet, so
the receiver's CRC check must catch it.

Counter-based: a packet's fate (lost, corrupted, duplicated, held back, its delay) is a hash of
(seed, its MAVLink message id, its send time, how many packets with that id were offered at
that time before it), not the next draws of one sequential stream. Under lock-step the send
time is simulated, so the pattern a flight's telemetry meets does not depend on how many
packets went before it: with a stream, every command retry, wall-clock-paced set-up message or
extra STATUSTEXT shifted the whole pattern of the flight that followed.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import struct
from dataclasses import dataclass

import numpy as np

from mavobs.errors import UserError


@dataclass(frozen=True)
class FaultSpec:
    """What to inject. Probabilities in [0, 1]; times in milliseconds / seconds as named.

    blackout: tuples (start_s, length_s) of link time during which nothing is delivered.
    """

    loss: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    blackout: tuple[tuple[float, float], ...] = ()

    def __post_init__(self):
        for name in ("loss", "duplicate", "reorder", "corrupt"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise UserError(f"--{name} {v}: a probability must be between 0 and 1")
        for name in ("delay_ms", "jitter_ms"):
            v = getattr(self, name)
            if not (0.0 <= v <= 60_000.0):
                raise UserError(f"--{name.replace('_ms', '')} {v}: milliseconds from 0 to 60000")
        for start, length in self.blackout:
            if not (start >= 0 and length > 0):
                raise UserError(f"--blackout {start}:{length}: want START:LEN seconds, START >= 0, LEN > 0")

    @property
    def active(self) -> bool:
        return any((self.loss, self.delay_ms, self.jitter_ms, self.duplicate, self.reorder,
                    self.corrupt, self.blackout))

    @staticmethod
    def parse_blackout(spec: str) -> tuple[float, float]:
        """'START:LEN' seconds -> (start_s, length_s); one clear error otherwise."""
        try:
            a, b = spec.split(":")
            out = (float(a), float(b))
        except ValueError:
            raise UserError(f"--blackout '{spec}': want START:LEN in seconds, e.g. 30:5") from None
        if not (np.isfinite(out).all() and out[0] >= 0 and out[1] > 0):
            raise UserError(f"--blackout '{spec}': want START >= 0 and LEN > 0 seconds")
        return out


@dataclass
class FaultCounters:
    sent: int = 0
    delivered: int = 0
    lost: int = 0
    blacked_out: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def packet_msgid(pkt: bytes) -> int:
    """MAVLink message id of a packet (v2 or v1), -1 for anything else (a raw chunk)."""
    if len(pkt) >= 10 and pkt[0] == 0xFD:
        return pkt[7] | pkt[8] << 8 | pkt[9] << 16
    if len(pkt) >= 6 and pkt[0] == 0xFE:
        return pkt[5]
    return -1


class FaultInjector:
    """Queue of packets in flight on one link, with faults drawn from a seeded, counter-based
    generator (module docstring): the draws for a packet depend on the seed, its message id,
    its send time and its copy index at that time only."""

    _U53 = 2.0 ** -53

    def __init__(self, spec: FaultSpec, seed=0):
        self.spec = spec
        # 32 key bytes from the seed (an int or a sequence of ints, as numpy takes it)
        self._key = np.random.SeedSequence(seed).generate_state(8, np.uint32).tobytes()
        self._heap: list[tuple[int, int, bytes]] = []
        self._seq = itertools.count()
        self._held: tuple[int, bytes, int] | None = None   # (send time, packet, its delay us)
        self._copy_t = None                  # send time the copy counts below are for
        self._copies: dict[int, int] = {}    # message id -> packets offered at _copy_t
        self.counters = FaultCounters()

    def draws(self, msgid: int, t_us: int, copy: int, part: int = 0) -> list[float]:
        """Eight uniforms in [0, 1) for (message id, send time, copy index, part)."""
        h = hashlib.blake2b(struct.pack("<qqqq", msgid, t_us, copy, part), key=self._key,
                            digest_size=64).digest()
        return [(x >> 11) * self._U53 for x in struct.unpack("<8Q", h)]

    def _in_blackout(self, t_us: int) -> bool:
        t = t_us * 1e-6
        return any(s <= t < s + n for s, n in self.spec.blackout)

    def _delay_us(self, u: float) -> int:
        d = self.spec.delay_ms
        if self.spec.jitter_ms > 0:
            d += u * self.spec.jitter_ms
        return int(round(d * 1000.0))

    def _push(self, t_us: int, pkt: bytes, delay_us: int) -> None:
        heapq.heappush(self._heap, (t_us + delay_us, next(self._seq), pkt))

    def send(self, t_us: int, packet: bytes) -> None:
        """Offer ``packet`` to the link at time ``t_us``."""
        s, c = self.spec, self.counters
        c.sent += 1
        t_us = int(t_us)
        if t_us != self._copy_t:
            self._copy_t, self._copies = t_us, {}
        msgid = packet_msgid(packet)
        copy = self._copies.get(msgid, 0)
        self._copies[msgid] = copy + 1
        if self._in_blackout(t_us):
            c.blacked_out += 1
            return
        u = self.draws(msgid, t_us, copy)
        if s.loss and u[0] < s.loss:
            c.lost += 1
            return
        pkt = bytes(packet)
        if s.corrupt and u[1] < s.corrupt and pkt:
            b = bytearray(pkt)
            i = min(int(u[2] * len(b)), len(b) - 1)
            b[i] ^= 1 << min(int(u[3] * 8), 7)
            pkt = bytes(b)
            c.corrupted += 1
        copies = 2 if (s.duplicate and u[4] < s.duplicate) else 1
        if copies == 2:
            c.duplicated += 1
        # per copy: (hold back?, delay); the second copy's from a second hash
        fates = [(u[5], u[6])]
        if copies == 2:
            v = self.draws(msgid, t_us, copy, 1)
            fates.append((v[0], v[1]))
        for u_reorder, u_delay in fates:
            delay = self._delay_us(u_delay)
            if self._held is not None:
                # the held-back packet goes out right after this one: a swap
                self._push(t_us, pkt, delay)
                held_t, held, held_delay = self._held
                self._held = None
                self._push(t_us, held, held_delay)
            elif s.reorder and u_reorder < s.reorder:
                self._held = (t_us, pkt, delay)
                c.reordered += 1
            else:
                self._push(t_us, pkt, delay)

    def due(self, t_us: int) -> list[bytes]:
        """Packets whose delivery time is <= ``t_us``, in delivery order (blackouts at
        delivery time drop them too)."""
        out = []
        while self._heap and self._heap[0][0] <= t_us:
            tdel, _, pkt = heapq.heappop(self._heap)
            if self._in_blackout(tdel):
                self.counters.blacked_out += 1
                continue
            out.append(pkt)
        self.counters.delivered += len(out)
        return out

    def flush(self, t_us: int) -> list[bytes]:
        """Release a held-back packet (no packet came to swap with) and what is due."""
        if self._held is not None:
            held_t, held, held_delay = self._held
            self._held = None
            self._push(held_t, held, held_delay)
        return self.due(t_us)

    @property
    def next_due_us(self) -> int | None:
        """Delivery time of the earliest queued packet (None if nothing is queued; a held-back
        packet waits for the next one sent)."""
        return self._heap[0][0] if self._heap else None

    @property
    def in_flight(self) -> int:
        return len(self._heap) + (self._held is not None)
