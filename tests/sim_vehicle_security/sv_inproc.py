"""An in-process sim_vehicle for the fuzz and signing tests: built by the real CLI
(``sim_vehicle.cli.build``) with one loopback UDP link whose output is captured instead of sent,
and bytes fed to that link's byte-level entry (``UdpLink.feed``) then to the dispatcher, exactly
as the event loop does with a received datagram."""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim_vehicle.cli import build, build_parser

PEER = ("127.0.0.1", 40000)
GUIDED = 4


class InProcSim:
    """Ready to arm from boot (``--ekf-warmup 0``; the fuzz tests fly it armed at once)."""

    def __init__(self, *extra):
        args = build_parser().parse_args(["--lockstep", "--no-noise", "--quiet", "--stream-rate", "10",
                                          "--ekf-warmup", "0", "--listen", "udpin:127.0.0.1:0", *extra])
        self.sim = build(args)
        self.link = self.sim.links[0]
        self.sent: list[bytes] = []
        self.link._raw_send = lambda buf, addr: self.sent.append(bytes(buf))
        self.client = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    def feed(self, data: bytes, peer=PEER) -> None:
        for m, p in self.link.feed(bytes(data), peer):
            self.sim.handle(m, self.link, p)

    def send(self, msg, mav=None, peer=PEER) -> bytes:
        buf = bytes(msg.pack(mav or self.client))
        self.feed(buf, peer)
        return buf

    def step(self, ms: float) -> None:
        """Run the loop's events (physics, autopilot, telemetry) for ``ms`` simulated ms."""
        sim = self.sim
        end = sim.plant.t_us + int(ms * 1000)
        while sim.plant.t_us < end:
            t_next = min(sim.next_event_us(sim.plant.t_us), end)
            sim.plant.advance_to(t_next)
            sim.events(sim.plant.t_us)

    def command(self, cmd, *p, mav=None):
        p = list(p) + [0.0] * (7 - len(p))
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p), mav)

    def fly(self, mav=None, alt=3.0) -> None:
        """GUIDED, armed, climbed to ``alt`` m (asserted)."""
        self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3), mav)
        self.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED, mav=mav)
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, mav=mav)
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt, mav=mav)
        self.step(6000)
        assert self.sim.ap.armed and self.sim.plant.x[2] > alt - 0.3, self.sim.plant.x

    def finite(self) -> bool:
        p = self.sim.plant
        return all(np.isfinite(a).all() for a in (p.x, p.w, p.tgt, p.cst, p.pv, p.lim, p.cfg, p.env, p.gusts))

    def close(self) -> None:
        self.sim.close()
