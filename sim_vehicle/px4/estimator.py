"""PX4's start-up as the wire sees it: before EKF2 has a global position there is no home, no
GLOBAL_POSITION_INT, GPS_RAW_INT has no 3D fix for the first part of it, SYS_STATUS's GPS and
pre-arm health bits are clear and arming is denied ("Resolve system health failures first").

Measured on the real PX4 1.16 SITL (SIH quad) log of the shared fixtures: home (HOME_POSITION
time_usec) at 4.47 s after boot, GPS_RAW_INT fix 3 with 10 satellites. Default
:data:`PX4_WARMUP_S` = 4.5 s; ``--ekf-warmup 0``: ready from boot (for tests of other
mechanics). The GPS fix comes at 40 % of the warm-up (our choice: PX4 SIH's GPS is simulated
from its first second; EKF2 then waits for its GPS checks). Pure: time in integer microseconds.
"""

from __future__ import annotations

#: simulated seconds from boot to EKF2's global position and home (PX4 1.16 SIH: 4.47 s)
PX4_WARMUP_S = 4.5
#: fraction of the warm-up at which GPS_RAW_INT reports a 3D fix
GPS_FIX_FRACTION = 0.4


class Startup:
    def __init__(self, warmup_s: float = PX4_WARMUP_S):
        self.ready_us = int(round(warmup_s * 1e6))
        self.fix_us = int(round(warmup_s * GPS_FIX_FRACTION * 1e6))
        self.announced = False

    def gps_fix(self, t_us: int) -> bool:
        return t_us >= self.fix_us

    def position_ok(self, t_us: int) -> bool:
        """EKF2 has a local and global position (home can be set)."""
        return t_us >= self.ready_us

    def next_event_us(self, t_us: int) -> int | None:
        return self.ready_us if t_us < self.ready_us else None
