"""Is the autopilot ready to arm? What it says of itself, read from its messages (the health
part of the companion, as MAVSDK's telemetry health).

A real ArduCopter needs 20-45 s after boot before it can arm: its EKF aligns, gets a GPS
origin, sets home; until then every arm is refused ("Arm: AHRS: waiting for home", "Arm:
Accels inconsistent", ...). It says so in three ways, all read here:

- SYS_STATUS: the MAV_SYS_STATUS_PREARM_CHECK bit of ``onboard_control_sensors_health`` is
  set while its pre-arm checks pass (ArduPilot 4.x marks the bit present and enabled; an
  autopilot that does not mark it present says nothing this way: ``prearm_ok`` None);
- EKF_STATUS_REPORT ``flags`` (EKF_ATTITUDE, EKF_VELOCITY_HORIZ, EKF_POS_HORIZ_ABS,
  EKF_POS_VERT_ABS for a position mode; EKF_CONST_POS_MODE / EKF_UNINITIALIZED while it has no
  position);
- STATUSTEXT "PreArm: ..." every 30 s while a check fails, "Arm: ..." on a refused arm.

Some refusals clear by themselves (the estimator converging, GPS getting its fix, home being
set); others need a person (a hardware safety switch, a failsafe, a calibration, the pilot's
throttle stick): :func:`needs_a_person` tells them apart by the text, so the companion waits
for the first kind until ``--arm-timeout`` and stops at once on the second.

Pure: messages in, state out; no clock, no I/O.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

PREARM_BIT = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
#: EKF_STATUS_REPORT flags a position mode (GUIDED) needs, and those attitude alone needs
EKF_POSITION = (mavlink2.EKF_ATTITUDE | mavlink2.EKF_VELOCITY_HORIZ | mavlink2.EKF_POS_HORIZ_ABS
                | mavlink2.EKF_POS_VERT_ABS)
EKF_ATTITUDE_ONLY = mavlink2.EKF_ATTITUDE
EKF_BAD = mavlink2.EKF_CONST_POS_MODE | mavlink2.EKF_UNINITIALIZED

#: words of an ArduPilot pre-arm or arm refusal that waiting does not clear: a person must act
#: (press the safety switch, switch the RC on, calibrate, fix a parameter, lower the throttle)
PERSON_WORDS = ("safety switch", "failsafe", "not calibrated", "calibration needed", "calibrate",
                "check frame", "interlock", "e-stop", "emergency stop", "estop", "throttle too high",
                "mode not armable", "not armable", "arming switch", "check fs_", "rc not found",
                "compass not healthy", "check mag field", "parameter", "logging failed",
                "no sd card", "board voltage", "servo voltage", "motors: ")


def needs_a_person(text: str) -> bool:
    """An arm refusal (its STATUSTEXT) that cannot clear by waiting."""
    t = text.lower()
    return any(w in t for w in PERSON_WORDS)


#: how an arm refusal's STATUSTEXT begins: ArduPilot's "PreArm: X" / "Arm: X", PX4's
#: "Preflight Fail: X" / "Arming denied: X" (commander's health and arming checks)
REFUSAL_PREFIXES = ("PreArm: ", "Arm: ", "PreArm:", "Arm:", "Preflight Fail: ", "Preflight Fail:",
                    "Arming denied: ", "Arming denied:")


def refusal_text(text: str) -> str | None:
    """The reason of an arm refusal's STATUSTEXT (REFUSAL_PREFIXES: "PreArm: X" -> X), else None."""
    s = text.strip()
    for prefix in REFUSAL_PREFIXES:
        if s.startswith(prefix):
            return s[len(prefix):].strip()
    return None


