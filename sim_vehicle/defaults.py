"""The defaults of the ArduCopter 4.x behaviours of issue 12, in one place.

Each default is still sim_vehicle's old behaviour, because the companion cannot yet cope with
what a real ArduCopter does (it is gaining readiness waits and pairing by time). Flipping a
default to the real autopilot's behaviour is one line here: set it to the ``ARDUCOPTER_*``
value beside it. ``SimConfig`` (in-process tests) and ``sim-vehicle``'s options both read
these; the environment variables SIM_VEHICLE_MSG_ORDER / SIM_VEHICLE_CYCLE_JITTER_MS still
override the first two where no option is given (docs/lockstep.md names them).

Measured on the real ArduCopter 4.7 SITL log (shared fixtures,
sitl-arducopter47-guided-companion.tlog): ATTITUDE before the positions in all 1108 cycles;
the positions stamped with the ATTITUDE's own time_boot_ms in all 1107 complete cycles (0 ms
spread); EKF ready (EKF_STATUS_REPORT flags 0x33f, SYS_STATUS pre-arm bit healthy,
LOCAL_POSITION_NED present) from the log's first cycle at boot + 48.7 s, about 42 s after boot
by the recording's notes (the log starts after it: the warm-up itself is not in it).
"""

from __future__ import annotations

#: frame order (sim_vehicle.telemetry.ORDERS)
ARDUCOPTER_MSG_ORDER = "ardupilot4"
DEFAULT_MSG_ORDER = "position-first"            # flip: = ARDUCOPTER_MSG_ORDER

#: stamp jitter within a frame, ms (0 in every cycle of the 4.7 SITL log; real boards stamp
#: each message when it is sent and may spread a cycle over a few ms)
ARDUCOPTER_CYCLE_JITTER_MS = 0.0
DEFAULT_CYCLE_JITTER_MS = 0.0                   # flip: = ARDUCOPTER_CYCLE_JITTER_MS

#: the EKF's warm-up, simulated s from boot to the origin (sim_vehicle.ekf): 4.7 SITL was ready
#: about 42 s after boot (the fixture's notes; its log starts ready, at boot + 48.7 s)
ARDUCOPTER_EKF_WARMUP_S = 42.0
DEFAULT_EKF_WARMUP_S = 0.0                      # flip: = ARDUCOPTER_EKF_WARMUP_S
#: ... and to the attitude alignment ("EKF3 IMU0 tilt alignment complete"); not in the log (it
#: starts after it): a few seconds in ArduCopter SITL, used whenever --ekf-align is not given
ARDUCOPTER_EKF_ALIGN_S = 3.0

#: ArduCopter's crash check (FS_CRASH_CHECK 1 there: "Crash: Disarming" once the vehicle lies
#: with a large attitude error); off here unless --crash / --crash-check, because a companion
#: flying the papers' gains into the ground reports a crash (exit 4) where the crash check would
#: disarm first
ARDUCOPTER_CRASH_CHECK = True
DEFAULT_CRASH_CHECK = False                     # flip: = ARDUCOPTER_CRASH_CHECK
