"""One direction of one link through ``link_faults.FaultInjector``: an injector per remote
address (each destination is its own channel), seeded from (seed, link number, direction,
destination number) so a run is reproducible, and counters summed over destinations."""

from __future__ import annotations

from sim_vehicle.link_faults import FaultCounters, FaultInjector, FaultSpec


class FaultPath:
    def __init__(self, spec: FaultSpec, seed: int, link_no: int, direction: int):
        self.spec = spec
        self._seed = (int(seed) & 0xFFFFFFFF, link_no, direction)
        self._inj: dict = {}

    def _for(self, dest) -> FaultInjector:
        inj = self._inj.get(dest)
        if inj is None:
            inj = self._inj[dest] = FaultInjector(self.spec, seed=[*self._seed, len(self._inj)])
        return inj

    def send(self, t_us: int, pkt: bytes, dest) -> None:
        self._for(dest).send(t_us, pkt)

    def due(self, t_us: int) -> list:
        """(dest, packet) pairs due by ``t_us``."""
        out = []
        for dest, inj in self._inj.items():
            out.extend((dest, p) for p in inj.due(t_us))
        return out

    def next_due_us(self) -> int | None:
        ts = [t for t in (inj.next_due_us for inj in self._inj.values()) if t is not None]
        return min(ts) if ts else None

    def counters(self) -> dict:
        tot = FaultCounters().as_dict()
        for inj in self._inj.values():
            for k, v in inj.counters.as_dict().items():
                tot[k] += v
        return tot
