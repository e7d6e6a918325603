"""The autopilot's estimator as the wire sees it (issue 12): EKF3's warm-up after boot and the
resets of its estimate. No filter runs: the estimate is the truth plus the sensors' noise, and
this object says what ArduCopter 4.x would report about it, and when, and how much it is offset.

Warm-up (``--ekf-warmup S``, ``--ekf-align S``), as ArduCopter 4.x SITL goes through it
(AP_NavEKF3, AP_AHRS, AP_Arming_Copter):

- ``t < align``: the filter is initialising. EKF_STATUS_REPORT flags EKF_UNINITIALIZED (0x400);
  pre-arm "AHRS: EKF3 still initialising" in every mode (also for a forced arm: ArduPilot's
  mandatory checks run the AHRS check); no GPS fix yet (GPS_RAW_INT fix_type 1), so
  GLOBAL_POSITION_INT carries lat 0, lon 0, alt 0 (GCS_MAVLINK::send_global_position_int
  sends AP_AHRS::get_location's untouched location when it fails), with the heading of the
  attitude; at ``align / 2`` "EKF3 IMU%u initialised", at ``align`` "EKF3 IMU%u tilt alignment
  complete" and "EKF3 IMU%u MAG0 initial yaw alignment complete", for each of the two lanes
  SITL runs (EK3_IMU_MASK 3).
- ``align <= t < warmup``: attitude aligned, no origin: flags 0xa7 (ATTITUDE, VELOCITY_HORIZ,
  VELOCITY_VERT, POS_VERT_ABS, CONST_POS_MODE: EKF3 fuses a constant position while it has
  no GPS aiding); GPS fix, GLOBAL_POSITION_INT the raw GPS fix (NavEKF3_core::getLLH without
  an origin), relative_alt 0; pre-arm "AHRS: waiting for home" in a mode that needs a position
  (GUIDED, LOITER, RTL: Mode::requires_GPS), none in the others.
- ``t >= warmup``: origin set ("EKF3 IMU%u origin set", "EKF3 IMU%u is using GPS"), home set
  at the vehicle (Copter::update_home_from_EKF) and announced with GPS_GLOBAL_ORIGIN then
  HOME_POSITION; flags 0x33f (the 4.7 SITL log's value throughout: ATTITUDE, both
  velocities, POS_HORIZ_REL / ABS, POS_VERT_ABS, PRED_POS_HORIZ_REL / ABS). LOCAL_POSITION_NED
  only from here (GCS_MAVLINK::send_local_position needs the origin), HOME_POSITION and
  GPS_GLOBAL_ORIGIN too (a request before is answered but sends nothing; GET_HOME_POSITION is
  FAILED).

``warmup = 0`` (sim_vehicle's old behaviour, the default for now): ready from boot, no texts.

Resets (``--ekf-reset T:DN,DE,DD[,DYAW_DEG]``): from simulated time T the reported position
(LOCAL_POSITION_NED, GLOBAL_POSITION_INT, HOME_POSITION's frame) is offset by (DN, DE, DD) m
NED more and the reported yaw (ATTITUDE, ATTITUDE_QUATERNION, headings, ATTITUDE_TARGET) by
DYAW more, for good; the truth does not move. In ArduPilot 4.x a step of position and yaw
together is what an EKF lane switch does (NavEKF3 moves the output to the other core's
estimate and records the position and yaw reset), announced by "EKF3 lane switch %u"
(AP_NavEKF3) and "EKF primary changed:%u" (ArduCopter ekf_check.cpp); the lanes alternate 1,
0, 1... ArduPilot exposes no reset counter over MAVLink (EKF_STATUS_REPORT has none, and it
sends no ODOMETRY of its own): the STATUSTEXTs are all a companion can see. Velocities stay
the truth's (GPS-aided velocity does not jump with a lane switch here).

The autopilot keeps flying the truth: ArduCopter's controllers shift their targets by the
reset (AC_PosControl::handle_ekf_xy_reset / handle_ekf_z_reset, attitude_control's
inertial_frame_reset after a yaw reset), so the vehicle does not move; here the targets are
kept in the truth's frame, and what comes in over MAVLink in the estimate's frame (position
and yaw targets, attitude quaternions) is taken back through the offset of its time
(:meth:`truth_pos_ned`, :meth:`truth_yaw_ned`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
#: EKF_STATUS_REPORT flags in each stage (NavEKF3_core::send_status_report's mapping)
FLAGS_INITIALISING = M.EKF_UNINITIALIZED
FLAGS_ALIGNED = (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT | M.EKF_POS_VERT_ABS
                 | M.EKF_CONST_POS_MODE)                                                    # 0xa7
FLAGS_READY = (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT | M.EKF_POS_HORIZ_REL
               | M.EKF_POS_HORIZ_ABS | M.EKF_POS_VERT_ABS | M.EKF_PRED_POS_HORIZ_REL
               | M.EKF_PRED_POS_HORIZ_ABS)                                                  # 0x33f
#: EKF3 cores SITL runs (EK3_IMU_MASK 3): each says its stages
LANES = 2
INITIALISING = "AHRS: EKF3 still initialising"
WAITING_FOR_HOME = "AHRS: waiting for home"


@dataclass(frozen=True)
class Reset:
    """One estimator reset: at ``t_us`` the estimate jumps by ``dpos_ned_m`` and ``dyaw_rad``."""
    t_us: int
    dpos_ned_m: tuple[float, float, float]
    dyaw_rad: float = 0.0


def parse_reset(s: str) -> Reset:
    """``T:DN,DE,DD[,DYAW_DEG]`` (s, m NED, degrees) -> Reset; ValueError with the form."""
    form = "T_S:DN,DE,DD[,DYAW_DEG] (simulated s, metres NED, degrees) e.g. 20:4,-3,0.5,30"
    t, sep, rest = s.partition(":")
    try:
        ts = float(t)
        v = [float(p) for p in rest.split(",")] if sep else []
    except ValueError:
        raise ValueError(f"--ekf-reset '{s}': expected {form}") from None
    if not sep or not 3 <= len(v) <= 4:
        raise ValueError(f"--ekf-reset '{s}': expected {form}")
    if not all(math.isfinite(x) for x in (ts, *v)) or ts < 0:
        raise ValueError(f"--ekf-reset '{s}': expected {form}, T >= 0, finite values")
    if max(abs(x) for x in v[:3]) > 1000 or (len(v) > 3 and abs(v[3]) > 180):
        raise ValueError(f"--ekf-reset '{s}': a jump is at most 1000 m per axis and 180 degrees")
    return Reset(int(round(ts * 1e6)), (v[0], v[1], v[2]), math.radians(v[3]) if len(v) > 3 else 0.0)


class Estimator:
    """Warm-up stage, origin and reset offset of the autopilot's estimate at simulated time t.

    ``warmup_s``: simulated seconds from boot to the origin (0: ready from boot);
    ``align_s``: to attitude alignment (default min(ALIGN_S, warmup_s)); ``resets``: Reset list.
    Call :meth:`update` with increasing t; it returns the texts due then (each once)."""

    def __init__(self, warmup_s: float = 0.0, align_s: float | None = None, resets=(), align_default_s=3.0):
        if not (math.isfinite(warmup_s) and warmup_s >= 0):
            raise ValueError(f"EKF warm-up {warmup_s}: must be >= 0 s")
        if align_s is None:
            align_s = min(align_default_s, warmup_s)
        if not (math.isfinite(align_s) and 0 <= align_s <= warmup_s):
            raise ValueError(f"EKF alignment {align_s:g} s: must be 0..the warm-up ({warmup_s:g} s)")
        self.warmup = warmup_s > 0
        self.align_us = int(round(align_s * 1e6))
        self.origin_us = int(round(warmup_s * 1e6))
        self.resets = sorted(resets, key=lambda r: r.t_us)
        self.n_applied = 0
        self.offset_ned = [0.0, 0.0, 0.0]     # estimate - truth, m NED
        self.dyaw = 0.0                       # estimate - truth, rad
        self._said = set()                    # stage texts already sent
        self.origin_announced = not self.warmup    # home/origin messages sent at the origin

    # --- stages ---------------------------------------------------------------------------
    def aligned(self, t_us: int) -> bool:
        return t_us >= self.align_us

    def has_origin(self, t_us: int) -> bool:
        return t_us >= self.origin_us

    def flags(self, t_us: int) -> int:
        """EKF_STATUS_REPORT.flags at t."""
        if self.has_origin(t_us):
            return FLAGS_READY
        return FLAGS_ALIGNED if self.aligned(t_us) else FLAGS_INITIALISING

    def prearm_failure(self, t_us: int, needs_position: bool) -> str | None:
        """The AHRS pre-arm check (AP_Arming_Copter::mandatory_gps_checks: AP_AHRS::pre_arm_check
        with the mode's need for a position), or None when it passes."""
        if not self.aligned(t_us):
            return INITIALISING
        if needs_position and not self.has_origin(t_us):
            return WAITING_FOR_HOME
        return None

    def update(self, t_us: int) -> list[str]:
        """Texts due by t (stage changes, resets); applies resets due by t."""
        out = []
        if self.warmup:
            stages = [(self.align_us // 2, "initialised"), (self.align_us, "tilt alignment complete"),
                      (self.align_us, "MAG0 initial yaw alignment complete"),
                      (self.origin_us, "origin set"), (self.origin_us, "is using GPS")]
            for when, what in stages:
                if t_us >= when and what not in self._said:
                    self._said.add(what)
                    out += [f"EKF3 IMU{i} {what}" for i in range(LANES)]
        while self.n_applied < len(self.resets) and self.resets[self.n_applied].t_us <= t_us:
            r = self.resets[self.n_applied]
            self.n_applied += 1
            for i in range(3):
                self.offset_ned[i] += r.dpos_ned_m[i]
            self.dyaw = math.atan2(math.sin(self.dyaw + r.dyaw_rad), math.cos(self.dyaw + r.dyaw_rad))
            lane = self.n_applied % LANES
            out += [f"EKF3 lane switch {lane}", f"EKF primary changed:{lane}"]
        return out

    def next_event_us(self, t_us: int) -> int | None:
        """The next simulated time something changes (a stage or a reset), for exact timing."""
        cands = [u for u in (self.align_us // 2, self.align_us, self.origin_us) if self.warmup and u > t_us]
        if self.n_applied < len(self.resets):
            cands.append(self.resets[self.n_applied].t_us)
        return min(cands) if cands else None

    # --- frames: truth <-> estimate ---------------------------------------------------------
    @property
    def offset(self) -> bool:
        return self.n_applied > 0

    def estimate_pos_ned(self, pos_ned):
        """A true NED position (from the origin) as the estimate reports it."""
        o = self.offset_ned
        return (pos_ned[0] + o[0], pos_ned[1] + o[1], pos_ned[2] + o[2])

    def truth_pos_ned(self, pos_ned):
        """A position in the estimate's frame (a companion's target) in the truth's."""
        o = self.offset_ned
        return (pos_ned[0] - o[0], pos_ned[1] - o[1], pos_ned[2] - o[2])

    def estimate_yaw_ned(self, yaw: float) -> float:
        y = yaw + self.dyaw
        return math.atan2(math.sin(y), math.cos(y))

    def truth_yaw_ned(self, yaw: float) -> float:
        y = yaw - self.dyaw
        return math.atan2(math.sin(y), math.cos(y))
