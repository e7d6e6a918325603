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
    land_mode = "?"
    #: what the autopilot does when our setpoints stop, for the messages that say so
    hold_text = "?"
    #: the same, said after "the vehicle is the autopilot's now (" / "(its "
    lost_text = "?"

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

    def enter_control(self, session) -> None:
        """After the loop started streaming setpoints: the vehicle into the control mode."""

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
