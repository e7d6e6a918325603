"""Autopilot dialects: what differs between the autopilot families a companion flies beside,
one object per family (as MAVSDK keeps each autopilot's specifics apart), chosen from the
HEARTBEAT's ``autopilot`` field. The session (mavobs.companion.session) owns everything shared:
the link, the observer and controller loop, the mission, the guards, the logs and the summary.

A dialect says

- the modes: the one our setpoints are flown in (``control_modes``), the ones the vehicle
  passes through on the way there that are not someone else's (``setup_modes``), the landing
  mode (``land_mode``) and how a mode is asked for (:meth:`Dialect.set_mode`,
  :meth:`Dialect.send_mode_once`);
- the set-up: which parameters are read and which are changed for the flight (restored on
  exit), the hover thrust the normalised thrust is scaled by, whether the body-rate
  feed-forward is sent (:meth:`Dialect.setup`);
- arming, take-off and the entry into the control mode (:meth:`Dialect.arm`,
  :meth:`Dialect.takeoff`, :meth:`Dialect.enter_control`);
- the words: what the autopilot does when our setpoints stop (``hold_text``), a disarm it
  announces in a STATUSTEXT (:meth:`Dialect.is_disarm_text`).
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.errors import UserError


class Dialect:
    """The interface (and the behaviour shared by both families)."""

    #: a name for messages ("ArduCopter GUIDED", "PX4 OFFBOARD")
    name = "?"
    #: the mode the vehicle is armed in
    arm_mode = "?"
    #: a parameter every firmware of the family answers (the signing probe)
    probe_param = "?"
    #: the parameter the hover throttle starts from (the summary names it)
    hover_param = "?"
    land_mode = "?"
    #: what the autopilot does when our setpoints stop, for the messages that say so
    hold_text = "?"
    #: the same, said after "the vehicle is the autopilot's now (" / "(its "
    lost_text = "?"
    #: wall seconds on the ground before a disarm is sent (the land detector's own comes first)
    ground_disarm_wait_s = 3.0
    #: seconds without a setpoint after which the autopilot has left our control mode by
    #: itself and re-enters it on the next setpoint (PX4's COM_OF_LOSS_T; None: no such rule),
    #: the parameter that sets it, and who then has the vehicle
    stream_loss_s: float | None = None
    stream_loss_param = ""
    stream_loss_text = ""
    #: where the reason of a refusal that came without a STATUSTEXT can be read ("": none)
    no_reason_text = ""

    def __init__(self, nogps: bool = False):
        self.nogps = nogps

    @property
    def control_modes(self) -> frozenset:
        raise NotImplementedError

    @property
    def setup_modes(self) -> frozenset:
        """Modes the vehicle is in, armed, between our arm and our control mode (none for
        ArduCopter: it arms in GUIDED)."""
        return frozenset()

    def refuse(self, opts) -> None:
        """Options this family cannot fly: UserError before anything is sent."""

    def mode_params(self, mode: str) -> tuple[float, float, float]:
        """DO_SET_MODE param1..3 for ``mode``."""
        raise NotImplementedError

    def custom_mode(self, mode: str) -> int:
        """HEARTBEAT custom_mode of ``mode`` (for SET_MODE, the command's fallback)."""
        raise NotImplementedError

    def set_mode(self, session, mode: str) -> bool:
        """Ask for ``mode`` with DO_SET_MODE; True when accepted."""
        from mavobs.mavlink import requests as rq
        return rq.set_mode_params(session.link, self.mode_params(mode), self.custom_mode(mode),
                                  on_other=session.dispatch)

    def send_mode_once(self, link, mode: str) -> None:
        """DO_SET_MODE for ``mode`` once, not waiting for its ack (a link that is lost)."""
        p1, p2, p3 = self.mode_params(mode)
        link.mav.command_long_send(link.target_system or 0, link.target_component or 0,
                                   mavlink2.MAV_CMD_DO_SET_MODE, 0, float(p1), float(p2),
                                   float(p3), 0, 0, 0, 0)

    def is_disarm_text(self, text: str) -> bool:
        return False

    def servo_frame(self, session) -> str:
        """Set the loop's rotor layout for SERVO_OUTPUT_RAW ("auto" frame); one line saying which."""
        raise NotImplementedError

    def setup(self, session) -> None:
        """Read (and set, restored on exit) the parameters of the flight; give the loop its
        thrust model, hover refinement and setpoint config."""
        raise NotImplementedError

    def arm(self, session) -> None:
        from mavobs.companion.arming import arm_when_ready
        arm_when_ready(session, self.arm_mode, session.opts.arm_timeout_s,
                       set_mode=lambda mode: self.set_mode(session, mode))

    def takeoff(self, session) -> None:
        raise NotImplementedError

    def disarm_on_the_ground(self, session, timeout_s: float = 20.0) -> None:
        """On the ground in the landing mode, not yet disarmed: the autopilot's land detector
        disarms by itself (ArduCopter about a second at idle on the ground, refusing a GCS
        disarm until then: "Disarm: not landed"; PX4 COM_DISARM_LAND 2 s after it detects the
        landing). So wait ``ground_disarm_wait_s`` for that, then ask, again every 2 s, until a
        HEARTBEAT says disarmed."""
        hb = session._hb_count
        t0 = time.monotonic()
        asked = None
        link = session.link
        while not session._disarmed_since(hb):
            now = time.monotonic()
            if now - t0 > timeout_s:
                raise UserError(f"timed out after {timeout_s:g} s waiting for the disarm on the "
                                f"ground (the vehicle is in {self.land_mode})")
            if now - t0 >= self.ground_disarm_wait_s and (asked is None or now - asked >= 2.0):
                asked = now
                link.mav.command_long_send(link.target_system or 0, link.target_component or 0,
                                           mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                           0, 0, 0, 0, 0, 0, 0)
            session.pump_once()

    def takeoff_command(self, session, params, alt: float) -> None:
        """MAV_CMD_NAV_TAKEOFF with ``params`` (to ``alt`` m); a refusal stands unless the
        vehicle climbs anyway (a resent command after a lost ack)."""
        from mavobs.mavlink import requests as rq
        from mavobs.model import state as S
        session.phase_name = "takeoff"
        z0 = session.loop.last_meas.values[S.Z]
        self._takeoff_z0 = z0
        res = rq.command_long(session.link, mavlink2.MAV_CMD_NAV_TAKEOFF, params, on_other=session.dispatch)
        if res != mavlink2.MAV_RESULT_ACCEPTED:
            # on a lossy link the first ack may be lost and the resent take-off refused
            # ("not landed": it is already climbing): the climb decides
            def climbing():
                m = session.loop.last_meas
                return m is not None and m.values[S.Z] - z0 > 0.2
            try:
                session.pump_until(climbing, 3.0, "climb")
            except UserError:
                why = "no answer" if res is None else rq.RESULT_TEXT.get(res, str(res))
                raise rq.RequestError(f"autopilot refused take-off ({why})") from None
            session.event("take-off answered "
                          + ("nothing" if res is None else rq.RESULT_TEXT.get(res, str(res)))
                          + " but the vehicle climbs (a resent command after a lost ack)")
        session.event(f"taking off to {alt:g} m")

    def wait_takeoff(self, session, alt: float) -> None:
        """Until the vehicle is ``alt`` m above where the take-off began, and nearly still."""
        from mavobs.model import state as S
        z0 = self._takeoff_z0

        def up():
            m = session.loop.last_meas
            return m is not None and m.values[S.Z] - z0 >= 0.95 * alt and abs(m.values[S.VZ]) < 0.2
        session.pump_until(up, 60.0, f"take-off to {alt:g} m")

    def enter_control(self, session) -> None:
        """After the loop started streaming setpoints: the vehicle into the control mode."""

    def after_landing(self, session) -> None:
        """After our landing ended disarmed (none for ArduCopter)."""

    def finish(self, session) -> None:
        """On exit, with the link alive: undo what :meth:`setup` changed beyond parameters."""


def dialect_for(hb, nogps: bool = False) -> Dialect:
    """The dialect of the autopilot whose HEARTBEAT is ``hb``: PX4 (MAV_AUTOPILOT_PX4) flies
    OFFBOARD, every other one ArduCopter's GUIDED (ArduPilot, and sim-vehicle's default)."""
    from mavobs.mavlink import requests as rq
    if rq.is_px4(hb):
        from mavobs.companion.dialects.px4 import PX4Offboard
        return PX4Offboard(nogps=nogps)
    from mavobs.companion.dialects.ardupilot import ArduCopterGuided
    return ArduCopterGuided(nogps=nogps)


__all__ = ["Dialect", "dialect_for", "UserError"]
