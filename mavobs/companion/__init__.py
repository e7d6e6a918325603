"""The companion: telemetry -> MeasurementBuilder -> observer.step -> controller ->
SET_ATTITUDE_TARGET, driven by the autopilot's time_boot_ms (never the wall clock, except
for link-health timeouts). ``mavobs run`` and ``mavobs demo`` are built on it.

- :mod:`.loop`     the per-message core (no sockets; testable on an in-memory link)
- :mod:`.session`  connecting, requests, GUIDED/arm/takeoff/mission/land, faults, summary
- :mod:`.mission`  mission phases (hold, helix, waypoints, gust) in telemetry time
- :mod:`.hover`    online hover-thrust refinement
- :mod:`.log`      CSV log; :mod:`.report` status line and summary table
"""
