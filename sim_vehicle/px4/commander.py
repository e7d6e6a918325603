"""PX4's commander and navigator as a companion meets them (src/modules/commander: Commander.cpp,
UserModeIntention.cpp, HealthAndArmingChecks, failsafe/failsafe.cpp; src/modules/navigator
takeoff / land; src/modules/land_detector), over the shared plant and kernel.

- Modes: the *user intention* (what was last asked) and the *nav state* (what flies, HEARTBEAT
  custom_mode). Disarmed, every mode change is accepted ("Always allow mode change while
  disarmed"); the nav state follows the intention once that mode can run (OFFBOARD: only with the
  offboard signal: a setpoint younger than COM_OF_LOSS_T), so a DO_SET_MODE OFFBOARD without a
  stream is ACCEPTED and nothing changes. Armed, a mode that cannot run is refused
  (TEMPORARILY_REJECTED, "Switching to <mode> is currently not available"; a DO_SET_MODE
  command has the MAVLink receiver's ACCEPTED before that, sim_vehicle.px4.vehicle).
- Arming (COMPONENT_ARM_DISARM param1 1): refused until EKF2 has a position, in a mode that
  prevents arming (Takeoff is armable: it then takes off; Land, Return are not) and while the
  intended mode cannot run (OFFBOARD without a stream): "Arming denied: Resolve system health
  failures first", TEMPORARILY_REJECTED. param2 21196 forces it. Home is set where it arms.
  Disarmed, the nav state is the intention whatever it needs (the failsafe state machine selects
  nothing while disarmed): a DO_SET_MODE OFFBOARD without a stream shows OFFBOARD in the
  HEARTBEAT (base_mode 0x01 before any setpoint), and arming then fails as above.
  Disarm only when landed (or forced); "Disarmed by landing" COM_DISARM_LAND s after the land
  detector, "Disarmed by auto preflight disarming" COM_DISARM_PRFLT s after an arm without
  takeoff.
- After disarming, the intention (and the nav state) goes back to the last mode asked that does
  not prevent arming and is not Takeoff (UserModeIntention::onDisarm, _nav_state_after_disarming):
  after an OFFBOARD flight landed in AUTO.LAND that is OFFBOARD (measured on PX4 main SITL:
  HEARTBEAT OFFBOARD, base_mode 0x11, disarmed), after a Hold it is Hold.
- MAV_CMD_NAV_TAKEOFF: param7 is an altitude AMSL (NaN: MIS_TAKEOFF_ALT above home, "Using
  default takeoff altitude"); AUTO.TAKEOFF waits COM_SPOOLUP_TIME after arming, climbs at
  MPC_TKO_SPEED and is done once within NAV_MC_ALT_RAD (0.8 m) of the takeoff altitude
  (navigator's MissionBlock::is_mission_item_reached: no speed condition), then AUTO.LOITER
  (Hold) at the takeoff altitude, climbing on to it (a real PX4 SITL: Hold at 1.74 m of 2.5).
- AUTO.LAND / MAV_CMD_NAV_LAND: descend at MPC_LAND_SPEED; the land detector ("Landing
  detected": 1 s on the ground, no vertical speed) then COM_DISARM_LAND. AUTO.RTL: climb to
  RTL_RETURN_ALT, return, land.
- Offboard loss (armed, in OFFBOARD, no setpoint for COM_OF_LOSS_T): the COM_OBL_RC_ACT fallback
  (0 Position, 1 Altitude, 2 Manual (flown as Altitude: no RC here), 3 Return, 4 Land, 5 Hold,
  6 Terminate, 7 Disarm). The fallback comes :data:`OFFBOARD_FALLBACK_LATENCY_S` after
  COM_OF_LOSS_T (PX4 SITL's own log: 1.06-1.10 s after the last setpoint). PX4 main since
  2026-01 (not 1.16) replaces a Position/Altitude/Stabilized fallback by NAV_RCL_ACT (Return)
  when there is no RC, as in SITL without a joystick; not modelled here. The user's intention
  stays OFFBOARD (failsafe.cpp checkModeFallback leaves it), so a stream that resumes re-enters
  OFFBOARD; any mode change by the user ends that.
- Position / Hold with nobody at the sticks (no RC): hold position and altitude. (PX4 SITL
  without RC does not: its Position flight task cannot run without sticks and it descends to the
  ground, as main's Return lands; docs/px4_sitl_check.md. Not modelled.)

Everything in simulated integer microseconds; no I/O (texts go to ``log``).
"""