class Readiness:
    """What the autopilot (one system id) said of its readiness to arm, from its messages.

    position  True when the mode to fly needs a position estimate (GUIDED), False for
              GUIDED_NOGPS (attitude only)
    """

    def __init__(self, position: bool = True):
        self.position = position
        self.prearm_ok: bool | None = None      # SYS_STATUS's bit; None: not reported
        self.sys_status_seen = False
        self.ekf_flags: int | None = None       # EKF_STATUS_REPORT.flags; None: never seen
        self.home = False                       # HOME_POSITION seen
        self.origin = False                     # GPS_GLOBAL_ORIGIN seen
        self.last_refusal: str | None = None    # the latest PreArm:/Arm: reason
        self.refusals = 0                       # PreArm:/Arm: texts seen
        self.reasons: list[str] = []            # the latest RECENT_REASONS of them, oldest first

    def feed(self, msg) -> None:
        t = msg.get_type()
        if t == "SYS_STATUS":
            self.sys_status_seen = True
            if msg.onboard_control_sensors_present & PREARM_BIT:
                self.prearm_ok = bool(msg.onboard_control_sensors_health & PREARM_BIT)
        elif t == "EKF_STATUS_REPORT":
            self.ekf_flags = int(msg.flags)
        elif t == "HOME_POSITION":
            self.home = True
        elif t == "GPS_GLOBAL_ORIGIN":
            self.origin = True
        elif t == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "ignore")
            why = refusal_text(text)
            if why:
                self.last_refusal = why
                self.refusals += 1
                self.reasons = (self.reasons + [why])[-RECENT_REASONS:]

    def person_needed(self, since: int | None = None) -> str | None:
        """A reason among the recent ones (those after the ``since``-th text, when given) that
        does not clear by waiting, else None: ArduCopter sends one "Arm: ..." per failing
        check, so the one that needs a person may not be the last."""
        n = len(self.reasons) if since is None else min(self.refusals - since, len(self.reasons))
        recent = self.reasons[len(self.reasons) - n:] if n > 0 else []
        return next((r for r in recent if needs_a_person(r)), None)

    def reported(self) -> bool:
        """Whether it has said enough to judge: SYS_STATUS and, for a mode that needs a
        position, EKF_STATUS_REPORT (ArduCopter's pre-arm bit is for the mode it is in: in
        STABILIZE at boot it is healthy while GUIDED would still refuse 'AHRS: waiting for
        home', so the bit alone does not say the EKF has its origin)."""
        return self.sys_status_seen and (self.prearm_ok is False or self.ekf_flags is not None
                                         or not self.position)

    def waiting_for(self) -> str | None:
        """What the autopilot still lacks to arm, in words, or None when it says it is ready
        (or says nothing: then only an arm attempt tells)."""
        if self.prearm_ok is False:
            return "its pre-arm checks" + (f" ({self.last_refusal})" if self.last_refusal else "")
        f = self.ekf_flags
        if f is not None:
            need = EKF_POSITION if self.position else EKF_ATTITUDE_ONLY
            if f & need != need or (self.position and f & EKF_BAD):
                return "its EKF" + (" (no position estimate yet)" if self.position else " (attitude)")
        return None


#: how many of the autopilot's latest PreArm:/Arm: reasons are weighed (4.7 SITL sent up to 4
#: "Arm: ..." texts for one refused attempt, one per failing check)
RECENT_REASONS = 8
#: wall seconds of waiting without a word from the autopilot before one arm attempt is made to
#: hear its reasons (ArduCopter says a failing pre-arm check every 30 s)
PROBE_AFTER_S = 2.0
#: wall seconds between two arm attempts while the autopilot refuses (ArduPilot repeats its
#: pre-arm reasons every 30 s, and answers an attempt with "Arm: <reason>" at once)
RETRY_S = 2.0
#: the messages whose rates we ask for while waiting (2 Hz: their state, not their stream)
HEALTH_RATES = {"SYS_STATUS": 2.0, "EKF_STATUS_REPORT": 2.0}
#: wall seconds to wait for a first SYS_STATUS and EKF_STATUS_REPORT (:meth:`Readiness.reported`)
#: before the first arm attempt; an autopilot that sends neither is simply asked
FIRST_STATUS_WAIT_S = 1.5


def arm_refusal_words(code: str, reason: str | None, no_reason_text: str = "") -> str:
    """An arming refusal in words: the ack's ``code`` and the autopilot's ``reason`` (its
    STATUSTEXT), or where none came the dialect's ``no_reason_text`` (where to read it)."""
    if reason:
        return f"{code}: {reason}"
    return f"{code}; {no_reason_text}" if no_reason_text else code


