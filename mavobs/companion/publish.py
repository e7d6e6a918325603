"""What the session sends besides requests: the setpoints (counted, for a dialect that waits
for a stream of them) and the estimate, published for a GCS to plot."""

from __future__ import annotations

from mavobs.companion.clock import Clock
from mavobs.mavlink.setpoint import send_setpoint
from mavobs.model import state as S

#: telemetry time (us) between two published estimates (10 Hz)
PUBLISH_EVERY_US = 100_000


class SetpointStream:
    """Sends the loop's setpoints and counts them since :meth:`reset` (control start): how
    many, and the first and last time_boot_ms (ms); ``clock``: wall time (s)."""

    def __init__(self, clock: Clock):
        self.clock = clock
        self.n = 0
        self._first_ms: int | None = None
        self._last_ms: int | None = None
        self._first_wall = 0.0
        self._last_wall: float | None = None

    def reset(self) -> None:
        self.n, self._first_ms, self._last_ms, self._last_wall = 0, None, None, None

    def silent_s(self) -> float | None:
        """Wall seconds since the last setpoint was sent (None before the first since
        :meth:`reset`)."""
        return None if self._last_wall is None else self.clock.now_s() - self._last_wall

    def send(self, link, sp) -> None:
        """``sp`` (mavobs.mavlink.setpoint.Setpoint) onto ``link``, counted. The wall time is
        read before the send: a process stopped as the send returns (SIGSTOP takes effect at
        the syscall's exit) must count its silence from the send, not from its thaw."""
        now = self.clock.now_s()
        send_setpoint(link, sp)
        self.n += 1
        if self._first_ms is None:
            self._first_ms = sp.time_boot_ms
            self._first_wall = now
        self._last_ms = sp.time_boot_ms
        self._last_wall = now

    def streamed_s(self) -> float:
        """How long setpoints have streamed since control started: autopilot seconds between
        the first and the last one, and no more than the wall seconds since the first (a
        backlog of telemetry answered at once is a burst to the autopilot, not a stream)."""
        if self._first_ms is None or self._last_ms is None:
            return 0.0
        return min((self._last_ms - self._first_ms) * 1e-3, self.clock.now_s() - self._first_wall)


class EstimatePublisher:
    """The estimate's velocities and Euler rates (model frame, m/s and rad/s) at most every
    PUBLISH_EVERY_US of telemetry time: ``mode`` "debug" as two DEBUG_VECT (EST_VEL,
    EST_RATE), "named" as NAMED_VALUE_FLOAT e_<state>, "none" not at all."""

    def __init__(self, mode: str):
        self.mode = mode
        self._last_pub_us = 0

    def publish(self, link, loop) -> None:
        mode = self.mode
        if mode == "none" or loop.est is None:
            return
        t_us = loop.last_meas.t_us
        if t_us - self._last_pub_us < PUBLISH_EVERY_US:
            return
        self._last_pub_us = t_us
        x = loop.est.x
        ms = int(t_us // 1000)
        if mode == "debug":
            link.mav.debug_vect_send(b"EST_VEL", t_us, float(x[S.VX]), float(x[S.VY]), float(x[S.VZ]))
            link.mav.debug_vect_send(b"EST_RATE", t_us, float(x[S.DPHI]), float(x[S.DTHETA]),
                                     float(x[S.DPSI]))
        else:
            for i in (S.VX, S.VY, S.VZ, S.DPHI, S.DTHETA, S.DPSI):
                link.mav.named_value_float_send(ms, f"e_{S.STATE_NAMES[i]}"[:10].encode(), float(x[i]))