from __future__ import annotations

import math

import numpy as np

from pymavlink.dialects.v20 import common as mavlink

from mavobs.model import state as S
from sim_vehicle import kernel as K
from sim_vehicle.px4 import modes as MD
from sim_vehicle.px4 import offboard as OB

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMP_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
FORCE_CODE = 21196

#: seconds between offboard signal lost (COM_OF_LOSS_T) and the fallback nav state: PX4 SITL
#: (SIH quad) vehicle_status in its own ULog, last offboard_control_mode -> fallback 1.064 s and
#: 1.096 s with COM_OF_LOSS_T 1 s (the commander's and failsafe's cycles; docs/px4_sitl_check.md).
#: An earlier 1.45 s was read off the 1 Hz HEARTBEAT
OFFBOARD_FALLBACK_LATENCY_S = 0.08
#: land detector: on the ground with |vz| below this for LAND_TRIGGER_US -> landed
LAND_VZ_MAX = 0.3
LAND_TRIGGER_US = 1_000_000
#: takeoff detected once this far above the ground it left (m) or climbing faster (m/s)
TAKEOFF_DETECT_M = 0.3
#: RTL: near home horizontally (m) before the descent
RTL_HOME_RADIUS_M = 1.0

OBL_FALLBACK = {0: MD.POSCTL, 1: MD.ALTCTL, 2: MD.ALTCTL, 3: MD.RTL, 4: MD.LAND, 5: MD.LOITER}


