"""Every ack of the arm command lost (a lossy link, a starved autopilot), the vehicle armed all
the same: the companion believes the autopilot's HEARTBEAT, as MAVProxy and QGroundControl do,
and flies, instead of "autopilot refused to arm (no answer)" with an armed vehicle left on the
ground. A UDP relay between a lock-stepped sim_vehicle and the companion drops the acks."""

import select
import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.report import Console
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import SimProcess, free_udp_port

pytestmark = pytest.mark.e2e

ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


class AckDropper:
    """sim -> companion: datagrams holding a COMMAND_ACK of an ARM (param1 1) request are
    dropped; everything else both ways is passed on."""

    def __init__(self, companion_port):
        self.sim_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sim_side.bind(("127.0.0.1", 0))
        self.port = self.sim_side.getsockname()[1]
        self.comp_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.comp_side.bind(("127.0.0.1", 0))
        self.companion = ("127.0.0.1", companion_port)
        self.sim_addr = None
        self.dropped = 0
        self.arming = False          # an ARM request (param1 1) went by since the last disarm
        self._p_sim = mavlink2.MAVLink(None)
        self._p_comp = mavlink2.MAVLink(None)
        self._p_sim.robust_parsing = self._p_comp.robust_parsing = True
        self.stop = threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)

    def _msgs(self, parser, data):
        try:
            return parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - the relay only peeks
            return []

    def _run(self):
        while not self.stop.is_set():
            r, _, _ = select.select([self.sim_side, self.comp_side], [], [], 0.05)
            for s in r:
                data, addr = s.recvfrom(65536)
                if s is self.sim_side:
                    self.sim_addr = addr
                    if self.arming and any(m.get_type() == "COMMAND_ACK" and m.command == ARM
                                           for m in self._msgs(self._p_sim, data)):
                        self.dropped += 1
                        continue
                    self.comp_side.sendto(data, self.companion)
                elif self.sim_addr is not None:
                    for m in self._msgs(self._p_comp, data):
                        if m.get_type() == "COMMAND_LONG" and m.command == ARM:
                            self.arming = m.param1 > 0.5
                    self.sim_side.sendto(data, self.sim_addr)

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(2)
        self.sim_side.close()
        self.comp_side.close()


def test_all_arm_acks_lost_the_heartbeat_decides(tmp_path):
    cport = free_udp_port()
    with AckDropper(cport) as relay:
        sim = SimProcess(["--lockstep", "--seed", "6", "--stream-rate", "0",
                          "--out", f"udpout:127.0.0.1:{relay.port}"],
                         log_path=str(tmp_path / "sim.log"), udp=False)
        opts = SessionOptions(url=f"udpin:127.0.0.1:{cport}", observer="hgo",
                              controller="backstepping", mission="hold@2", control=True,
                              quiet=True, heartbeat_timeout_s=60.0)
        console = Console(quiet=True)
        with sim:
            res = Session(opts, console=console).run()
    assert relay.dropped >= 1, console.events
    assert any("arm unanswered, but the autopilot's HEARTBEAT says armed" in e
               for e in console.events), console.events
    assert res.exit_code == 0 and "landed and disarmed" in console.events, console.events
