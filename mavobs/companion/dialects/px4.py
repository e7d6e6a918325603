"""PX4 OFFBOARD: the companion's attitude setpoints as PX4 (1.14-1.16, multicopter) takes them.

What PX4 does, from its commander (src/modules/commander) and mavlink receiver
(src/modules/mavlink/mavlink_receiver.cpp), checked on PX4 1.16 SITL with the SIH quadrotor:

- Modes: HEARTBEAT custom_mode = main mode << 16 | sub mode << 24 (OFFBOARD main 6; POSCTL 3;
  AUTO 4 with sub modes TAKEOFF 2, LOITER 3, RTL 5, LAND 6). DO_SET_MODE param1
  MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the main mode, param3 the sub mode (as MAVSDK's
  Offboard and Action plugins send it).
- OFFBOARD is entered only while offboard setpoints already arrive faster than 2 Hz
  (offboard_control_mode is published by every SET_ATTITUDE_TARGET, the attitude setpoint
  itself only once in OFFBOARD): about a second of stream first. A DO_SET_MODE to OFFBOARD
  without a stream is ACKed ACCEPTED but the mode does not change, so the HEARTBEAT decides.
- Arming: in HOLD (AUTO.LOITER); take-off with MAV_CMD_NAV_TAKEOFF to MIS_TAKEOFF_ALT (set for
  the flight, restored on exit), then stream and switch.
- SET_ATTITUDE_TARGET: with the attitude given, PX4 ignores the body rates (only a yaw rate
  as yaw_sp_move_rate), so type_mask 0x07; thrust normalised 0..1 along body -z, no tilt
  compensation, hovering at about MPC_THR_HOVER (learnt online as for ArduCopter).
- When the stream stops for COM_OF_LOSS_T (1 s), PX4 leaves OFFBOARD by itself about 0.1 s
  later (COM_OBL_RC_ACT: Position mode) and keeps OFFBOARD as the user's intention, so the
  next setpoint puts it back in OFFBOARD within 25 ms (docs/px4_sitl_check.md): a mode change
  away from OFFBOARD, by a pilot or by that failsafe, is a take-over, and a companion that
  sent nothing for longer than COM_OF_LOSS_T (a stalled process) sends nothing more, or its
  backlog of stale setpoints would fly the vehicle again.
- Landing: AUTO.LAND (MAV_CMD_NAV_LAND as fallback); its land detector disarms.
"""

from __future__ import annotations

import dataclasses
import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.dialects import Dialect
from mavobs.companion.hover import HoverThrust
from mavobs.errors import UserError
from mavobs.mavlink import requests as rq
from mavobs.mavlink.setpoint import ThrustModel

OFFBOARD = "OFFBOARD"
HOLD = "AUTO.LOITER"
#: autopilot seconds of setpoint stream before OFFBOARD is asked for (PX4 needs > 2 Hz of
#: them; MAVSDK's examples stream about a second first)
PRESTREAM_S = 1.0
#: setpoints in that stream, at least (> 2 Hz over PRESTREAM_S)
PRESTREAM_MIN = 5
#: wall seconds between two OFFBOARD requests while the HEARTBEAT does not show it
OFFBOARD_RETRY_S = 1.0
#: wall seconds to get into OFFBOARD before the flight is given up (it lands)
OFFBOARD_TIMEOUT_S = 15.0
#: streams PX4's onboard (offboard API) link sends by default that the companion does not read,
#: turned off while it flies (about 130 messages a second on PX4 1.16) and put back to their
#: default rates on exit: less for it to parse while PX4 fails safe after one second
#: without a setpoint
UNREAD_STREAMS = ("ATTITUDE_QUATERNION", "HIGHRES_IMU", "ALTITUDE", "POSITION_TARGET_LOCAL_NED",
                  "VFR_HUD")


