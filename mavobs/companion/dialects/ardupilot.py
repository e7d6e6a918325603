"""ArduCopter GUIDED (and GUIDED_NOGPS): the companion's setpoints as ArduCopter 4.x takes them.

- Modes: HEARTBEAT custom_mode is the mode number (mavobs.mavlink.requests.COPTER_MODES);
  DO_SET_MODE param1 MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the number. ArduCopter takes
  GUIDED while disarmed and arms in it; an accepted DO_SET_MODE means the mode is set (its
  ``set_mode`` runs before the ACK).
- Parameters: MOT_THST_HOVER (the hover throttle the normalised thrust is scaled by),
  ATC_ANGLE_BOOST (ArduCopter divides the throttle by cos(tilt)), MOT_THST_EXPO (the thrust
  curve of SERVO_OUTPUT_RAW inputs), GUID_OPTIONS bit 3 set for the flight (SET_ATTITUDE_TARGET
  thrust is thrust, not a climb rate), GUID_TIMEOUT set to ``--guid-timeout`` (how long the last
  setpoint is held, turning by its body rate, before ArduCopter levels the vehicle); both put
  back on exit.
- Take-off: MAV_CMD_NAV_TAKEOFF param7 the height above home (GUIDED); in GUIDED_NOGPS, which
  refuses it, the mission starts with a climb flown by our own controller.
- Landing: LAND, then ArduCopter's land detector disarms (a GCS disarm is refused before).
"""

from __future__ import annotations

import dataclasses
import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.dialects import Dialect
from mavobs.companion.hover import HoverThrust
from mavobs.errors import UserError
from mavobs.mavlink import requests as rq
from mavobs.mavlink.measurement import servo_vehicle
from mavobs.mavlink.setpoint import GUID_OPTIONS_THRUST_AS_THRUST, ThrustModel
from mavobs.model import state as S

#: the modes our setpoints are flown in
GUIDED_MODES = frozenset({"GUIDED", "GUIDED_NOGPS"})


class ArduCopterGuided(Dialect):
    name = "ArduCopter GUIDED"
    probe_param = "GUID_OPTIONS"
    hover_param = "MOT_THST_HOVER"
    land_mode = "LAND"
    hold_text = "the autopilot's GUID_TIMEOUT will level the vehicle"
    lost_text = "GUID_TIMEOUT levels it"

    @property
    def arm_mode(self) -> str:
        return "GUIDED_NOGPS" if self.nogps else "GUIDED"

    @property
    def control_modes(self) -> frozenset:
        return GUIDED_MODES

    def mode_params(self, mode: str) -> tuple[float, float, float]:
        return (float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(rq.COPTER_MODES[mode]), 0.0)

    def custom_mode(self, mode: str) -> int:
        return rq.COPTER_MODES[mode]

    def set_mode(self, session, mode: str) -> bool:
        return rq.set_mode(session.link, mode, on_other=session.dispatch)

    def is_disarm_text(self, text: str) -> bool:
        return text.strip().lower().startswith("disarming motors")

    def servo_frame(self, session) -> str:
        fc, ft = (rq.param_read(session.link, n, timeout_s=0.5, on_other=session.dispatch, retries=1)
                  for n in ("FRAME_CLASS", "FRAME_TYPE"))
        session.loop.vehicle, msg = servo_vehicle(session.vehicle, fc, ft, monitor=not session.opts.control)
        return msg

    def setup(self, session) -> None:
        opts = session.opts
        loop = session.loop
        hover0 = session._param("MOT_THST_HOVER")
        if hover0 is None or not 0.0 < hover0 < 1.0:
            hover0 = session.vehicle.hover_throttle
            session.event(f"MOT_THST_HOVER not readable: starting from the vehicle model's {hover0:.3f}")
        boost = session._param("ATC_ANGLE_BOOST")
        gopt = session._param("GUID_OPTIONS")
        gto = session._param("GUID_TIMEOUT")
        if gopt is None and session._signing_hint():
            raise UserError(session._signing_hint())
        if gopt is None:
            raise rq.RequestError(f"autopilot on {opts.url} did not answer for GUID_OPTIONS in 6 "
                                  "tries: not an ArduCopter GUIDED-capable firmware, or a link "
                                  "losing most of its packets")
        session._probe_gust_param()
        if opts.thrust_expo is None:
            expo = rq.param_read(session.link, "MOT_THST_EXPO", timeout_s=0.3, on_other=session.dispatch,
                                 retries=0)
            if expo is not None and 0.0 <= expo <= 1.0:
                loop.config = dataclasses.replace(loop.config, thrust_expo=float(expo))
        loop.thrust = ThrustModel(hover0, session.vehicle.hover_thrust_n, bool(boost and boost > 0.5))
        loop.hover = HoverThrust(hover0) if opts.hover_refine else None
        session.result.hover_start = hover0
        session.event(f"MOT_THST_HOVER {hover0:.3f}, ATC_ANGLE_BOOST {int(boost or 0)}, GUID_OPTIONS "
                      f"{int(gopt)}, GUID_TIMEOUT {gto if gto is not None else '?'} s")
        session._refuse_if_armed()           # armed meanwhile: still nothing written
        guard = session.new_guard()
        want = opts.guid_timeout_s
        if want is not None and gto is not None and abs(gto - want) > 1e-3:
            guard.set("GUID_TIMEOUT", want, original=gto)
            session.event(f"GUID_TIMEOUT {gto:g} -> {want:g} s (the autopilot levels sooner if our "
                          "setpoints stop); restored on exit")
            gto = want
        # the body-rate feed-forward is bounded by what the autopilot would turn its target by
        # if our setpoints stopped for GUID_TIMEOUT (setpoint.SetpointLimits.hold_s)
        loop.config = loop.config.with_guid_timeout(gto)
        if not int(gopt) & GUID_OPTIONS_THRUST_AS_THRUST:
            guard.set("GUID_OPTIONS", int(gopt) | GUID_OPTIONS_THRUST_AS_THRUST, original=gopt)
            session.event(f"GUID_OPTIONS {int(gopt)} -> {int(gopt) | GUID_OPTIONS_THRUST_AS_THRUST} "
                          "(thrust means thrust); restored on exit")

    def takeoff(self, session) -> None:
        if self.nogps:
            self._climb_phase(session)   # no NAV_TAKEOFF in GUIDED_NOGPS: our controller climbs
            return
        alt = session.opts.takeoff_alt_m
        self.takeoff_command(session, (0, 0, 0, math.nan, 0, 0, alt), alt)
        self.wait_takeoff(session, alt)

    @staticmethod
    def _climb_phase(session) -> None:
        """GUIDED_NOGPS takes no NAV_TAKEOFF (ArduCopter refuses it outside GUIDED): the
        mission starts with a minimum-jerk climb to the take-off altitude flown by our own
        controller from where the vehicle stands."""
        from mavobs.companion.mission import MissionRunner, Phase
        loop = session.loop
        m = loop.last_meas
        x, y, z = (float(v) for v in m.values[S.POS])
        alt = session.opts.takeoff_alt_m
        secs = max(2.0, alt / 0.5)
        spec = f"p2p:{x:.3f},{y:.3f},{z + alt:.3f},{secs:g}"
        loop.mission = MissionRunner([Phase(spec, "p2p", secs + 1.0)] + list(loop.mission.phases))
        session.event(f"GUIDED_NOGPS: climbing to {alt:g} m under our own control ({secs:g} s)")