class Commander:
    def __init__(self, plant, params, gains, startup, log, say=None):
        self.plant = plant
        self.params = params          # PX4's table (sim_vehicle.px4.params)
        self.gains = gains            # kernel gains: the ArduCopter personality's inner loops
        self.startup = startup
        self.log = log                # log(text, severity): a STATUSTEXT
        self.say = say                # say(text): the emulator's own output only
        self.armed = False
        self.nav = MD.LOITER          # PX4 boots in Hold (measured: custom_mode 0x03040000)
        self.intention = MD.LOITER
        self.after_disarm = MD.LOITER  # UserModeIntention's _nav_state_after_disarming
        self.landed = True
        self.home_nwu = plant.x[0:3].copy()
        self.origin_nwu = plant.x[0:3].copy()     # the local frame's origin: where it booted
        self.home_set = False
        self.home_set_us = 0
        self.origin_amsl_m = 0.0
        self.armed_us = None
        self.took_off = False
        self.land_since_us = None
        self.landed_since_us = None
        self.ground_z = float(plant.x[S.Z])
        self.last_sp_us = None         # last valid offboard setpoint (any mode)
        self.sp: OB.Setpoint | None = None
        self.rtl_stage = None
        self.takeoff_alt_nwu = None
        params.on_change(lambda n, v: self._load_cfg())
        self._load_cfg()
        self._targets()

    # --- configuration -------------------------------------------------------------------
    def _load_cfg(self) -> None:
        G, P, c = self.gains, self.params, self.plant.cfg
        c[K.C_HOVER] = P["MPC_THR_HOVER"]
        c[K.C_BOOST] = 0.0
        c[K.C_ANG_P:K.C_ANG_P + 3] = (G["ATC_ANG_RLL_P"], G["ATC_ANG_PIT_P"], G["ATC_ANG_YAW_P"])
        c[K.C_RAT_P:K.C_RAT_P + 3] = (G["ATC_RAT_RLL_P"], G["ATC_RAT_PIT_P"], G["ATC_RAT_YAW_P"])
        c[K.C_RAT_I:K.C_RAT_I + 3] = (G["ATC_RAT_RLL_I"], G["ATC_RAT_PIT_I"], G["ATC_RAT_YAW_I"])
        c[K.C_ANGLE_MAX] = math.radians(P["MPC_TILTMAX_AIR"])
        c[K.C_SPEED_XY] = P["MPC_XY_VEL_MAX"] if self.nav == MD.OFFBOARD else P["MPC_XY_CRUISE"]
        c[K.C_SPEED_UP] = P["MPC_TKO_SPEED"] if self.nav == MD.TAKEOFF else P["MPC_Z_VEL_MAX_UP"]
        c[K.C_SPEED_DN] = P["MPC_Z_VEL_MAX_DN"]
        for k, n in ((K.C_POSXY_P, "PSC_POSXY_P"), (K.C_VELXY_P, "PSC_VELXY_P"), (K.C_VELXY_I, "PSC_VELXY_I"),
                     (K.C_POSZ_P, "PSC_POSZ_P"), (K.C_VELZ_P, "PSC_VELZ_P"), (K.C_VELZ_I, "PSC_VELZ_I"),
                     (K.C_SPIN_ARM, "MOT_SPIN_ARM")):
            c[k] = G[n]
        c[K.C_RATE_MAX_RP] = 3.0
        c[K.C_RATE_MAX_Y] = 1.5

    def text(self, s: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.log(s, severity)

    def log_detail(self, s: str) -> None:
        """What PX4 says in an EVENT (not modelled on the wire): the emulator's output only."""
        if self.say is not None:
            self.say(s)

    # --- state ---------------------------------------------------------------------------
    def signal_ok(self, t_us: int) -> bool:
        """OffboardChecks: a setpoint younger than COM_OF_LOSS_T (position/velocity ones also
        need a local position)."""
        if self.last_sp_us is None or self.sp is None:
            return False
        if t_us >= self.last_sp_us + int(self.params["COM_OF_LOSS_T"] * 1e6):
            return False
        return self.sp.kind in ("attitude", "rates") or self.startup.position_ok(t_us)

    def can_run(self, mode, t_us: int) -> bool:
        if mode == MD.OFFBOARD:
            return self.signal_ok(t_us)
        if mode in (MD.POSCTL, MD.LOITER, MD.TAKEOFF, MD.RTL):
            return self.startup.position_ok(t_us)
        return mode in MD.MODELLED

    def arm_failure(self, t_us: int) -> str | None:
        if not self.startup.position_ok(t_us):
            return "No valid global position estimate" if self.startup.gps_fix(t_us) else "GPS fix too low"
        if self.intention not in MD.ARMABLE and self.intention != MD.TAKEOFF:
            return "Mode not suitable for arming"
        if not self.can_run(self.intention, t_us):
            return "No offboard signal" if self.intention == MD.OFFBOARD else "Mode requirements not met"
        return None

    # --- commands ------------------------------------------------------------------------
    def set_mode(self, mode, t_us: int, say_reject: bool = True) -> int:
        """DO_SET_MODE / SET_MODE: a modelled (main, sub) mode. ``say_reject``: Commander prints
        the refusal only for a command from component 190 (MAV_COMP_ID_MISSIONPLANNER: ground
        stations, MAVSDK)."""
        if mode not in MD.MODELLED:
            self.text(f"sim-vehicle: {MD.name(mode)} is not modelled", mavlink.MAV_SEVERITY_WARNING)
            return DENIED
        if mode == MD.TAKEOFF and self.armed:
            return self.takeoff(float("nan"), t_us)
        if self.armed and not self.can_run(mode, t_us):
            if say_reject:
                self.text(f"Switching to {MD.name(mode)} is currently not available\t", mavlink.MAV_SEVERITY_CRITICAL)
            return TEMP_REJECTED
        self._intend(mode)
        self._select(t_us)
        return ACCEPTED

    def _intend(self, mode) -> None:
        """UserModeIntention::change: the intention, and the mode to go back to after disarming
        when this one does not prevent arming and is not Takeoff."""
        self.intention = mode
        if mode in MD.ARMABLE:
            self.after_disarm = mode

    def arm(self, arm: bool, force: bool, t_us: int) -> int:
        if arm:
            if self.armed:
                return ACCEPTED
            why = None if force else self.arm_failure(t_us)
            if why is not None:
                self.text(f"Preflight Fail: {why}\t", mavlink.MAV_SEVERITY_CRITICAL)
                self.text("Arming denied: Resolve system health failures first\t", mavlink.MAV_SEVERITY_CRITICAL)
                return TEMP_REJECTED
            self.armed = True
            self.armed_us = t_us
            self.took_off = False
            self.landed = True
            self.landed_since_us = None
            self.ground_z = float(self.plant.x[S.Z])
            self.home_nwu = self.plant.x[0:3].copy()
            self.home_set = True
            self.home_set_us = t_us
            self.text("Armed by external command\t")
            if self.intention == MD.TAKEOFF:
                self._start_takeoff(float("nan"), t_us)
            self._select(t_us)
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        if not (self.landed or force):
            self.text("Disarming denied: not landed\t", mavlink.MAV_SEVERITY_CRITICAL)
            return TEMP_REJECTED
        self.disarm("Disarmed by external command")
        return ACCEPTED

    def disarm(self, why: str) -> None:
        self.armed = False
        self.landed = True
        self.plant.tgt[K.T_MODE] = K.M_OFF
        self.text(why + "\t")
        # UserModeIntention::onDisarm: back to the last mode asked that does not prevent
        # arming (not Land, Return, Takeoff): OFFBOARD after an OFFBOARD flight ended in Land;
        # disarmed, the nav state is the intention (no stream needed to show OFFBOARD)
        self.intention = self.after_disarm
        self.nav = self.intention
        self.takeoff_alt_nwu = None
        self._load_cfg()

    def takeoff(self, alt_amsl: float, t_us: int) -> int:
        """MAV_CMD_NAV_TAKEOFF: param7 AMSL (NaN: MIS_TAKEOFF_ALT above home). Commander: the
        intention AUTO.TAKEOFF (always accepted disarmed; armed only if it can run)."""
        if self.armed and not self.can_run(MD.TAKEOFF, t_us):
            self.text("Switching to Takeoff is currently not available\t", mavlink.MAV_SEVERITY_CRITICAL)
            return TEMP_REJECTED
        self._intend(MD.TAKEOFF)
        if self.armed:
            self._start_takeoff(alt_amsl, t_us)
        self._select(t_us)
        return ACCEPTED

    def _start_takeoff(self, alt_amsl: float, t_us: int) -> None:
        P = self.params
        home_amsl = self.home_amsl_m
        if math.isfinite(alt_amsl) and alt_amsl - home_amsl > 0.0:
            rel = alt_amsl - home_amsl
        else:
            rel = P["MIS_TAKEOFF_ALT"]
            self.text(f"Using default takeoff altitude: {rel:.1f} m\t")
        self.takeoff_alt_nwu = max(self.home_nwu[2] + rel, float(self.plant.x[S.Z]))

    def land(self, t_us: int) -> int:
        """MAV_CMD_NAV_LAND (Commander says so for the command, not for a DO_SET_MODE)."""
        res = self.set_mode(MD.LAND, t_us)
        if res == ACCEPTED:
            self.text("Landing at current position\t")
        return res

    def rtl(self, t_us: int) -> int:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH (the text for the command only, as Commander)."""
        res = self.set_mode(MD.RTL, t_us)
        if res == ACCEPTED:
            self.text("Returning to launch\t")
        return res

    def setpoint(self, sp: OB.Setpoint, t_us: int) -> None:
        """A valid offboard setpoint: refreshes the signal; flown in OFFBOARD."""
        self.sp = sp
        self.last_sp_us = t_us
        if self.intention == MD.OFFBOARD and self.nav != MD.OFFBOARD:
            self._select(t_us)
        elif self.nav == MD.OFFBOARD and self.armed:
            OB.apply(sp, self.plant, self.origin_nwu)

    # --- mode selection and targets ------------------------------------------------------
    @property
    def home_amsl_m(self) -> float:
        """Home's altitude AMSL: the origin's (``origin_amsl_m``, the configured home) plus
        how far above the origin the vehicle armed."""
        return self.origin_amsl_m + float(self.home_nwu[2] - self.origin_nwu[2])

    @property
    def mode(self) -> int:
        """HEARTBEAT custom_mode (the truth CSV's ``mode`` column)."""
        return self.custom_mode()

    def _select(self, t_us: int) -> None:
        """nav state <- the intention: disarmed at once (the failsafe state machine selects
        nothing while disarmed, so the HEARTBEAT shows OFFBOARD without a stream); armed once
        it can run (refused earlier otherwise)."""
        want = self.intention
        if want != self.nav and (not self.armed or self.can_run(want, t_us)):
            self.nav = want
            if want == MD.RTL:
                self.rtl_stage = "climb"
            if want == MD.TAKEOFF and self.takeoff_alt_nwu is None and self.armed:
                self._start_takeoff(float("nan"), t_us)
            self._load_cfg()
            self._targets()
        elif want == self.nav:
            self._targets()

    def _targets(self) -> None:
        """(Re)initialise the kernel's targets for the nav state (a mode's on_activation)."""
        t = self.plant.tgt
        x = self.plant.x
        if not self.armed:
            t[K.T_MODE] = K.M_OFF
            return
        if self.nav == MD.OFFBOARD:
            if self.sp is not None:
                OB.apply(self.sp, self.plant, self.origin_nwu)
            return
        if self.landed and self.nav in (MD.LOITER, MD.POSCTL, MD.ALTCTL, MD.LAND):
            t[K.T_MODE] = K.M_IDLE
            return
        t[K.T_MODE] = K.M_POSVEL
        t[K.T_POS:K.T_POS + 3] = x[0:3]
        t[K.T_POS_XY] = 1.0
        t[K.T_POS_Z] = 1.0
        t[K.T_VEL:K.T_VEL + 3] = 0.0
        t[K.T_USE_YAW_RATE] = 0.0
        t[K.T_ATT + 2] = x[S.PSI]
        if self.nav == MD.TAKEOFF:
            t[K.T_POS + 2] = self.takeoff_alt_nwu if self.takeoff_alt_nwu is not None else x[S.Z]
        elif self.nav == MD.LAND:
            t[K.T_POS_Z] = 0.0
            t[K.T_VEL + 2] = -self.params["MPC_LAND_SPEED"]
        elif self.nav == MD.RTL:
            t[K.T_POS + 2] = max(float(x[S.Z]), self.home_nwu[2] + self.params["RTL_RETURN_ALT"])

    # --- periodic ------------------------------------------------------------------------
    def next_deadline_us(self, t_us: int) -> int | None:
        """The offboard fallback's exact time, so it is not late by a tick."""
        if self.armed and self.nav == MD.OFFBOARD and self.last_sp_us is not None:
            d = self.last_sp_us + int((self.params["COM_OF_LOSS_T"] + OFFBOARD_FALLBACK_LATENCY_S) * 1e6)
            return max(d, t_us + 1)
        return None

    def update(self, t_us: int) -> None:
        x = self.plant.x
        self._land_detector(t_us)
        if not self.armed:
            if self.intention != self.nav:
                self._select(t_us)
            return
        # offboard loss failsafe
        if self.nav == MD.OFFBOARD and (self.last_sp_us is None or t_us >= self.last_sp_us + int(
                (self.params["COM_OF_LOSS_T"] + OFFBOARD_FALLBACK_LATENCY_S) * 1e6)):
            act = int(self.params["COM_OBL_RC_ACT"])
            if act in (6, 7):
                # the STATUSTEXT is this alone (failsafe/framework.cpp notifyUser); what it
                # switches to goes in an EVENT (the events protocol), not modelled
                self.text("Failsafe activated\t", mavlink.MAV_SEVERITY_CRITICAL)
                self.disarm("Disarmed by failsafe")
                return
            fb = OBL_FALLBACK.get(act, MD.POSCTL)
            self.text("Failsafe activated\t", mavlink.MAV_SEVERITY_CRITICAL)
            self.log_detail(f"offboard signal lost: switching to {MD.name(fb)}")
            # failsafe.cpp checkModeFallback: the user's intention stays OFFBOARD, so setpoints
            # flowing again put it back in OFFBOARD (a mode change by the user ends that)
            self.nav = fb
            if fb == MD.RTL:
                self.rtl_stage = "climb"
            self._load_cfg()
            self._targets()
        if self.nav == MD.TAKEOFF and self.landed and self.armed_us is not None and \
                t_us < self.armed_us + int(self.params["COM_SPOOLUP_TIME"] * 1e6):
            # TakeoffHandling: the motors spool up for COM_SPOOLUP_TIME after arming before the
            # climb (the real SIH log: "Takeoff detected" about 1 s after the takeoff command)
            self.plant.tgt[K.T_MODE] = K.M_IDLE
        elif self.nav == MD.TAKEOFF and self.plant.tgt[K.T_MODE] == K.M_IDLE:
            self._targets()
        if self.nav == MD.TAKEOFF and self.takeoff_alt_nwu is not None:
            if abs(x[S.Z] - self.takeoff_alt_nwu) <= self.params["NAV_MC_ALT_RAD"]:
                # navigator: takeoff done -> loiter at the takeoff setpoint
                alt = self.takeoff_alt_nwu
                self.takeoff_alt_nwu = None
                self._intend(MD.LOITER)
                self.nav = MD.LOITER
                self._load_cfg()
                self._targets()
                self.plant.tgt[K.T_POS + 2] = alt
        if self.nav == MD.RTL:
            self._rtl_update()
        if self.landed and self.nav in (MD.LOITER, MD.POSCTL, MD.ALTCTL, MD.LAND):
            self.plant.tgt[K.T_MODE] = K.M_IDLE
        # auto disarm
        if self.landed and self.landed_since_us is not None and self.took_off:
            d = self.params["COM_DISARM_LAND"]
            if d >= 0 and t_us - self.landed_since_us >= int(d * 1e6):
                self.disarm("Disarmed by landing")
                return
        if not self.took_off and self.armed_us is not None:
            d = self.params["COM_DISARM_PRFLT"]
            if d > 0 and t_us - self.armed_us >= int(d * 1e6) and self.landed:
                self.disarm("Disarmed by auto preflight disarming")

    def _land_detector(self, t_us: int) -> None:
        x = self.plant.x
        if not self.armed:
            self.landed = True
            self.land_since_us = None
            return
        if self.landed:
            if x[S.Z] - self.ground_z > TAKEOFF_DETECT_M:
                self.landed = False
                self.took_off = True
                self.landed_since_us = None
                self.text("Takeoff detected\t")
            return
        if self.plant.on_ground and abs(float(x[S.VZ])) < LAND_VZ_MAX:
            if self.land_since_us is None:
                self.land_since_us = t_us
            elif t_us - self.land_since_us >= LAND_TRIGGER_US:
                self.landed = True
                self.landed_since_us = t_us
                self.land_since_us = None
                self.ground_z = float(x[S.Z])
                self.text("Landing detected\t")
                if self.nav in (MD.LOITER, MD.POSCTL, MD.ALTCTL, MD.LAND):
                    self.plant.tgt[K.T_MODE] = K.M_IDLE
        else:
            self.land_since_us = None

    def _rtl_update(self) -> None:
        t = self.plant.tgt
        x = self.plant.x
        if self.rtl_stage == "climb" and x[S.Z] >= t[K.T_POS + 2] - 0.3:
            self.rtl_stage = "return"
            t[K.T_POS:K.T_POS + 2] = self.home_nwu[0:2]
        elif self.rtl_stage == "return" and float(np.hypot(*(x[0:2] - self.home_nwu[0:2]))) < RTL_HOME_RADIUS_M:
            self.rtl_stage = "land"
            t[K.T_POS_Z] = 0.0
            t[K.T_VEL + 2] = -self.params["MPC_LAND_SPEED"]

    # --- reporting -----------------------------------------------------------------------
    def custom_mode(self) -> int:
        return MD.encode(self.nav)

    def base_mode(self) -> int:
        return MD.base_mode(self.nav, self.armed, offboard_seen=self.sp is not None)

    def system_status(self) -> int:
        """STANDBY disarmed, ACTIVE armed (measured 3 / 4)."""
        return mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY

    def landed_state(self) -> int:
        """EXTENDED_SYS_STATE as measured: ON_GROUND while landed, TAKEOFF in AUTO.TAKEOFF,
        LANDING in AUTO.LAND (and RTL's descent), IN_AIR otherwise."""
        if self.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.nav == MD.TAKEOFF:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.nav == MD.LAND or (self.nav == MD.RTL and self.rtl_stage == "land"):
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR
