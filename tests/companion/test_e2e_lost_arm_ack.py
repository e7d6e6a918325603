"""Every ack of the arm command lost (a lossy link, a starved autopilot), the vehicle armed all
the same: the companion believes the autopilot's HEARTBEAT, as MAVProxy and QGroundControl do,
and flies, instead of "autopilot refused to arm (no answer)" with an armed vehicle left on the
ground. A UDP relay between a lock-stepped sim_vehicle and the companion drops the acks."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.report import Console
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import SimProcess, free_udp_port

from .relay import UdpRelay

pytestmark = pytest.mark.e2e

ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


class AckDropper(UdpRelay):
    """sim -> companion: datagrams holding a COMMAND_ACK of the arm command are dropped while
    arming (an ARM with param1 1 went by since the last disarm request)."""

    def __init__(self, companion_port):
        super().__init__(companion_port)
        self.arming = False

    def keep_from_sim(self, msgs) -> bool:
        return not (self.arming and any(m.get_type() == "COMMAND_ACK" and m.command == ARM
                                        for m in msgs))

    def seen_from_companion(self, msgs) -> None:
        for m in msgs:
            if m.get_type() == "COMMAND_LONG" and m.command == ARM:
                self.arming = m.param1 > 0.5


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
