"""The link's and the telemetry's health while a session runs: telemetry stale while we
control, streams that stopped while the autopilot's other messages still arrive (asked for
again), link dropouts, a peer we started that exited, and a link silent for too long (lost)."""

from __future__ import annotations

import math

from mavobs.companion.clock import Clock
from mavobs.mavlink.link import LinkError

#: wall seconds of a quiet link before the peer's ``peer_alive`` (if any) is asked
PEER_CHECK_S = 0.5
#: wall seconds without an ATTITUDE, while the autopilot's other messages (HEARTBEATs) still
#: arrive, after which the telemetry is asked for again, and again every as many seconds: its
#: streams stopped (a reboot forgets every SET_MESSAGE_INTERVAL; another client turned them
#: off). Longer than a lock-stepped emulator's command hold (0.6 s), during which no telemetry
#: time passes
STREAMS_STOPPED_S = 2.0
#: no message at all for this long (wall s) is a link dropout, not stopped streams
#: (HEARTBEATs come at 1 Hz): the streams count as stopped only once the link has lived again,
#: without ATTITUDE, for the whole threshold (a radio at the edge of range ends each dropout
#: with a HEARTBEAT)
LINK_GAP_S = 1.5


class Health:
    """Watches the wall time (s, ``clock``) since the last measurement and the last message.

    ``streams`` (:class:`mavobs.companion.streams.TelemetryStreams`) is asked again when the
    telemetry stops; ``say(text)`` reports; ``stale_s``: wall s without a measurement that is
    stale while controlling; ``link_timeout_s``: wall s of silence that is a lost link;
    ``monitor``: a monitor gives up on stopped streams after ``link_timeout_s`` (a flight goes
    on: the autopilot still takes its LAND)."""

    def __init__(self, clock: Clock, streams, say, stale_s: float, link_timeout_s: float,
                 monitor: bool):
        self.clock = clock
        self.streams = streams
        self.say = say
        self.stale_s = stale_s
        self.link_timeout_s = link_timeout_s
        self.monitor = monitor
        #: stopped streams are watched (asked for again) from the monitor's or the mission's
        #: start: before, a lock-stepped emulator holds its time still between set-up commands
        #: and sends no telemetry meanwhile
        self.watch_streams = False
        #: nothing heard for link_timeout_s, or the port died: no request can be answered
        self.link_lost = False
        self.last_att_wall: float | None = None       # the last measurement
        self.stale_reported = False
        self._streams_asked_wall: float | None = None   # last re-request after they stopped
        self._streams_first_ask_wall: float | None = None
        self._rx_prev_wall: float | None = None          # any message: for link dropouts
        self._alive_since_wall = -math.inf               # the end of the last dropout

    def on_message(self, now: float) -> None:
        """Any message arrived at wall time ``now`` (s)."""
        if self._rx_prev_wall is not None and now - self._rx_prev_wall > LINK_GAP_S:
            self._alive_since_wall = now
        self._rx_prev_wall = now

    def on_measurement(self) -> None:
        """A new measurement: the telemetry is back if it was said to be missing."""
        now = self.clock.now_s()
        if self.stale_reported or self._streams_asked_wall is not None:
            self.say(f"telemetry back after {now - self.last_att_wall:.1f} s without it")
            self.stale_reported = False
            self._streams_asked_wall = self._streams_first_ask_wall = None
        self.last_att_wall = now

    def _streams_stopped(self, link, since: float, link_age: float, now: float) -> None:
        """No ATTITUDE for ``since`` s while other messages kept arriving (the last
        ``link_age`` s ago, none missing for LINK_GAP_S since the last ATTITUDE or the end of a
        dropout): the streams stopped. The threshold is STREAMS_STOPPED_S or five periods of
        the rate asked for, whichever is longer. Asked for again every threshold; a monitor
        gives up after ``link_timeout_s``, once a re-request has had that long to be answered
        (a flight goes on: the autopilot still takes its LAND)."""
        asked_hz = self.streams.asked_hz
        if not self.watch_streams or self.last_att_wall is None or not asked_hz:
            return
        wait_s = max(STREAMS_STOPPED_S, 5.0 / asked_hz)
        alive_for = now - max(self.last_att_wall, self._alive_since_wall)
        if alive_for <= wait_s or link_age >= LINK_GAP_S or self.streams.requesting:
            return
        if self._streams_asked_wall is None or now - self._streams_asked_wall > wait_s:
            if self._streams_asked_wall is None:
                self._streams_first_ask_wall = now
                self.say(f"no ATTITUDE for {since:.1f} s while the autopilot's other messages "
                         "arrive (its streams stopped: a reboot, or another client turned them "
                         f"off): asked again at {asked_hz:g} Hz")
            self._streams_asked_wall = now
            self.streams.resend(link)
        if (self.monitor and since > self.link_timeout_s
                and now - self._streams_first_ask_wall > wait_s):
            raise LinkError(f"telemetry lost: no ATTITUDE from {link.url} for "
                            f"{self.link_timeout_s:g} s although the autopilot's HEARTBEATs "
                            "arrive, and asking again did not bring it back")

    def check(self, link, controlling: bool, hold_text: str, peer_alive=None) -> None:
        """After each pass of the receive pump: says stale telemetry while ``controlling``
        (the autopilot then does ``hold_text``), asks again for stopped streams, raises
        LinkError when ``peer_alive()`` says our peer exited or the link stayed silent."""
        now = self.clock.now_s()
        since = link_age = link.seconds_since_rx()
        if self.last_att_wall is not None:
            since = now - self.last_att_wall
        if controlling and not self.stale_reported and since > self.stale_s:
            self.stale_reported = True
            self.say(f"telemetry stale ({since:.1f} s without ATTITUDE): setpoints stopped, "
                     f"{hold_text}")
        self._streams_stopped(link, since, link_age, now)
        if link_age > PEER_CHECK_S and peer_alive is not None and not peer_alive():
            self.link_lost = True
            raise LinkError(f"link lost: the emulator behind {link.url} has exited")
        if link_age > self.link_timeout_s:
            self.link_lost = True
            raise LinkError(f"link lost: nothing received on {link.url} for "
                            f"{self.link_timeout_s:g} s")