def arm_when_ready(session, mode: str, timeout_s: float, clock=None, set_mode=None) -> None:
    """Put the vehicle in ``mode`` and arm it, waiting for the autopilot's readiness and
    trying again while it refuses for a reason that clears by itself, up to ``timeout_s``
    wall seconds; a refusal that needs a person ends it at once. Raises RequestError (exit 4)
    with the autopilot's own reason.

    ``session`` provides: ``link``, ``readiness`` (:class:`Readiness`), ``dispatch(msg)``,
    ``pump_once()``, ``event(text)``, ``_hb_count``, ``_armed_since(hb_count, wait_s)``,
    ``ap_armed``, ``ap_mode``. ``set_mode(mode) -> bool`` asks for the mode (the session's
    autopilot dialect; default ArduCopter's numbers)."""
    import time

    from mavobs.mavlink import requests as rq

    now = clock or time.monotonic
    ask_mode = set_mode or (lambda m: rq.set_mode(session.link, m, on_other=session.dispatch))
    deadline = now() + timeout_s
    rd: Readiness = session.readiness
    rq.send_message_intervals(session.link, HEALTH_RATES)
    said_wait = None
    said_refusal = None
    mode_hb = None           # HEARTBEATs counted when the mode was accepted (asked once even
                             # when the HEARTBEAT already shows it)

    def left() -> float:
        return deadline - now()

    def pump_for(seconds: float, until_not_ready: bool = False) -> None:
        end = now() + seconds
        while now() < end:
            session.pump_once()
            if until_not_ready and rd.waiting_for() is not None:
                return          # it now says what it lacks: wait for that, not the clock

    def set_mode() -> bool:
        """Ask for ``mode`` (once, and again whenever the HEARTBEAT shows another); False while
        it is refused (retried every RETRY_S), raising at the timeout."""
        nonlocal mode_hb, said_refusal
        if mode_hb is not None and (session.ap_mode == mode or session._hb_count <= mode_hb + 1):
            return True         # set, and no HEARTBEAT sent after it has said otherwise
        n_ref = rd.refusals
        if ask_mode(mode):
            mode_hb = session._hb_count
            session.event(f"mode {mode}")
            return True
        reason = rd.last_refusal if rd.refusals != n_ref else None
        if left() <= 0:
            raise rq.RequestError(f"autopilot refused mode {mode} for {timeout_s:g} s"
                                  + (f" ({reason})" if reason else ""))
        if said_refusal != f"mode:{reason}":
            session.event(f"mode {mode} not accepted yet" + (f" ({reason})" if reason else "")
                          + f": trying again every {RETRY_S:g} s")
            said_refusal = f"mode:{reason}"
        pump_for(min(RETRY_S, max(left(), 0.0)))
        return False

    def attempt() -> str | None:
        """One arm request: None once armed, else the refusal in words (raises RequestError
        on one that needs a person)."""
        hb0 = session._hb_count
        n_ref = rd.refusals
        res = rq.arm(session.link, True, on_other=session.dispatch)
        if res is None and session._armed_since(hb0, ARM_HEARTBEAT_WAIT_S):
            # every ack lost (a lossy link, a starved autopilot): its HEARTBEAT decides, as
            # MAVProxy's and QGroundControl's armed flags do
            session.event("arm unanswered, but the autopilot's HEARTBEAT says armed (lost acks)")
            return None
        if res == mavlink2.MAV_RESULT_ACCEPTED:
            return None
        # its reasons come as STATUSTEXTs right after the refusal
        pump_for(min(0.3, max(left(), 0.0)))
        reason = rd.last_refusal if rd.refusals != n_ref else None
        code = "no answer" if res is None else rq.RESULT_TEXT.get(res, str(res))
        person = rd.person_needed(since=n_ref)
        what = arm_refusal_words(code, person or reason,
                            getattr(getattr(session, "dialect", None), "no_reason_text", ""))
        if person:
            raise rq.RequestError(f"autopilot refused to arm ({what}); this does not clear by "
                                  "waiting: it needs a person at the vehicle or its configuration")
        return what

    first = now() + min(FIRST_STATUS_WAIT_S, timeout_s)
    while not rd.reported() and now() < first:
        session.pump_once()
    probed = False
    probe_at = None
    while True:
        # the mode first: ArduCopter's pre-arm bit is for the mode it is in (in STABILIZE at
        # boot it clears about 20 s before GUIDED's), and it takes GUIDED while disarmed
        if not set_mode():
            continue
        why = rd.waiting_for()
        if why is not None:
            if why != said_wait:
                session.event(f"waiting for the autopilot to be ready to arm: {why} "
                              f"(up to {timeout_s:g} s, --arm-timeout)")
                said_wait = why
            if left() <= 0:
                raise rq.RequestError(f"autopilot not ready to arm after {timeout_s:g} s: {why}")
            person = rd.person_needed()
            if person:
                raise rq.RequestError(f"autopilot cannot arm: {person} (this does not "
                                      "clear by waiting: it needs a person at the vehicle or "
                                      "its configuration)")
            if probe_at is None:
                probe_at = now() + PROBE_AFTER_S
            if not probed and rd.refusals == 0 and now() >= probe_at:
                # asked once to hear its reasons now ("Arm: ..." comes with the refusal) rather
                # than at its next PreArm text, up to 30 s away: one that needs a person ends
                # the wait at once
                probed = True
                what = attempt()
                if what is None:
                    return
                session.event(f"asked to arm to hear why it is not ready: {what}")
                continue
            session.pump_once()
            continue
        what = attempt()
        if what is None:
            return
        if left() <= 0:
            raise rq.RequestError(f"autopilot refused to arm for {timeout_s:g} s ({what})")
        if said_refusal != what:
            session.event(f"arming not accepted yet ({what}): trying again every {RETRY_S:g} s "
                          f"for up to {max(left(), 0):.0f} s more")
            said_refusal = what
        pump_for(min(RETRY_S, max(left(), 0.0)), until_not_ready=True)


#: wall seconds to wait for a HEARTBEAT that shows the vehicle armed when no arm ack came
ARM_HEARTBEAT_WAIT_S = 2.5
