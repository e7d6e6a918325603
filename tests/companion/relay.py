"""A UDP relay between a sim_vehicle child and the companion, on 127.0.0.1, that peeks at the
MAVLink it passes on: subclasses say which datagrams from the sim are dropped (a telemetry
blackout, lost acks) and watch what the companion sends."""

import select
import socket
import threading

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


class UdpRelay:
    """The sim sends to ``port``; the companion listens on ``companion_port``."""

    def __init__(self, companion_port):
        self.sim_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sim_side.bind(("127.0.0.1", 0))
        self.port = self.sim_side.getsockname()[1]
        self.comp_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.comp_side.bind(("127.0.0.1", 0))
        self.companion = ("127.0.0.1", companion_port)
        self.sim_addr = None
        self.dropped = 0
        self._p_sim = mavlink2.MAVLink(None)
        self._p_comp = mavlink2.MAVLink(None)
        self._p_sim.robust_parsing = self._p_comp.robust_parsing = True
        self.stop = threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)

    # hooks
    def keep_from_sim(self, msgs) -> bool:
        """Pass this datagram (its decoded ``msgs``) from the sim on to the companion?"""
        return True

    def seen_from_companion(self, msgs) -> None:
        """The companion sent ``msgs`` (always passed on)."""

    @staticmethod
    def _msgs(parser, data):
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
                    if not self.keep_from_sim(self._msgs(self._p_sim, data)):
                        self.dropped += 1
                        continue
                    self.comp_side.sendto(data, self.companion)
                elif self.sim_addr is not None:
                    self.seen_from_companion(self._msgs(self._p_comp, data))
                    self.sim_side.sendto(data, self.sim_addr)

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(2)
        self.sim_side.close()
        self.comp_side.close()
