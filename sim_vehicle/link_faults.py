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
"""

from __future__ import annotations

import heapq
import itertools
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


class FaultInjector:
    """Queue of packets in flight on one link, with faults drawn from a seeded generator."""

    def __init__(self, spec: FaultSpec, seed: int = 0):
        self.spec = spec
        self._rng = np.random.default_rng(seed)
        self._heap: list[tuple[int, int, bytes]] = []
        self._seq = itertools.count()
        self._held: tuple[int, bytes] | None = None
        self.counters = FaultCounters()

    def _in_blackout(self, t_us: int) -> bool:
        t = t_us * 1e-6
        return any(s <= t < s + n for s, n in self.spec.blackout)

    def _delay_us(self) -> int:
        d = self.spec.delay_ms
        if self.spec.jitter_ms > 0:
            d += self._rng.uniform(0.0, self.spec.jitter_ms)
        return int(round(d * 1000.0))

    def _push(self, t_us: int, pkt: bytes) -> None:
        heapq.heappush(self._heap, (t_us + self._delay_us(), next(self._seq), pkt))

    def send(self, t_us: int, packet: bytes) -> None:
        """Offer ``packet`` to the link at time ``t_us``."""
        s, rng, c = self.spec, self._rng, self.counters
        c.sent += 1
        if self._in_blackout(t_us):
            c.blacked_out += 1
            return
        if s.loss and rng.random() < s.loss:
            c.lost += 1
            return
        pkt = bytes(packet)
        if s.corrupt and rng.random() < s.corrupt and pkt:
            b = bytearray(pkt)
            i = int(rng.integers(len(b)))
            b[i] ^= 1 << int(rng.integers(8))
            pkt = bytes(b)
            c.corrupted += 1
        copies = 2 if (s.duplicate and rng.random() < s.duplicate) else 1
        if copies == 2:
            c.duplicated += 1
        for _ in range(copies):
            if self._held is not None:
                # the held-back packet goes out right after this one: a swap
                self._push(t_us, pkt)
                held_t, held = self._held
                self._held = None
                self._push(t_us, held)
            elif s.reorder and rng.random() < s.reorder:
                self._held = (t_us, pkt)
                c.reordered += 1
            else:
                self._push(t_us, pkt)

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
            held_t, held = self._held
            self._held = None
            self._push(held_t, held)
        return self.due(t_us)

    @property
    def next_due_us(self) -> int | None:
        """Delivery time of the earliest queued packet (None if nothing is queued; a held-back
        packet waits for the next one sent)."""
        return self._heap[0][0] if self._heap else None

    @property
    def in_flight(self) -> int:
        return len(self._heap) + (self._held is not None)
