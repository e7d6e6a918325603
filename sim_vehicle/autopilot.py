"""ArduCopter personality: flight modes, arming, GUIDED semantics, takeoff/land/RTL sequencing,
GUID_TIMEOUT, landing detection, auto-disarm, GCS failsafe. It writes the kernel's target array
(:mod:`sim_vehicle.kernel` T_*) and never touches the plant's state.

What mirrors ArduCopter (GCS_MAVLink_Copter.cpp handle_message_set_attitude_target,
mode_guided.cpp set_angle / angle_control_run):

- SET_ATTITUDE_TARGET only in GUIDED / GUIDED_NOGPS; THROTTLE_IGNORE set -> rejected;
  ATTITUDE_IGNORE -> body rates only; the three body-rate bits must be all set or all clear;
  a quaternion with | |q|^2 - 1 | >= 1e-3 -> rejected. A rejected setpoint re-initialises
  GUIDED (ArduCopter calls ``mode_guided.init(true)``: hold position; in GUIDED_NOGPS: level,
  climb rate zero).
- thrust is a climb rate (0.5 holds, 1.0 = WPNAV_SPEED_UP, 0.0 = -WPNAV_SPEED_DN) unless
  GUID_OPTIONS bit 3 is set, then normalised thrust (with angle boost when ATC_ANGLE_BOOST=1).
- after GUID_TIMEOUT s without a setpoint: level at the current yaw target, body rates zero,
  climb rate zero, and thrust mode falls back to climb-rate mode.
- landed with no upward demand: motors at ground idle (the kernel).

Mode numbers are ArduCopter's custom_mode values.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model import state as S
from sim_vehicle import kernel as K
from sim_vehicle import wire
from sim_vehicle.ekf import Estimator
from sim_vehicle.params import GUID_OPTIONS_THRUST_AS_THRUST

STABILIZE, ALT_HOLD, GUIDED, LOITER, RTL, LAND, GUIDED_NOGPS = 0, 2, 4, 5, 6, 9, 20
MODE_NAMES = {STABILIZE: "STABILIZE", ALT_HOLD: "ALT_HOLD", GUIDED: "GUIDED", LOITER: "LOITER",
              RTL: "RTL", LAND: "LAND", GUIDED_NOGPS: "GUIDED_NOGPS"}
ARMABLE = {STABILIZE, ALT_HOLD, GUIDED, LOITER, GUIDED_NOGPS}
#: Mode::requires_GPS(): the modes that need a position estimate (ArduCopter mode_*.h)
NEEDS_POSITION = {GUIDED, LOITER, RTL}
#: modes with a manual throttle (Mode::has_manual_throttle): no altitude estimate needed to arm
MANUAL_THROTTLE = {STABILIZE}
#: AP_Arming::update: a failing pre-arm check is shown every PREARM_DISPLAY_PERIOD (30 s) while
#: disarmed, from the first 1 Hz update after 30 s of boot; and 4 s after the checks went from
#: passing to failing (report_immediately). The 1 Hz task runs at x.1 s after boot, as 4.7 SITL
#: showed it ("PreArm: Need Position Estimate" at 30.1 s), and once at boot
PREARM_DISPLAY_US = 30_000_000
PREARM_REPORT_SOON_US = 4_000_000
PREARM_TICK_US = 1_000_000
PREARM_TICK_PHASE_US = 100_000
#: param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces (libraries/GCS_MAVLink/GCS.h, ArduPilot
#: 4.x): magic_force_arm_disarm_value 21196 forces an arm or a disarm (the only value MAVLink
#: defines); magic_force_arm_value 2989 still forces an arm, kept for backwards compatibility,
#: but not a disarm (GCS_MAVLINK::handle_command_component_arm_disarm)
FORCE_CODE = 21196
FORCE_ARM_CODE = 2989
#: ArduCopter's LAND_DETECTOR_TRIGGER_SEC: the landed criteria met this long -> land_complete
LAND_DETECT_US = 1_000_000
#: land_detector.cpp update_land_detector: the 1 Hz low-passed earth-frame acceleration (gravity
#: removed, land_accel_ef_filter, LAND_DETECTOR_ACCEL_LPF_CUTOFF) at most LAND_DETECTOR_ACCEL_MAX,
#: and the vertical speed under LAND_DETECTOR_VEL_Z_MAX
LAND_ACCEL_LPF_HZ = 1.0
LAND_ACCEL_MAX = 1.0        # m/s^2
LAND_VEL_Z_MAX = 1.0        # m/s
#: crash_check.cpp: armed, not landed, in a mode it applies to (every mode here: ACRO and FLIP,
#: which it skips, are not modelled), the 1 Hz filtered acceleration under CRASH_CHECK_ACCEL_MAX
#: and the attitude error over CRASH_CHECK_ANGLE_DEVIATION_DEG for CRASH_CHECK_TRIGGER_SEC:
#: "Crash: Disarming: AngErr=..>30, Accel=..<3.0", disarm (FS_CRASH_CHECK 1, its default)
CRASH_ACCEL_MAX = 3.0          # m/s^2
CRASH_ANGLE_DEG = 30.0
CRASH_TRIGGER_US = 2_000_000
#: RC_Channel: ArduCopter gives the throttle channel a default dead zone of 30 us above RC3_MIN
#: (here 1000 us); get_control_in() is 0 up to there (AP_Arming_Copter::arm_checks "too high")
THR_DZ_US = 30
#: _AutoTakeoff::run: the takeoff is complete near the altitude (here: within 10 % of the climb)
#: and climbing at under half WPNAV_SPEED_UP
TAKEOFF_DONE_FRAC = 0.9

_TM = mavlink
RATE_BITS = (_TM.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
             | _TM.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
             | _TM.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
FAILED = mavlink.MAV_RESULT_FAILED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


class SetpointRejected(ValueError):
    """A setpoint ArduCopter would refuse; ``reason`` is one line."""


class Autopilot:
    def __init__(self, plant, params, log=print, ekf: Estimator | None = None, prearm_fail=(),
                 crash_check: bool = False):
        self.plant = plant
        self.params = params
        self.log = log
        self.ekf = ekf if ekf is not None else Estimator()
        #: pre-arm checks that never pass (--prearm-fail: a safety switch, an RC failsafe ...)
        self.prearm_fail = tuple(prearm_fail)
        self.prearm_ok = True          # ap.pre_arm_check / AP_Notify::flags.pre_arm_check
        self._prearm_last_display_us = 0
        self._prearm_report_soon = False
        self._prearm_last_passed = False  # AP_Arming::last_prearm_checks_result (false at boot)
        self._prearm_next_us = 0
        self.home_offset_ned = (0.0, 0.0, 0.0)   # the estimate's offset when home was set
        self._crash_since_us = None    # crash_check's counter, as the time it started
        self.crash_check = crash_check   # ArduCopter's FS_CRASH_CHECK
        self.mode = STABILIZE
        self.armed = False
        self.submode = "pos"          # GUIDED: pos | vel | angle | takeoff
        self.takeoff_complete = False  # ModeGuided::takeoff_complete (submode takeoff)
        self._takeoff_from_m = 0.0    # altitude (NWU z) the GUIDED takeoff started from
        self.last_setpoint_us = None  # sim time of the last accepted GUIDED setpoint
        self.angle_timed_out = False
        self.vel_timed_out = False
        self.land_since_us = None     # sim time the landed criteria were first met (land detector)
        self.land_complete = True     # ArduCopter's ap.land_complete: true while disarmed
        self._acc_lpf = np.zeros(3)   # land_accel_ef_filter: low-passed world acceleration, m/s^2
        self._acc_lpf_us = None       # sim time of its last sample
        self.idle_since_us = None
        self.rtl_stage = None
        self.rc = {}                  # RC_CHANNELS_OVERRIDE channel -> PWM
        self.last_gcs_hb_us = None
        self.failsafe = False
        self.home_nwu = np.zeros(3)
        self.status_texts: list[str] = []
        params.on_change(self._on_param)
        self._load_cfg()
        self._apply_mode_targets(0)

    # --- parameters -> controller gains ---------------------------------------------------
    def _on_param(self, name, value):
        self._load_cfg()

    def _load_cfg(self):
        P = self.params
        c = self.plant.cfg
        c[K.C_HOVER] = P["MOT_THST_HOVER"]
        c[K.C_BOOST] = P["ATC_ANGLE_BOOST"]
        c[K.C_ANG_P:K.C_ANG_P + 3] = (P["ATC_ANG_RLL_P"], P["ATC_ANG_PIT_P"], P["ATC_ANG_YAW_P"])
        c[K.C_RAT_P:K.C_RAT_P + 3] = (P["ATC_RAT_RLL_P"], P["ATC_RAT_PIT_P"], P["ATC_RAT_YAW_P"])
        c[K.C_RAT_I:K.C_RAT_I + 3] = (P["ATC_RAT_RLL_I"], P["ATC_RAT_PIT_I"], P["ATC_RAT_YAW_I"])
        c[K.C_ANGLE_MAX] = math.radians(P["ANGLE_MAX"] / 100.0)
        c[K.C_SPEED_XY] = P["WPNAV_SPEED"] / 100.0
        c[K.C_SPEED_UP] = P["WPNAV_SPEED_UP"] / 100.0
        c[K.C_SPEED_DN] = P["WPNAV_SPEED_DN"] / 100.0
        c[K.C_POSXY_P] = P["PSC_POSXY_P"]
        c[K.C_VELXY_P] = P["PSC_VELXY_P"]
        c[K.C_VELXY_I] = P["PSC_VELXY_I"]
        c[K.C_POSZ_P] = P["PSC_POSZ_P"]
        c[K.C_VELZ_P] = P["PSC_VELZ_P"]
        c[K.C_VELZ_I] = P["PSC_VELZ_I"]
        c[K.C_SPIN_ARM] = P["MOT_SPIN_ARM"]
        c[K.C_RATE_MAX_RP] = 3.0
        c[K.C_RATE_MAX_Y] = 1.5

    # --- state -----------------------------------------------------------------------------
    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, str(self.mode))

    def in_guided(self) -> bool:
        return self.mode in (GUIDED, GUIDED_NOGPS)

    def landed(self) -> bool:
        return self.plant.on_ground

    def _filter_accel(self, t_us: int) -> None:
        """land_detector.cpp update_land_and_crash_detectors: land_accel_ef_filter, a first-order
        low pass (LowPassFilterVector3f, LAND_DETECTOR_ACCEL_LPF_CUTOFF 1 Hz) of the earth-frame
        acceleration with gravity removed, here sampled at every autopilot update."""
        acc = self.plant.cst[K.S_ACC:K.S_ACC + 3]
        if self._acc_lpf_us is None:
            self._acc_lpf[:] = acc
        else:
            dt = (t_us - self._acc_lpf_us) * 1e-6
            if dt > 0:
                alpha = dt / (dt + 1.0 / (2.0 * math.pi * LAND_ACCEL_LPF_HZ))
                self._acc_lpf += alpha * (acc - self._acc_lpf)
        self._acc_lpf_us = t_us

    def motors_at_lower_limit(self) -> bool:
        """motors->limit.throttle_lower && is_throttle_mix_min: the throttle output at its floor
        (the kernel's ground idle, or the thrust clamped at zero). The throttle-mix condition
        has no separate state here: the kernel idles the motors on the ground whenever nothing
        asks to climb."""
        return self.plant.cst[K.S_OUT_THR] <= 0.0

    def _update_land_detector(self, t_us: int) -> None:
        """ArduCopter's Copter::update_land_detector (ArduCopter/land_detector.cpp):

        - disarmed: land_complete;
        - land_complete: cleared once the throttle output exceeds get_non_takeoff_throttle()
          (MOT_THST_HOVER / 2, Attitude.cpp), on the ground or not (NAV_TAKEOFF also clears it);
        - otherwise set after LAND_DETECTOR_TRIGGER_SEC (1 s) with the motors at their lower
          limit, the low-passed acceleration <= 1 m/s^2 and |vertical speed| < 1 m/s, the count
          starting again whenever one fails (no rangefinder here).

        Touching the ground is not itself a criterion: a vehicle that GUIDED setpoints hold on
        the ground with thrust above the lower limit is not landed, however long it sits."""
        self._filter_accel(t_us)
        if not self.armed:
            self.land_complete = True
            self.land_since_us = None
            return
        if self.land_complete:
            if self.plant.cst[K.S_OUT_THR] > max(0.0, self.params["MOT_THST_HOVER"] / 2.0):
                self.land_complete = False
                self.land_since_us = None
            return
        still = (self.motors_at_lower_limit()
                 and float(np.linalg.norm(self._acc_lpf)) <= LAND_ACCEL_MAX
                 and abs(float(self.plant.x[S.VZ])) < LAND_VEL_Z_MAX)
        if not still:
            self.land_since_us = None
        elif self.land_since_us is None:
            self.land_since_us = t_us
        elif t_us - self.land_since_us >= LAND_DETECT_US:
            self.land_complete = True
            self.land_since_us = None

    def text(self, s: str, severity: int | None = None) -> None:
        self.status_texts.append(s)
        if severity is None:
            self.log(s)
        else:
            self.log(s, severity)

    # --- target helpers --------------------------------------------------------------------
    def _tgt(self):
        return self.plant.tgt

    def _hold_position(self, z_too: bool = True):
        t = self._tgt()
        x = self.plant.x
        t[K.T_MODE] = K.M_POSVEL if self.armed else K.M_OFF
        t[K.T_POS:K.T_POS + 3] = x[0:3]
        t[K.T_POS_XY] = 1.0
        t[K.T_POS_Z] = 1.0 if z_too else 0.0
        t[K.T_VEL:K.T_VEL + 3] = 0.0
        t[K.T_ATT + 2] = x[S.PSI]
        t[K.T_USE_YAW_RATE] = 0.0

    def _level_climb(self, climb_m_s: float = 0.0, yaw: float | None = None):
        t = self._tgt()
        t[K.T_MODE] = K.M_ANGLE if self.armed else K.M_OFF
        t[K.T_ATT] = 0.0
        t[K.T_ATT + 1] = 0.0
        t[K.T_ATT + 2] = self.plant.cst[K.S_OUT_ATT + 2] if yaw is None else yaw
        t[K.T_ATT_VALID] = 1.0
        t[K.T_RATE:K.T_RATE + 3] = 0.0
        t[K.T_DIRECT] = 0.0
        t[K.T_CLIMB] = climb_m_s

    def _apply_mode_targets(self, t_us: int):
        """(Re)initialise the targets for the current mode, as a mode's init() does."""
        if not self.armed:
            self._tgt()[K.T_MODE] = K.M_OFF
            return
        if self.mode == GUIDED:
            self.submode = "pos"
            self._hold_position()
        elif self.mode == GUIDED_NOGPS:
            self.submode = "angle"
            self._level_climb(0.0, yaw=self.plant.x[S.PSI])
            self.last_setpoint_us = t_us
        elif self.mode == LOITER:
            self._hold_position()
        elif self.mode == LAND:
            self._hold_position(z_too=False)
            self._tgt()[K.T_VEL + 2] = -self.params["LAND_SPEED"] / 100.0
        elif self.mode == RTL:
            self.rtl_stage = "climb"
            self._hold_position()
            self._tgt()[K.T_POS + 2] = max(self.plant.x[S.Z], self.params["RTL_ALT"] / 100.0)
        elif self.mode in (STABILIZE, ALT_HOLD):
            self._manual_targets()

    def _manual_targets(self):
        """STABILIZE / ALT_HOLD from RC_CHANNELS_OVERRIDE (1500 centre; no RC: sticks
        centred, throttle low)."""
        t = self._tgt()
        amax = math.radians(self.params["ANGLE_MAX"] / 100.0)
        roll = (self.rc.get(1, 1500) - 1500) / 500.0 * amax
        pitch = (self.rc.get(2, 1500) - 1500) / 500.0 * amax
        thr = min(max((self.rc.get(3, 1000) - 1000) / 1000.0, 0.0), 1.0)
        t[K.T_MODE] = K.M_ANGLE if self.armed else K.M_OFF
        phi, theta, _ = wire.model_from_euler_ned(roll, pitch, 0.0)
        t[K.T_ATT] = phi
        t[K.T_ATT + 1] = theta
        if t[K.T_ATT_VALID] < 0.5:
            t[K.T_ATT + 2] = self.plant.x[S.PSI]
        t[K.T_ATT_VALID] = 1.0
        t[K.T_RATE:K.T_RATE + 3] = 0.0
        if self.mode == STABILIZE:
            t[K.T_DIRECT] = 1.0
            t[K.T_THRUST] = thr
        else:
            t[K.T_DIRECT] = 0.0
            t[K.T_CLIMB] = self.pilot_climb_rate()

    # --- commands --------------------------------------------------------------------------
    def set_mode(self, mode: int, t_us: int) -> int:
        if mode not in MODE_NAMES:
            return FAILED
        if mode == self.mode:
            return ACCEPTED
        if self.armed and mode in NEEDS_POSITION and not self.ekf.position_ok(t_us):
            # Copter::set_mode: a mode that requires_GPS() without position_ok() is refused,
            # only while armed (disarmed, the arming checks judge it); GCS: FAILED
            self.text(f"Mode change to {MODE_NAMES[mode]} failed: requires position", mavlink.MAV_SEVERITY_WARNING)
            return FAILED
        self.mode = mode
        self.angle_timed_out = False
        self._apply_mode_targets(t_us)
        self.text(f"Mode {self.mode_name}")
        return ACCEPTED

    def arm(self, arm: bool, force: bool, t_us: int) -> int:
        if arm:
            if self.armed:
                return ACCEPTED
            # AP_Arming::arm: forced, mandatory_checks() only; else pre_arm_checks() && arm_checks()
            whys = self.mandatory_check_failures(t_us)
            if not force:
                whys = self.prearm_failures(t_us) or [w for w in [self.arming_check_failure()] if w is not None]
            if whys:
                # AP_Arming::check_failed while running_arming_checks: "Arm: " (not "PreArm: "),
                # every failing check
                for why in whys:
                    self.text(f"Arm: {why}", mavlink.MAV_SEVERITY_CRITICAL)
                return FAILED
            self.armed = True
            self.prearm_ok = True
            self.idle_since_us = t_us
            # AP_Arming_Copter::arm: home moves to where the vehicle arms (RTL returns there)
            self.home_nwu = np.array(self.plant.x[0:3], dtype=float)
            self.home_offset_ned = tuple(self.ekf.offset_ned)
            if self.in_guided() and self.submode == "angle":
                self._tgt()[K.T_MODE] = K.M_ANGLE     # keep the streamed attitude target
            else:
                self._apply_mode_targets(t_us)
            self.text("Arming motors")
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        # AP_Arming_Copter::disarm: "do not allow disarm via mavlink if we think we are
        # flying" (!ap.land_complete), in every mode, LAND included; 21196 skips the check
        if not self.land_complete and not force:
            self.text("Disarm: not landed (use force)")
            return FAILED
        self.disarm("command")
        return ACCEPTED

    def arming_check_failure(self) -> str | None:
        """The first unforced arming check that fails (its message), or None.

        ArduPilot (AP_Arming::arm, GCS_Common.cpp handle_command_component_arm_disarm): a
        forced arm (param2 2989 / 21196, do_arming_checks false) skips pre_arm_checks() and
        arm_checks() and runs only mandatory_checks() (AP_Arming_Copter::mandatory_checks:
        mandatory_position_checks, alt_checks: AHRS ready, position / altitude estimate),
        which here is the AHRS check of :meth:`mandatory_check_failures` (the EKF warm-up,
        sim_vehicle.ekf). Pre-arm checks (:meth:`prearm_failures`: the GCS failsafe,
        --prearm-fail, the AHRS) come first; the checks below are arm_checks, run only once
        the pre-arm checks pass.

        - arm_checks, in ArduCopter's order (AP_Arming_Copter.cpp): the mode allows arming
          ("<mode> mode not armable"), the lean angle (acos(cos roll cos pitch) above
          ANGLE_MAX: "Leaning"), the throttle unless a GCS arms in GUIDED / GUIDED_NOGPS
          (allows_GCS_or_SCR_arming_with_throttle_high): a positive pilot climb rate (the
          throttle above ALT_HOLD's dead band) and, in STABILIZE (manual throttle), any
          throttle above the channel's dead zone ("Throttle too high")."""
        if self.mode not in ARMABLE:
            return f"{self.mode_name} mode not armable"
        phi, theta = self.plant.x[S.ATT][0:2]
        lean = math.acos(min(1.0, math.cos(phi) * math.cos(theta)))
        if lean > math.radians(self.params["ANGLE_MAX"] / 100.0):
            return "Leaning"
        if not self.in_guided():
            if self.pilot_climb_rate() > 0.0 or \
                    (self.mode == STABILIZE and self.rc.get(3, 1000) > 1000 + THR_DZ_US):
                return "Throttle too high"
        return None

    def needs_position(self) -> bool:
        return self.mode in NEEDS_POSITION

    def mandatory_check_failures(self, t_us: int) -> list[str]:
        """AP_Arming_Copter::mandatory_checks, which even a forced arm runs: during the EKF
        warm-up alt_checks ("Need Alt Estimate") and mandatory_gps_checks ("AHRS: waiting for
        home", "AHRS: not using configured AHRS type", "Need Position Estimate"), for the mode
        in use (sim_vehicle.ekf)."""
        return self.ekf.mandatory_failures(t_us, self.needs_position(), self.mode in MANUAL_THROTTLE)

    def prearm_failures(self, t_us: int) -> list[str]:
        """Every failing pre-arm check (AP_Arming_Copter::run_pre_arm_checks runs them all): the
        GCS failsafe (gcs_failsafe_check), the --prearm-fail checks, the EKF warm-up's (the
        altitude, the IMUs' consistency, the EKF attitude, the AHRS and position: sim_vehicle.ekf)."""
        out = ["GCS failsafe on"] if self.failsafe else []
        return out + list(self.prearm_fail) + self.ekf.prearm_failures(
            t_us, self.needs_position(), self.mode in MANUAL_THROTTLE)

    def _update_arming_checks(self, t_us: int) -> None:
        """AP_Arming::update at 1 Hz: run the pre-arm checks (the SYS_STATUS pre-arm bit), and
        while disarmed show the failing ones as "PreArm: ..." every 30 s (the first at the
        first update past 30 s of boot), or 4 s after the checks began to fail."""
        if t_us < self._prearm_next_us:
            return
        self._prearm_next_us = ((t_us - PREARM_TICK_PHASE_US) // PREARM_TICK_US + 1) * PREARM_TICK_US \
            + PREARM_TICK_PHASE_US
        if self.armed:
            self.prearm_ok = self._prearm_last_passed = True   # pre_arm_checks: true while armed
            return
        whys = self.prearm_failures(t_us)
        passed = not whys
        if not passed and self._prearm_last_passed:
            self._prearm_report_soon = True
        self.prearm_ok = self._prearm_last_passed = passed
        since = t_us - self._prearm_last_display_us
        if passed or not (since > PREARM_DISPLAY_US or (self._prearm_report_soon and since > PREARM_REPORT_SOON_US)):
            return
        self._prearm_report_soon = False
        self._prearm_last_display_us = t_us
        for why in whys:
            self.text(f"PreArm: {why}", mavlink.MAV_SEVERITY_CRITICAL)

    def attitude_error_deg(self) -> float:
        """The angle between the attitude target in use and the attitude (AC_AttitudeControl's
        thrust-vector error, get_att_error_angle_deg): between the two body z axes."""
        def z_axis(phi, theta, psi):
            cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
            cps, sps = math.cos(psi), math.sin(psi)
            return (cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth)
        a = z_axis(*self.plant.x[S.ATT])
        b = z_axis(*self.plant.cst[K.S_OUT_ATT:K.S_OUT_ATT + 3])
        c = max(-1.0, min(1.0, a[0] * b[0] + a[1] * b[1] + a[2] * b[2]))
        return math.degrees(math.acos(c))

    def _crash_check(self, t_us: int) -> None:
        """Copter::crash_check (crash_check.cpp): disarmed or landed (ap.land_complete), no
        check; the 1 Hz filtered acceleration (land_accel_ef_filter, gravity removed) at
        CRASH_ACCEL_MAX or more, or the attitude error at most CRASH_ANGLE_DEG, restarts the
        count; both for CRASH_TRIGGER_US: "Crash: Disarming: ...", disarmed. A falling vehicle
        is not judged crashed (its acceleration is about g): it is once it lies still."""
        if not self.crash_check or not self.armed or self.land_complete:
            self._crash_since_us = None
            return
        acc = float(np.linalg.norm(self._acc_lpf))
        err = self.attitude_error_deg()
        if acc >= CRASH_ACCEL_MAX or err <= CRASH_ANGLE_DEG:
            self._crash_since_us = None
            return
        if self._crash_since_us is None:
            self._crash_since_us = t_us
        elif t_us - self._crash_since_us >= CRASH_TRIGGER_US:
            self._crash_since_us = None
            self.text(f"Crash: Disarming: AngErr={err:.0f}>{CRASH_ANGLE_DEG:.0f}, "
                      f"Accel={acc:.1f}<{CRASH_ACCEL_MAX:.1f}", mavlink.MAV_SEVERITY_EMERGENCY)
            self.disarm("crash")

    def pilot_climb_rate(self) -> float:
        """get_pilot_desired_climb_rate: the climb rate ALT_HOLD makes of RC 3 (m/s; 0 in
        the dead band around mid-stick, and with no RC)."""
        thr = min(max((self.rc.get(3, 1000) - 1000) / 1000.0, 0.0), 1.0)
        c = thr - 0.5
        if abs(c) < 0.05:
            return 0.0
        up, dn = self.params["WPNAV_SPEED_UP"] / 100.0, self.params["WPNAV_SPEED_DN"] / 100.0
        return 2 * c * (up if c > 0 else dn)

    def disarm(self, why: str):
        self.armed = False
        self._tgt()[K.T_MODE] = K.M_OFF
        self.text(f"Disarming motors ({why})")

    def takeoff(self, alt_m: float, t_us: int) -> int:
        """MAV_CMD_NAV_TAKEOFF (param7 = altitude above home, m) as ArduCopter's
        takeoff.cpp Mode::do_user_takeoff answers it: FAILED unless armed, unless
        ap.land_complete ("can't takeoff again": it does not matter that the vehicle touches
        the ground, only that the land detector says landed), unless the mode has a user
        takeoff, and when the altitude is not above the current one ("can't takeoff
        downwards"). The motor-interlock condition is for helicopters / interlock switches,
        which this vehicle has not. Of the modes with a user takeoff only GUIDED is modelled
        (ArduCopter also takes off in LOITER, and in ALT_HOLD with param3 != 0)."""
        if not math.isfinite(alt_m):
            return DENIED
        if not self.armed:
            return FAILED
        if not self.land_complete:
            return FAILED                      # "can't takeoff again!"
        if self.mode != GUIDED:
            return FAILED                      # has_user_takeoff(): not modelled here
        x = self.plant.x
        if alt_m <= x[S.Z] - self.home_nwu[2]:
            return FAILED                      # "can't takeoff downwards..."
        if alt_m > 1000:
            return DENIED                      # this vehicle's bound (ArduPilot has none)
        self.submode = "takeoff"
        self.takeoff_complete = False
        self._takeoff_from_m = float(x[S.Z])
        self.land_complete = False             # _TakeOff / auto_takeoff: leaves the landed state
        self.land_since_us = None
        self._hold_position()
        # ModeGuided::do_user_takeoff_start: the altitude is above home
        self._tgt()[K.T_POS + 2] = self.home_nwu[2] + alt_m
        self.last_setpoint_us = t_us
        self.text(f"Takeoff to {alt_m:.1f} m")
        return ACCEPTED

    def set_rc_override(self, chans: dict[int, int], t_us: int):
        for ch, v in chans.items():
            if v in (0, 65535):
                self.rc.pop(ch, None)
            elif 800 <= v <= 2200:
                self.rc[ch] = v
        if self.mode in (STABILIZE, ALT_HOLD):
            self._manual_targets()

    # --- GUIDED setpoints -------------------------------------------------------------------
    def set_attitude_target(self, m, t_us: int) -> None:
        """Apply a SET_ATTITUDE_TARGET as ArduCopter does; raises SetpointRejected."""
        if not self.in_guided():
            raise SetpointRejected(f"SET_ATTITUDE_TARGET ignored in {self.mode_name}")
        mask = int(m.type_mask)
        vals = [*m.q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust]
        if not all(math.isfinite(v) for v in vals):
            raise SetpointRejected("SET_ATTITUDE_TARGET with NaN/inf field dropped")
        if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
            self._reinit_guided(t_us)
            raise SetpointRejected("SET_ATTITUDE_TARGET rejected: THROTTLE_IGNORE set (thrust must be given)")
        att_ignore = bool(mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
        if not att_ignore:
            q = np.asarray(m.q, dtype=float)
            if abs(float(q @ q) - 1.0) >= 1e-3:
                self._reinit_guided(t_us)
                raise SetpointRejected("SET_ATTITUDE_TARGET rejected: quaternion not unit length")
        rb = mask & RATE_BITS
        if rb not in (0, RATE_BITS):
            self._reinit_guided(t_us)
            raise SetpointRejected("SET_ATTITUDE_TARGET rejected: body-rate bits must be all set or all clear")
        # ATTITUDE_IGNORE with every rate bit set: ArduCopter commands zero body rates
        rates_frd = [0.0, 0.0, 0.0] if rb else [m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate]
        if max(abs(r) for r in rates_frd) > 20.0:
            raise SetpointRejected("SET_ATTITUDE_TARGET body rate beyond 20 rad/s dropped")
        use_thrust = bool(int(self.params["GUID_OPTIONS"]) & GUID_OPTIONS_THRUST_AS_THRUST)
        t = self._tgt()
        t[K.T_MODE] = K.M_ANGLE if self.armed else K.M_OFF
        if att_ignore:
            t[K.T_ATT_VALID] = 0.0
        else:
            if self.ekf.dyaw:
                # the quaternion is in the estimate's frame: its yaw less the estimate's offset
                r, p, y = wire.euler_zyx_from_matrix(wire.matrix_from_quat(m.q))
                t[K.T_ATT:K.T_ATT + 3] = wire.model_from_euler_ned(r, p, self.ekf.truth_yaw_ned(y))
            else:
                t[K.T_ATT:K.T_ATT + 3] = wire.model_from_quat_ned_frd(m.q)
            t[K.T_ATT_VALID] = 1.0
        t[K.T_RATE:K.T_RATE + 3] = wire.flu_from_frd(rates_frd)
        if use_thrust:
            t[K.T_DIRECT] = 1.0
            t[K.T_THRUST] = min(max(float(m.thrust), 0.0), 1.0)   # no reverse thrust
        else:
            th = min(max(float(m.thrust), 0.0), 1.0)
            up, dn = self.params["WPNAV_SPEED_UP"] / 100.0, self.params["WPNAV_SPEED_DN"] / 100.0
            climb = 0.0 if th == 0.5 else ((th - 0.5) * 2.0 * up if th > 0.5 else (0.5 - th) * 2.0 * -dn)
            t[K.T_DIRECT] = 0.0
            t[K.T_CLIMB] = climb
        self.submode = "angle"
        self.angle_timed_out = False
        self.last_setpoint_us = t_us

    def set_position_target_local_ned(self, m, t_us: int) -> None:
        """SET_POSITION_TARGET_LOCAL_NED in GUIDED (position, velocity, yaw, yaw rate; frames
        LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED)."""
        if self.mode != GUIDED:
            raise SetpointRejected(f"SET_POSITION_TARGET_LOCAL_NED ignored in {self.mode_name}")
        fr = int(m.coordinate_frame)
        ok_frames = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                     mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
        if fr not in ok_frames:
            self._reinit_guided(t_us)
            raise SetpointRejected(f"SET_POSITION_TARGET_LOCAL_NED frame {fr} not supported")
        mask = int(m.type_mask)
        pos_ign = (mask & 0b111) != 0
        vel_ign = (mask & 0b111000) != 0
        acc_ign = (mask & 0b111000000) == 0b111000000
        yaw_ign = bool(mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
        yr_ign = bool(mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
        fields = []
        if not pos_ign:
            fields += [m.x, m.y, m.z]
        if not vel_ign:
            fields += [m.vx, m.vy, m.vz]
        if not yaw_ign:
            fields.append(m.yaw)
        if not yr_ign:
            fields.append(m.yaw_rate)
        if not all(math.isfinite(v) for v in fields):
            raise SetpointRejected("SET_POSITION_TARGET_LOCAL_NED with NaN/inf field dropped")
        if (not pos_ign and max(abs(m.x), abs(m.y), abs(m.z)) > 1e5) or \
           (not vel_ign and max(abs(m.vx), abs(m.vy), abs(m.vz)) > 100):
            raise SetpointRejected("SET_POSITION_TARGET_LOCAL_NED out-of-range field dropped")
        if pos_ign and vel_ign:
            self._reinit_guided(t_us)
            raise SetpointRejected("SET_POSITION_TARGET_LOCAL_NED: neither position nor velocity given"
                                   + ("" if acc_ign else " (acceleration-only targets not supported)"))
        x = self.plant.x
        psi = x[S.PSI]
        body = fr in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
        offset = fr != mavlink.MAV_FRAME_LOCAL_NED

        def rot(vn, ve):  # body-frame forward/right -> north/east, by the estimate's heading
            yaw_ned = self.ekf.estimate_yaw_ned(-psi)
            c, s = math.cos(yaw_ned), math.sin(yaw_ned)
            return c * vn - s * ve, s * vn + c * ve

        t = self._tgt()
        t[K.T_MODE] = K.M_POSVEL if self.armed else K.M_OFF
        if not pos_ign:
            n, e, d = float(m.x), float(m.y), float(m.z)
            if body:
                n, e = rot(n, e)
            if not offset:                 # a position in the estimate's frame -> the truth's
                n, e, d = self.ekf.truth_pos_ned((n, e, d))
            p = np.array(wire.nwu_from_ned((n, e, d)))
            if offset:
                p = p + x[0:3]
            t[K.T_POS:K.T_POS + 3] = p
            t[K.T_POS_XY] = 1.0
            t[K.T_POS_Z] = 1.0
        else:
            t[K.T_POS_XY] = 0.0
            t[K.T_POS_Z] = 0.0
        if not vel_ign:
            vn, ve, vd = float(m.vx), float(m.vy), float(m.vz)
            if body:
                vn, ve = rot(vn, ve)
            t[K.T_VEL:K.T_VEL + 3] = wire.nwu_from_ned((vn, ve, vd))
        else:
            t[K.T_VEL:K.T_VEL + 3] = 0.0
        if not yaw_ign:
            yaw_ned = float(m.yaw) - psi if body else self.ekf.truth_yaw_ned(float(m.yaw))
            t[K.T_ATT + 2] = wire.model_from_euler_ned(0.0, 0.0, yaw_ned)[2]
        elif self.submode not in ("pos", "vel", "takeoff"):
            t[K.T_ATT + 2] = psi
        if not yr_ign:
            t[K.T_YAW_RATE] = -float(m.yaw_rate)      # NED yaw rate -> model psi rate
            t[K.T_USE_YAW_RATE] = 1.0
        else:
            t[K.T_USE_YAW_RATE] = 0.0
        self.submode = "vel" if pos_ign else "pos"
        self.vel_timed_out = False
        self.last_setpoint_us = t_us

    def _reinit_guided(self, t_us: int):
        """ArduCopter's ``mode_guided.init(true)`` after an invalid setpoint."""
        if self.mode == GUIDED:
            self.submode = "pos"
            self._hold_position()
        elif self.mode == GUIDED_NOGPS:
            self._level_climb(0.0)

    # --- periodic update -------------------------------------------------------------------
    def next_deadline_us(self, t_us: int) -> int | None:
        """The next sim time at which :meth:`update` must run for exact timeouts."""
        if self.in_guided() and self.submode in ("angle", "vel") and self.last_setpoint_us is not None \
                and not (self.angle_timed_out if self.submode == "angle" else self.vel_timed_out):
            d = self.last_setpoint_us + int(self.params["GUID_TIMEOUT"] * 1e6) + 1
            return max(d, t_us + 1)
        return None

    def update(self, t_us: int) -> None:
        """Slow tasks (called at every event, at least 10 Hz): GUIDED timeouts, takeoff done,
        landing detection, auto-disarm, RTL stages, GCS failsafe."""
        self._update_land_detector(t_us)
        self._update_arming_checks(t_us)
        self._crash_check(t_us)
        if self.in_guided() and self.last_setpoint_us is not None:
            late = t_us - self.last_setpoint_us > self.params["GUID_TIMEOUT"] * 1e6
            if late and self.submode == "angle" and not self.angle_timed_out:
                # mode_guided.cpp angle_control_run: level at the yaw target, rates zero,
                # climb rate zero, thrust mode falls back to climb-rate mode
                self.angle_timed_out = True
                self._level_climb(0.0)
                self.text("GUIDED: setpoint timeout, levelling")
            elif late and self.submode == "vel" and not self.vel_timed_out:
                self.vel_timed_out = True
                self._tgt()[K.T_VEL:K.T_VEL + 3] = 0.0
                self._tgt()[K.T_USE_YAW_RATE] = 0.0
        if self.mode in (STABILIZE, ALT_HOLD):
            self._manual_targets()
        if self.mode == GUIDED and self.submode == "takeoff" and not self.takeoff_complete:
            self._takeoff_check()
        if self.armed and self.mode == RTL:
            self._rtl_update()
        if self.armed and (self.mode == LAND or (self.mode == RTL and self.rtl_stage == "land")):
            # mode_land.cpp: disarm once the land detector says landed (1 s after touch-down)
            if self.land_complete:
                self.disarm("landed")
        self._auto_disarm_check(t_us)
        # GCS failsafe
        fs = int(self.params["FS_GCS_ENABLE"])
        if fs and self.armed and self.last_gcs_hb_us is not None and not self.failsafe and \
                t_us - self.last_gcs_hb_us > self.params["FS_GCS_TIMEOUT"] * 1e6 and not self.landed():
            self.failsafe = True
            self.text("GCS failsafe")
            self.set_mode(RTL if fs == 1 else LAND, t_us)
        if self.failsafe and self.last_gcs_hb_us is not None and \
                t_us - self.last_gcs_hb_us < self.params["FS_GCS_TIMEOUT"] * 1e6:
            self.failsafe = False

    def _takeoff_check(self) -> None:
        """mode_guided.cpp takeoff_run: takeoff_complete once _AutoTakeoff::run says complete
        (near the altitude and climbing slowly). ArduCopter judges its ramped position target;
        this vehicle steps the target, so the vehicle's own altitude and climb rate are used."""
        x = self.plant.x
        target = self._tgt()[K.T_POS + 2]
        climb = target - self._takeoff_from_m
        if x[S.Z] - self._takeoff_from_m >= TAKEOFF_DONE_FRAC * climb and \
                abs(float(x[S.VZ])) < 0.5 * self.params["WPNAV_SPEED_UP"] / 100.0:
            self.takeoff_complete = True

    def pilot_throttle_zero(self) -> bool:
        """ap.throttle_zero: the pilot's throttle (RC channel 3, 1000-2000 us as in
        :meth:`_manual_targets`; no RC: low) at zero."""
        return self.rc.get(3, 1000) <= 1000

    def _auto_disarm_check(self, t_us: int) -> None:
        """ArduCopter/motors.cpp Copter::auto_disarm_check: disarm after DISARM_DELAY s with
        ap.land_complete and the pilot's throttle at zero (ap.throttle_zero; THR_BEHAVE's
        sprung-stick option does not exist here); the timer restarts whenever either fails,
        and while disarmed or with DISARM_DELAY 0. It needs land_complete, not the vehicle
        merely sitting on the ground: 1 s after a touch-down the land detector trips, and the
        delay counts from then."""
        delay_us = int(min(max(self.params["DISARM_DELAY"], 0), 127)) * 1_000_000
        if not self.armed or delay_us == 0:
            self.idle_since_us = t_us
            return
        if not (self.land_complete and self.pilot_throttle_zero()):
            self.idle_since_us = t_us
        if self.idle_since_us is None:
            self.idle_since_us = t_us
        if t_us - self.idle_since_us >= delay_us:
            self.disarm("auto-disarm")
            self.idle_since_us = t_us

    def _rtl_update(self):
        t = self._tgt()
        x = self.plant.x
        if self.rtl_stage == "climb" and x[S.Z] >= t[K.T_POS + 2] - 0.2:
            self.rtl_stage = "return"
            t[K.T_POS:K.T_POS + 2] = self.home_nwu[0:2]
        elif self.rtl_stage == "return" and np.hypot(*(x[0:2] - self.home_nwu[0:2])) < 0.5:
            self.rtl_stage = "land"
            t[K.T_POS_Z] = 0.0
            t[K.T_VEL + 2] = -self.params["LAND_SPEED"] / 100.0

    # --- reporting -------------------------------------------------------------------------
    def base_mode(self) -> int:
        b = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED \
            | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.mode in (GUIDED, LOITER, RTL):
            b |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            b |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return b

    def is_landing(self) -> bool:
        """Mode::is_landing: ModeLand always, ModeRTL in its LAND stage."""
        return self.mode == LAND or (self.mode == RTL and self.rtl_stage == "land")

    def is_taking_off(self) -> bool:
        """ModeGuided::is_taking_off: submode TakeOff and not takeoff_complete."""
        return self.mode == GUIDED and self.submode == "takeoff" and not self.takeoff_complete

    def system_status(self) -> int:
        """HEARTBEAT system_status, GCS_MAVLINK_Copter::vehicle_system_status: CRITICAL while a
        failsafe is on (any_failsafe_triggered; here the GCS failsafe), STANDBY while
        ap.land_complete (disarmed, or armed and landed), ACTIVE otherwise (initialised
        from the start, so never BOOT)."""
        if self.failsafe:
            return mavlink.MAV_STATE_CRITICAL
        if self.land_complete:
            return mavlink.MAV_STATE_STANDBY
        return mavlink.MAV_STATE_ACTIVE

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE landed_state, GCS_MAVLINK_Copter::landed_state: ON_GROUND while
        ap.land_complete, else LANDING if the mode is landing, TAKEOFF if it is taking off,
        IN_AIR otherwise."""
        if self.land_complete:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.is_landing():
            return mavlink.MAV_LANDED_STATE_LANDING
        if self.is_taking_off():
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        return mavlink.MAV_LANDED_STATE_IN_AIR
