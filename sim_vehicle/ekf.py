"""The autopilot's estimator as the wire sees it (issue 12): EKF3's warm-up after boot and the
resets of its estimate. No filter runs: the estimate is the truth plus the sensors' noise, and
this object says what ArduCopter 4.x would report about it, and when, and how much it is offset.

Warm-up (``--ekf-warmup S``, ``--ekf-align S``): :data:`TIMELINE`, the stages measured on a real
ArduCopter 4.7.0-dev SITL (quad, copter.parm, --speedup 1), in seconds since boot. ``S`` scales
it: a stage at ``t`` of the table comes at ``t * S / 42`` (so ``S = 42``, the default, is the
measured timeline; the EKF is ready at 41.8 s of it). ``--ekf-align A`` moves the tilt alignment
(5.6 s of the table) to ``A``: the stages before it scale by ``A / 5.6``, those after it are
spread over ``A .. S`` (:func:`scaled_s`). ``S = 0``: ready from boot, no texts.

What each stage changes (ArduPilot's sources; the checks are AP_Arming_Copter's, in its order:
alt_checks, then AP_Arming::pre_arm_checks's ins_checks with Copter's EKF attitude check, then
mandatory_gps_checks with AP_AHRS::pre_arm_check and Copter::position_ok):

- boot: no EKF_STATUS_REPORT (NavEKF3 has no core yet: send_status_report sends nothing);
  GPS_RAW_INT fix_type 0 (no GPS detected), GLOBAL_POSITION_INT lat 0, lon 0, alt 0
  (GCS_MAVLINK::send_global_position_int sends AP_AHRS::get_location's untouched location when
  it fails). Failing: "Need Alt Estimate" (modes without a manual throttle: Copter::ekf_alt_ok),
  "Accels inconsistent" (hiding "Gyros inconsistent": AP_Arming::ins_checks stops at the first),
  "EKF attitude is bad", and the AHRS check: "AHRS: waiting for home" in a mode that needs a
  position (GUIDED, LOITER, RTL: Mode::requires_GPS), else "AHRS: not using configured AHRS
  type" (AP_AHRS runs DCM until EKF3 has attitude and vertical estimates).
- 3.6 s: flags 0x400 (EKF_UNINITIALIZED); 4.0 s "EKF3 IMU0 initialised" (and IMU1: SITL runs
  two lanes, EK3_IMU_MASK 3).
- 5.6 s "EKF3 IMU0/1 tilt alignment complete", flags 0x0 for a moment; 6.0 s flags 0xa7
  (ATTITUDE, VELOCITY_HORIZ / VERT, POS_VERT_ABS, CONST_POS_MODE: EKF3 fuses a constant
  position while it has no GPS aiding): the altitude, the EKF attitude and the AHRS type pass;
  SYS_STATUS's AHRS bit healthy.
- 9.6 s "GPS 1: detected u-blox"; 10.0 s a 3D fix: GLOBAL_POSITION_INT the raw GPS fix
  (NavEKF3_core::getLLH without an origin), relative_alt 0. 12.0 s the accelerometers agree
  (then "Gyros inconsistent" shows).
- 19.6 s "EKF3 IMU0/1 origin set", "Field Elevation Set: 584m" (the home altitude): the origin,
  and home set at the vehicle (Copter::update_home_from_EKF), announced with GPS_GLOBAL_ORIGIN
  then HOME_POSITION, both sent from now (MAV_CMD_GET_HOME_POSITION accepted); in a position
  mode "AHRS: waiting for home" becomes "Need Position Estimate" (Copter::position_ok: EKF3
  still in constant position mode); GLOBAL_POSITION_INT the estimate, relative to home.
- 23.0 s the gyros agree: a mode without a position (STABILIZE) passes every check.
- 41.6 s "EKF3 IMU0/1 is using GPS"; 41.8 s flags 0x33f (ATTITUDE, both velocities,
  POS_HORIZ_REL / ABS, POS_VERT_ABS, PRED_POS_HORIZ_REL / ABS), position_ok: GUIDED passes,
  LOCAL_POSITION_NED sent from now (with GPS aiding, not with the origin: the real sent none
  between 19.6 and 41.8 s), and an armed vehicle may switch to a position mode.

The SYS_STATUS pre-arm bit is therefore the mode's: in STABILIZE set from 23 s, in GUIDED only
at 41.8 s (the real: ~23.5 s and ~42 s). One run varies from the next (the IMUs' consistency
especially: a GUIDED run had consistent gyros by 21 s); the table keeps one run's times. The
real never said "AHRS: EKF3 still initialising".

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
FLAGS_INITIALISING = M.EKF_UNINITIALIZED                                                    # 0x400
FLAGS_TILT_ALIGNED = 0                      # one report, between the tilt alignment and 0xa7
FLAGS_ALIGNED = (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT | M.EKF_POS_VERT_ABS
                 | M.EKF_CONST_POS_MODE)                                                    # 0xa7
FLAGS_READY = (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT | M.EKF_POS_HORIZ_REL
               | M.EKF_POS_HORIZ_ABS | M.EKF_POS_VERT_ABS | M.EKF_PRED_POS_HORIZ_REL
               | M.EKF_PRED_POS_HORIZ_ABS)                                                  # 0x33f
#: EKF3 cores SITL runs (EK3_IMU_MASK 3): each says its stages
LANES = 2

#: ArduCopter 4.7.0-dev SITL's warm-up (quad, copter.parm, --speedup 1), measured: (seconds
#: since boot, stage, its STATUSTEXTs). ``{lane}``: one text per EKF3 lane; ``{elev}``: the
#: home altitude, m. What each stage changes: the module's docstring.
TIMELINE = (
    (3.6, "started", ()),                                  # EKF_STATUS_REPORT 0x400
    (4.0, "initialised", ("EKF3 IMU{lane} initialised",)),
    (5.6, "tilt aligned", ("EKF3 IMU{lane} tilt alignment complete",)),   # flags 0x0
    (6.0, "attitude", ()),                                 # 0xa7; alt, attitude, AHRS type ok
    (9.6, "gps detected", ("GPS 1: detected u-blox",)),
    (10.0, "gps fix", ()),                                 # GLOBAL_POSITION_INT's lat, lon
    (12.0, "accels consistent", ()),
    (19.6, "origin", ("EKF3 IMU{lane} origin set", "Field Elevation Set: {elev:.0f}m")),  # home
    (23.0, "gyros consistent", ()),                        # STABILIZE passes every check
    (41.6, "using gps", ("EKF3 IMU{lane} is using GPS",)),
    (41.8, "position", ()),                                # 0x33f, LOCAL_POSITION_NED, GUIDED
)
STAGES = tuple(name for _, name, _ in TIMELINE)
#: the table's whole warm-up (``--ekf-warmup S`` scales it by S / REF_WARMUP_S) and alignment
REF_WARMUP_S = 42.0
REF_ALIGN_S = 5.6

#: the pre-arm failures (AP_Arming_Copter's texts, without "PreArm: " / "Arm: ")
NEED_ALT = "Need Alt Estimate"
ACCELS = "Accels inconsistent"
GYROS = "Gyros inconsistent"
ATTITUDE_BAD = "EKF attitude is bad"
WAITING_FOR_HOME = "AHRS: waiting for home"
NOT_CONFIGURED_AHRS = "AHRS: not using configured AHRS type"
NEED_POSITION = "Need Position Estimate"


def scaled_s(t_ref: float, warmup_s: float, align_s: float) -> float:
    """A time of :data:`TIMELINE` for a warm-up of ``warmup_s`` with the tilt alignment at
    ``align_s``: 0..REF_ALIGN_S onto 0..align_s, REF_ALIGN_S..REF_WARMUP_S onto align_s..warmup_s
    (with align_s = warmup_s * REF_ALIGN_S / REF_WARMUP_S, the default: t * warmup_s / 42)."""
    if t_ref <= REF_ALIGN_S:
        return t_ref * align_s / REF_ALIGN_S
    return align_s + (t_ref - REF_ALIGN_S) * (warmup_s - align_s) / (REF_WARMUP_S - REF_ALIGN_S)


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

    ``warmup_s``: the warm-up, simulated s (:data:`TIMELINE` scaled by warmup_s / 42; 0: ready
    from boot); ``align_s``: the tilt alignment (default: the table's 5.6 s scaled alike);
    ``resets``: Reset list; ``elevation_m``: home's altitude, for "Field Elevation Set".
    Call :meth:`update` with increasing t; it returns the texts due then (each once)."""

    def __init__(self, warmup_s: float = 0.0, align_s: float | None = None, resets=(),
                 elevation_m: float = 584.0):
        if not (math.isfinite(warmup_s) and warmup_s >= 0):
            raise ValueError(f"EKF warm-up {warmup_s}: must be >= 0 s")
        if align_s is None:
            align_s = warmup_s * REF_ALIGN_S / REF_WARMUP_S
        if not (math.isfinite(align_s) and 0 <= align_s <= warmup_s):
            raise ValueError(f"EKF alignment {align_s:g} s: must be 0..the warm-up ({warmup_s:g} s)")
        self.warmup = warmup_s > 0
        self.elevation_m = elevation_m
        #: simulated us at which each stage of TIMELINE begins
        self.stage_us = {name: int(round(scaled_s(t, warmup_s, align_s) * 1e6)) if self.warmup else 0
                         for t, name, _ in TIMELINE}
        self.align_us = self.stage_us["tilt aligned"]
        self.origin_us = self.stage_us["origin"]
        self.resets = sorted(resets, key=lambda r: r.t_us)
        self.n_applied = 0
        self.offset_ned = [0.0, 0.0, 0.0]     # estimate - truth, m NED
        self.dyaw = 0.0                       # estimate - truth, rad
        self._said = set()                    # stages whose texts were sent
        self.origin_announced = not self.warmup    # home/origin messages sent at the origin

    # --- stages ---------------------------------------------------------------------------
    def reached(self, stage: str, t_us: int) -> bool:
        return t_us >= self.stage_us[stage]

    def started(self, t_us: int) -> bool:
        """EKF3 has its cores: EKF_STATUS_REPORT is sent."""
        return self.reached("started", t_us)

    def aligned(self, t_us: int) -> bool:
        """Attitude and vertical estimates (flags 0xa7): EKF3 is the AHRS in use."""
        return self.reached("attitude", t_us)

    def gps_fix(self, t_us: int) -> bool:
        return self.reached("gps fix", t_us)

    def has_origin(self, t_us: int) -> bool:
        """The EKF origin, and home (HOME_POSITION, GPS_GLOBAL_ORIGIN)."""
        return self.reached("origin", t_us)

    def position_ok(self, t_us: int) -> bool:
        """A horizontal position (flags 0x33f, Copter::position_ok, LOCAL_POSITION_NED)."""
        return self.reached("position", t_us)

    def flags(self, t_us: int) -> int | None:
        """EKF_STATUS_REPORT.flags at t; None before EKF3 has started (no report)."""
        if self.position_ok(t_us):
            return FLAGS_READY
        if self.aligned(t_us):
            return FLAGS_ALIGNED
        if self.reached("tilt aligned", t_us):
            return FLAGS_TILT_ALIGNED
        return FLAGS_INITIALISING if self.started(t_us) else None

    def prearm_failures(self, t_us: int, needs_position: bool, manual_throttle: bool) -> list[str]:
        """The warm-up's failing pre-arm checks for a mode, in AP_Arming_Copter's order: alt_checks,
        ins_checks (the first inconsistent sensor), its EKF attitude check, mandatory_gps_checks."""
        ins = ACCELS if not self.reached("accels consistent", t_us) else \
            GYROS if not self.reached("gyros consistent", t_us) else None
        att = None if self.aligned(t_us) else ATTITUDE_BAD
        whys = (self._alt_failure(t_us, manual_throttle), ins, att, self._ahrs_failure(t_us, needs_position))
        return [w for w in whys if w is not None]

    def mandatory_failures(self, t_us: int, needs_position: bool, manual_throttle: bool) -> list[str]:
        """AP_Arming_Copter::mandatory_checks, which even a forced arm runs: alt_checks and
        mandatory_gps_checks."""
        whys = (self._alt_failure(t_us, manual_throttle), self._ahrs_failure(t_us, needs_position))
        return [w for w in whys if w is not None]

    def _alt_failure(self, t_us: int, manual_throttle: bool) -> str | None:
        """alt_checks: a mode without a manual throttle needs the altitude (Copter::ekf_alt_ok)."""
        return None if manual_throttle or self.aligned(t_us) else NEED_ALT

    def _ahrs_failure(self, t_us: int, needs_position: bool) -> str | None:
        """mandatory_gps_checks: AP_AHRS::pre_arm_check (home in a position mode, EKF3 the AHRS
        in use), then Copter::position_ok in a position mode."""
        if needs_position and not self.has_origin(t_us):
            return WAITING_FOR_HOME
        if not self.aligned(t_us):
            return NOT_CONFIGURED_AHRS
        if needs_position and not self.position_ok(t_us):
            return NEED_POSITION
        return None

    def update(self, t_us: int) -> list[str]:
        """Texts due by t (stage changes, resets); applies resets due by t."""
        out = []
        if self.warmup:
            for _, stage, texts in TIMELINE:
                if self.reached(stage, t_us) and stage not in self._said:
                    self._said.add(stage)
                    for text in texts:
                        lanes = range(LANES) if "{lane}" in text else (0,)
                        out += [text.format(lane=i, elev=self.elevation_m) for i in lanes]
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
        cands = [u for u in self.stage_us.values() if self.warmup and u > t_us]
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