class PX4Offboard(Dialect):
    name = "PX4 OFFBOARD"
    arm_mode = HOLD
    probe_param = "MPC_THR_HOVER"
    hover_param = "MPC_THR_HOVER"
    land_mode = "AUTO.LAND"
    hold_text = "PX4 leaves OFFBOARD after COM_OF_LOSS_T (its offboard-loss failsafe)"
    lost_text = "offboard-loss failsafe acts after COM_OF_LOSS_T"
    ground_disarm_wait_s = 4.0      # "Landing detected" ~1 s after touch-down, disarm 2 s later
    stream_loss_param = "COM_OF_LOSS_T"
    stream_loss_text = "PX4's offboard-loss failsafe"
    #: PX4 sends STATUSTEXT only to links that heard a MAV_TYPE_GCS HEARTBEAT in the last
    #: 2.5 s (streams/STATUSTEXT.hpp), never to an onboard controller's
    no_reason_text = ("PX4 sends its reasons to ground stations only: QGroundControl on "
                      "its GCS link shows them")

    def __init__(self, nogps: bool = False):
        super().__init__(nogps)
        self.offboard_after_s: float | None = None   # stream time before the HEARTBEAT said OFFBOARD

    @property
    def control_modes(self) -> frozenset:
        return frozenset({OFFBOARD})

    @property
    def setup_modes(self) -> frozenset:
        return frozenset({HOLD, "AUTO.TAKEOFF"})

    def refuse(self, opts) -> None:
        if opts.nogps:
            raise UserError("--nogps flies ArduCopter's GUIDED_NOGPS; the autopilot is PX4, whose "
                            "OFFBOARD attitude control needs no such mode: run without --nogps")

    def mode_params(self, mode: str) -> tuple[float, float, float]:
        main, sub = rq.px4_mode_numbers(mode)
        return (float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))

    def custom_mode(self, mode: str) -> int:
        return rq.px4_custom_mode(mode)

    def is_disarm_text(self, text: str) -> bool:
        return text.strip().lower().startswith("disarmed by")

    def servo_frame(self, session) -> str:
        """The rotor layout of SERVO_OUTPUT_RAW from PX4's control allocation (1.14+): motor
        n+1 at CA_ROTORn_PX forward, CA_ROTORn_PY right (m), spinning counter-clockwise when
        CA_ROTORn_KM > 0, matched to mavobs.model.mixing.LAYOUTS (PX4 numbers a quad's motors
        as ArduCopter does: X 1 front right, 2 back left, 3 front left, 4 back right). Not
        readable (an older PX4): the vehicle file's layout."""
        import math

        from mavobs.model import mixing
        v = session.vehicle
        # a real PX4 has CA_ROTOR0..11_* whatever its airframe: the count says how many are used
        count = rq.param_read(session.link, "CA_ROTOR_COUNT", timeout_s=0.5,
                              on_other=session.dispatch, retries=1, bytewise=True)
        if count is None or not math.isfinite(count):
            return (f"CA_ROTOR_COUNT not readable: servo inputs through vehicle {v.name}'s "
                    f"'{v.frame}' layout (--frame sets another, --inputs command ignores them)")
        if int(count) != 4:
            return (f"CA_ROTOR_COUNT {int(count)}: a rotor layout mavobs does not model: servo "
                    f"inputs through vehicle {v.name}'s '{v.frame}' layout are wrong; use --inputs command")
        geo = []
        for n in range(4):
            vals = []
            for k in ("PX", "PY", "KM"):
                val = rq.param_read(session.link, f"CA_ROTOR{n}_{k}", timeout_s=0.5,
                                    on_other=session.dispatch, retries=1)
                if val is None or not math.isfinite(val):
                    return (f"CA_ROTOR{n}_{k} not readable: servo inputs through vehicle {v.name}'s "
                            f"'{v.frame}' layout (--frame sets another, --inputs command ignores them)")
                vals.append(val)
            px, py, km = vals
            geo.append((math.degrees(math.atan2(py, px)), 1.0 if km > 0 else -1.0))
        where = ", ".join(f"{a:+.0f} deg {'CCW' if k > 0 else 'CW'}" for a, k in geo)
        for name, lay in mixing.LAYOUTS.items():
            if all(abs((a - la + 180.0) % 360.0 - 180.0) < 10.0 and k == lk
                                     for (a, k), (la, lk) in zip(geo, lay.motors)):
                session.loop.vehicle = v.replace(frame=name)
                return f"CA_ROTOR0..3 ({where}): servo inputs through the '{name}' layout"
        return (f"CA_ROTOR0..3 ({where}): a rotor layout mavobs "
                f"does not model: servo inputs through vehicle {v.name}'s '{v.frame}' layout are "
                "wrong; use --inputs command")

    def setup(self, session) -> None:
        opts = session.opts
        loop = session.loop
        hover0 = session._param("MPC_THR_HOVER")
        if hover0 is None and session._signing_hint():
            raise UserError(session._signing_hint())
        if hover0 is None:
            raise rq.RequestError(f"autopilot on {opts.url} did not answer for MPC_THR_HOVER in 6 "
                                  "tries: not a PX4 multicopter firmware, or a link losing most "
                                  "of its packets")
        if not 0.0 < hover0 < 1.0:
            session.event(f"MPC_THR_HOVER {hover0:g} out of 0..1: starting from the vehicle model's "
                          f"{session.vehicle.hover_throttle:.3f}")
            hover0 = session.vehicle.hover_throttle
        loss = session._param("COM_OF_LOSS_T")
        # PX4's default where it does not answer (or a value it would not use)
        self.stream_loss_s = float(loss) if loss is not None and 0.0 < loss <= 60.0 else 1.0
        mis_alt = session._param("MIS_TAKEOFF_ALT")
        session._probe_gust_param()
        if opts.thrust_expo is None:
            fac = rq.param_read(session.link, "THR_MDL_FAC", timeout_s=0.3, on_other=session.dispatch,
                                retries=0)
            if fac is not None and 0.0 <= fac <= 1.0:
                loop.config = dataclasses.replace(loop.config, thrust_expo=float(fac))
        # PX4 flies the attitude and ignores the body rates sent with it: none are sent
        loop.config = dataclasses.replace(loop.config, rate_ff=False)
        loop.thrust = ThrustModel(hover0, session.vehicle.hover_thrust_n, angle_boost=False)
        loop.hover = HoverThrust(hover0) if opts.hover_refine else None
        session.result.hover_start = hover0
        session.event(f"MPC_THR_HOVER {hover0:.3f}, COM_OF_LOSS_T "
                      f"{f'{loss:g}' if loss is not None else '?'} s, MIS_TAKEOFF_ALT "
                      f"{f'{mis_alt:g}' if mis_alt is not None else '?'} m")
        session._refuse_if_armed()           # armed meanwhile: still nothing written
        guard = session.new_guard()
        alt = opts.takeoff_alt_m
        if mis_alt is None:
            raise rq.RequestError(f"autopilot on {opts.url} did not answer for MIS_TAKEOFF_ALT: "
                                  "not a PX4 multicopter firmware, or a link losing most of its packets")
        if abs(mis_alt - alt) > 1e-3:
            guard.set("MIS_TAKEOFF_ALT", alt, original=mis_alt)
            session.event(f"MIS_TAKEOFF_ALT {mis_alt:g} -> {alt:g} m (the take-off height); "
                          "restored on exit")

        rq.send_message_intervals(session.link, {n: 0.0 for n in UNREAD_STREAMS})
        self._streams_off = True
        session.event(f"unread streams off while flying ({', '.join(UNREAD_STREAMS)}); their "
                      "default rates back on exit")

    def finish(self, session) -> None:
        if getattr(self, "_streams_off", False):
            rq.send_default_intervals(session.link, UNREAD_STREAMS)
            self._streams_off = False

    def after_landing(self, session) -> None:
        """Hold asked once disarmed: on disarming PX4 goes back to the last mode asked that
        allows arming, OFFBOARD after our flight, where the next arm is refused ("Resolve
        system health failures first"); MAVSDK's offboard.stop() asks Hold too."""
        if self.set_mode(session, HOLD):
            session.event("mode Hold asked after the disarm (PX4 would stay in OFFBOARD, "
                          "where it cannot be armed again)")

    def takeoff(self, session) -> None:
        alt = session.opts.takeoff_alt_m
        # param7 is an AMSL altitude on PX4: NaN takes MIS_TAKEOFF_ALT above home (as MAVSDK)
        self.takeoff_command(session, (math.nan, 0, 0, math.nan, math.nan, math.nan, math.nan), alt)
        self.wait_takeoff(session, alt)

    def enter_control(self, session) -> None:
        """The loop streams level hover setpoints (its mission held back): after PRESTREAM_S of
        them, OFFBOARD is asked for until a HEARTBEAT sent after the request shows it (an ACK
        is not enough), again every OFFBOARD_RETRY_S."""
        session.pump_until(lambda: (session.streamed_n() >= PRESTREAM_MIN
                                    and session.streamed_s() >= PRESTREAM_S),
                           OFFBOARD_TIMEOUT_S, f"{PRESTREAM_S:g} s of setpoints before OFFBOARD")
        deadline = time.monotonic() + OFFBOARD_TIMEOUT_S
        asked = None
        said = False
        hb0 = session._hb_count
        while not (session.ap_mode == OFFBOARD and session._hb_count > hb0):
            now = time.monotonic()
            if now > deadline:
                raise rq.RequestError(f"PX4 did not enter OFFBOARD within {OFFBOARD_TIMEOUT_S:g} s "
                                      f"of asking (mode {session.ap_mode}; it needs a setpoint "
                                      "stream faster than 2 Hz)")
            if asked is None or now - asked >= OFFBOARD_RETRY_S:
                asked = now
                if not self.set_mode(session, OFFBOARD) and not said:
                    session.event(f"OFFBOARD refused: asked again every {OFFBOARD_RETRY_S:g} s "
                                  "while the setpoints stream")
                    said = True
                continue
            session.pump_once()
        self.offboard_after_s = session.streamed_s()
        session.event(f"mode OFFBOARD (seen in the HEARTBEAT) after {self.offboard_after_s:.2f} s "
                      "of setpoints")
