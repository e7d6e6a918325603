"""The autopilot's state as its HEARTBEATs tell it (armed, mode, how many seen, signed), and
the take-over watch while we fly: a HEARTBEAT out of our modes, or disarmed, not by our
command, is someone else's decision (:class:`~mavobs.companion.signals.TakenOver`)."""

from __future__ import annotations

from mavobs.companion.signals import TakenOver
from mavobs.mavlink import requests as rq

#: MAVLink 2 incompat flag of a signed packet (its header says so even when we cannot check it)
MAVLINK_IFLAG_SIGNED = 0x01


def is_signed_packet(msg) -> bool:
    """True when ``msg`` arrived with a MAVLink 2 signature (checked or not)."""
    h = getattr(msg, "_header", None)
    return bool(h is not None and int(getattr(h, "incompat_flags", 0)) & MAVLINK_IFLAG_SIGNED)


class AutopilotWatch:
    """From the autopilot's first HEARTBEAT on (every one updates them): ``armed``, ``mode``
    (a name), ``hb_count`` (so a wait can ask for one sent after it began), ``signs`` (a
    signed one was seen: we may have no key to answer it with).

    ``state`` while we fly: "waiting" (for our mode and the arming to show), "armed" (a
    HEARTBEAT showed the vehicle armed in ``our_modes``: another mode, or disarmed, is a
    take-over), "land" (our landing: a mode other than the landing mode while armed is a
    pilot's), None (not watching)."""

    def __init__(self):
        self.armed = False
        self.mode = None
        self.hb_count = 0
        self.signs = False
        self.state: str | None = None
        #: the modes that are ours while we fly (the dialect's; PX4: HOLD and TAKEOFF until
        #: OFFBOARD shows, then OFFBOARD alone)
        self.our_modes: frozenset = frozenset()

    def on_heartbeat(self, msg, loop, dialect, silent_s: float | None = None) -> None:
        """The autopilot's HEARTBEAT ``msg``; raises TakenOver (after stopping ``loop``'s
        setpoints) when it is someone else's decision. ``silent_s``: wall seconds since our
        last setpoint (names the autopilot's stream-loss failsafe as the cause)."""
        self.armed = rq.is_armed(msg)
        self.mode = rq.mode_name(msg)
        self.hb_count += 1
        if is_signed_packet(msg):
            self.signs = True
        if self.state is None:
            return
        if self.state == "land":
            self._watch_landing(loop, dialect)
            return
        ours = self.mode in self.our_modes
        if self.state == "waiting":
            if ours and self.armed:
                self.state = "armed"     # our mode change and arming have shown up
            return
        if ours and self.armed:
            return
        limit = getattr(dialect, "stream_loss_s", None)
        if limit is not None and silent_s is not None and silent_s > limit and self.armed:
            self.stream_lost(loop, silent_s, dialect)
        self.take_over(loop)

    def stream_lost(self, loop, silent_s: float, dialect) -> None:
        """No setpoint was sent for ``silent_s`` wall seconds, longer than the dialect's
        ``stream_loss_s`` (telemetry stopped, or this process stalled): the autopilot's
        stream-loss failsafe has the vehicle, and a setpoint now would hand it back to us
        (on a stalled process's backlog, to stale control). Stop, send nothing."""
        self.state = None
        loop.stop_control()
        m = loop.last_meas
        t = f" at t={m.t_us * 1e-6:.2f} s" if m is not None else ""
        mode = (f"mode {self.mode}" if self.mode not in self.our_modes else
                f"its fallback mode; the last HEARTBEAT read, from before, said {self.mode}")
        raise TakenOver(
            f"no setpoint sent for {silent_s:.1f} s{t} (no telemetry answered: it stopped, or "
            f"this process stalled), longer than "
            f"{dialect.stream_loss_param} {dialect.stream_loss_s:g} s: {dialect.stream_loss_text} "
            f"has the vehicle ({mode}); control stopped and nothing more is sent "
            "(a stale setpoint would put it back under our control)")

    def on_disarm_text(self, loop) -> None:
        """The autopilot announced a disarm (STATUSTEXT) while armed in our mode: a disarm we
        did not send, known before the next HEARTBEAT (up to a second later, when the vehicle
        may already have fallen: not a crash of ours)."""
        self.armed = False
        self.take_over(loop)

    def take_over(self, loop) -> None:
        """Not our doing: we send no mode change or disarm while watching. Stop the setpoints
        at once (this very message may be handled inside a request's wait)."""
        self.state = None
        loop.stop_control()
        m = loop.last_meas
        t = f" at t={m.t_us * 1e-6:.2f} s" if m is not None else ""
        if not self.armed:
            why = (f"vehicle disarmed mid-flight, not by us{t} (mode {self.mode}; a pilot, a "
                   "GCS or the autopilot's own failsafe): control stopped, no landing commanded")
        else:
            why = (f"pilot took over (mode {self.mode}){t}: control stopped, the vehicle is "
                   f"left in {self.mode}")
        raise TakenOver(why)

    def _watch_landing(self, loop, dialect) -> None:
        """While we land, a mode other than LAND while still armed is someone else's (a pilot
        taking the landing over on the RC): we stop waiting for the touch-down and send no
        disarm (the vehicle may be flying low under the pilot). Our own mode (GUIDED, OFFBOARD)
        is not one: a HEARTBEAT sent just before our LAND can arrive after it."""
        if self.mode == dialect.land_mode or self.mode in self.our_modes or not self.armed:
            return
        self.state = None
        m = loop.last_meas
        t = f" at t={m.t_us * 1e-6:.2f} s" if m is not None else ""
        raise TakenOver(f"pilot took over during our landing (mode {self.mode}){t}: the "
                        f"vehicle is left in {self.mode}, no disarm sent")

    def disarmed_since(self, hb_count: int) -> bool:
        """A HEARTBEAT sent after ``hb_count`` of them reports the vehicle disarmed."""
        return self.hb_count > hb_count and not self.armed
