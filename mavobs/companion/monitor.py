"""Monitor mode: the observer runs on the telemetry, nothing but HEARTBEAT and stream requests
is sent, for ``duration_s`` of telemetry time (summed over reboots) or until Ctrl-C."""

from __future__ import annotations


def monitor(pump_once, clock, streams, health, loop, say, observer: str,
            duration_s: float | None) -> KeyboardInterrupt | None:
    """Pump (``pump_once()``) until ``duration_s`` telemetry seconds were monitored (None:
    until interrupted), or the wall clock (``clock``, s) allowed twice that plus 30 s.
    ``streams`` counts the telemetry time, ``health`` watches the streams from here on,
    ``loop`` holds the first measurement. Returns the KeyboardInterrupt (Ctrl-C, or
    signals.Terminated) that stopped it, or None."""
    say(f"monitor mode: observer {observer} only, no setpoint, mode, arm "
        "or parameter write will be sent")
    health.watch_streams = True
    dur_us = None if duration_s is None else int(duration_s * 1e6)
    wall_end = None if duration_s is None else clock.now_s() + duration_s * 2 + 30
    # --duration is telemetry time monitored, summed over time_boot_ms segments (after a
    # reboot the autopilot's clock starts again near 0; see TelemetryStreams.on_segment)
    streams.start_count(loop.last_meas.t_us)
    try:
        while True:
            if dur_us is not None and streams.counted_us() >= dur_us:
                break
            if wall_end is not None and clock.now_s() > wall_end:
                say("monitor: telemetry time advanced slower than the wall clock allowed; stopping")
                break
            pump_once()
    except KeyboardInterrupt as exc:
        return exc
    return None
