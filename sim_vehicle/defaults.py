"""The defaults of the ArduCopter 4.x behaviours of issue 12, in one place: each is the real
autopilot's (``DEFAULT_* = ARDUCOPTER_*``), so a companion tested against sim_vehicle meets what
a user's ArduCopter does: ATTITUDE before the positions of its cycle, 42 s of EKF warm-up before
it can arm in GUIDED (sim_vehicle.ekf's timeline, measured on a 4.7.0-dev SITL), the crash check
on. A test of other mechanics asks for the old behaviour explicitly (``--ekf-warmup 0``,
``--msg-order position-first``, ``--no-crash-check``). ``SimConfig`` (in-process) and
``sim-vehicle``'s options both read these; the environment variables SIM_VEHICLE_MSG_ORDER /
SIM_VEHICLE_CYCLE_JITTER_MS override the first two where no option is given
(docs/lockstep.md names them).

Measured on the real ArduCopter 4.7 SITL log (shared fixtures,
sitl-arducopter47-guided-companion.tlog): ATTITUDE before the positions in all 1108 cycles;
the positions stamped with the ATTITUDE's own time_boot_ms in all 1107 complete cycles (0 ms
spread). A 4.7.0-dev SITL built here (quad, copter.parm): EKF_STATUS_REPORT 0x33f and
LOCAL_POSITION_NED from 41.8 s after boot (docs/sim_vehicle_arducopter4.md has the timeline).
"""

from __future__ import annotations

#: frame order (sim_vehicle.telemetry.ORDERS)
ARDUCOPTER_MSG_ORDER = "ardupilot4"
DEFAULT_MSG_ORDER = ARDUCOPTER_MSG_ORDER

#: stamp jitter within a frame, ms (0 in every cycle of the 4.7 SITL log; real boards stamp
#: each message when it is sent and may spread a cycle over a few ms)
ARDUCOPTER_CYCLE_JITTER_MS = 0.0
DEFAULT_CYCLE_JITTER_MS = ARDUCOPTER_CYCLE_JITTER_MS

#: the EKF's warm-up, simulated s from boot to a position estimate (sim_vehicle.ekf scales its
#: measured timeline to it): 4.7.0-dev SITL had one 41.8 s after boot
ARDUCOPTER_EKF_WARMUP_S = 42.0
DEFAULT_EKF_WARMUP_S = ARDUCOPTER_EKF_WARMUP_S

#: ArduCopter's crash check (FS_CRASH_CHECK 1: "Crash: Disarming" once the vehicle lies with a
#: large attitude error for 2 s); --no-crash-check turns it off
ARDUCOPTER_CRASH_CHECK = True
DEFAULT_CRASH_CHECK = ARDUCOPTER_CRASH_CHECK
