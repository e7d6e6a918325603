"""The telemetry a session asks the autopilot for: the rate requests, asking again when the
telemetry is far slower than asked for or the autopilot rebooted, and the telemetry time
counted across reboots (time_boot_ms segments)."""

from __future__ import annotations

from mavobs.mavlink import requests as rq

#: telemetry rate (Hz) while setting up, taking off and landing in control mode
SETUP_HZ = 4.0


def telemetry_rates(hz: float) -> dict:
    """The measured messages and their rates (Hz) for a telemetry rate of ``hz``."""
    return {"LOCAL_POSITION_NED": hz, "ATTITUDE": hz, "SERVO_OUTPUT_RAW": hz,
            "GLOBAL_POSITION_INT": min(hz, 10.0), "ATTITUDE_TARGET": min(hz, 10.0)}


class TelemetryStreams:
    """What was asked for and when: ``asked_hz`` (Hz, 0 before any request), ``requesting``
    (acks awaited: no watchdog repeats meanwhile), ``rerequests`` (how many times asked
    again). ``say(text)`` reports; ``signing_hint()`` is the hint for an autopilot that
    ignores unsigned requests, or None."""

    def __init__(self, telemetry_hz: float, control: bool, say, signing_hint):
        #: the flying rate (Hz)
        self.telemetry_hz = telemetry_hz
        self.control = control
        self.say = say
        self.signing_hint = signing_hint
        self.asked_hz = 0.0
        self.requesting = False
        self.rerequests = 0
        self._slow_run = 0
        self._last_rerequest_us = -(1 << 62)
        self._segment_seen: int | None = None
        #: telemetry time counted over time_boot_ms segments (monitor --duration across a
        #: reboot): the finished segments' sum, and where the counting started in this one (us)
        self._counted_us = 0
        self._count_t0_us: int | None = None
        self._meas_t_last_us: int | None = None

    def request(self, link, hz: float | None = None, quiet: bool = False, on_other=None) -> None:
        """Ask for the measured messages at ``hz`` (default the full telemetry rate). In
        control mode the set-up, take-off and landing run at SETUP_HZ: an autopilot that is
        not yet lock-stepped to our setpoints (sim_vehicle free-running) would otherwise flood
        the link faster than it can be read."""
        hz = self.telemetry_hz if hz is None else hz
        rates = telemetry_rates(hz)
        self.asked_hz = hz
        self.requesting = True        # no watchdog repeats while the acks are awaited
        try:
            how, unanswered = rq.request_telemetry(link, rates, on_other=on_other)
        finally:
            self.requesting = False
        if unanswered:
            self.say(f"no answer to the {hz:g} Hz request for {', '.join(unanswered)} (a lossy "
                     "link?): asked again if it stays slow")
        if not quiet:
            when = (f" for set-up and take-off, {self.telemetry_hz:g} Hz once flying"
                    if self.control and hz != self.telemetry_hz else "")
            self.say(f"telemetry requested at {hz:g} Hz{when} ("
                     + ("SET_MESSAGE_INTERVAL" if how == "interval" else
                        "REQUEST_DATA_STREAM: SET_MESSAGE_INTERVAL was refused") + ")")
            if how != "interval" and self.signing_hint():
                self.say("note: " + self.signing_hint())

    def resend(self, link) -> None:
        """The last rate asked for, once more, not waiting for acks (counted in rerequests)."""
        self.rerequests += 1
        rq.send_telemetry_request(link, telemetry_rates(self.asked_hz))

    def drop_to(self, link, hz: float) -> None:
        """Ask for ``hz`` without waiting for acks, unless it is what was asked for last."""
        if self.asked_hz != hz:
            self.asked_hz = hz
            rq.send_telemetry_request(link, telemetry_rates(hz))

    def rate_watchdog(self, link, m, controlling: bool) -> None:
        """While flying, telemetry far slower than asked for (a request or its ack lost on a
        lossy link, an autopilot that rebooted) is asked for again, at most once a second.
        ``m``: the last measurement."""
        if (not controlling or m is None or m.dt_s is None or not self.asked_hz
                or self.requesting):
            self._slow_run = 0
            return
        if m.dt_s <= 2.5 / self.asked_hz:
            self._slow_run = 0
            return
        self._slow_run += 1
        # at most once a second of telemetry time (a lock-stepped emulator's time is what the
        # flight runs on; on a real autopilot it is the wall clock)
        since_us = m.t_us - self._last_rerequest_us
        if self._slow_run >= 3 and (since_us > 1_000_000 or since_us < 0):
            self._last_rerequest_us = m.t_us
            self.rerequests += 1
            self.say(f"telemetry at {1.0 / m.dt_s:.0f} Hz, {self.asked_hz:g} Hz asked for: "
                     "asked again")
            rq.send_telemetry_request(link, telemetry_rates(self.asked_hz))

    def on_segment(self, link, segment: int, t_us: int) -> None:
        """Every measurement's segment and time (us). A new time_boot_ms segment: the autopilot
        rebooted and forgot our message intervals (as MAVProxy and MAVSDK do, they are asked
        for again), and the telemetry time counted goes on from the new clock's start."""
        if self._segment_seen is not None and segment != self._segment_seen:
            if self._count_t0_us is not None and self._meas_t_last_us is not None:
                self._counted_us += self._meas_t_last_us - self._count_t0_us
                self._count_t0_us = t_us
            if self.asked_hz:
                self.rerequests += 1
                self.say("autopilot rebooted (its time_boot_ms went back): telemetry asked "
                         f"for again at {self.asked_hz:g} Hz")
                rq.send_telemetry_request(link, telemetry_rates(self.asked_hz))
        self._segment_seen = segment
        self._meas_t_last_us = t_us

    def start_count(self, t_us: int) -> None:
        """Count telemetry time (us) from ``t_us`` on."""
        self._count_t0_us = self._meas_t_last_us = t_us
        self._counted_us = 0

    def counted_us(self) -> int:
        """Telemetry time (us) since :meth:`start_count`, summed over reboots."""
        if self._count_t0_us is None or self._meas_t_last_us is None:
            return 0
        return self._counted_us + self._meas_t_last_us - self._count_t0_us
