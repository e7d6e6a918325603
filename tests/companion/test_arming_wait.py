"""Arming a real ArduCopter just after boot: the companion waits for its readiness (SYS_STATUS's
pre-arm bit, EKF_STATUS_REPORT) and tries again while it refuses for a reason that clears by
itself, and stops at once on one that needs a person. A scripted ArduCopter on the in-memory
link (pymavlink-framed messages, a serving thread); no sockets."""

import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion import arming
from mavobs.companion.arming import Readiness, arm_when_ready, needs_a_person, refusal_text
from mavobs.mavlink import requests as rq
from mavobs.mavlink.link import memory_link

from .fake_autopilot import FakeAutopilot

PREARM = mavlink2.MAV_SYS_STATUS_PREARM_CHECK


class BootingCopter(FakeAutopilot):
    """Refuses to arm ("Arm: <why>", MAV_RESULT_FAILED) until ``ready_s`` wall seconds after
    it started and ``ready_after`` arm attempts, its SYS_STATUS pre-arm bit unhealthy until
    then (``report_bit``), PreArm texts meanwhile."""

    def __init__(self, conn, ready_after=0, ready_s=0.0, why="AHRS: waiting for home",
                 report_bit=True, refuse_mode=0, bit_healthy=False, ekf_from=None,
                 periodic_text=True):
        super().__init__(conn)
        self.periodic_text = periodic_text   # "PreArm: <why>" every periodic() (ArduCopter: 30 s)
        self.bit_healthy = bit_healthy       # the bit healthy even before it can arm in GUIDED
        self.ekf_from = ekf_from             # EKF_STATUS_REPORT from this periodic() call on
        self.n_periodic = 0
        self.ready_after = ready_after
        self.ready_at = time.monotonic() + ready_s
        self.why = why
        self.report_bit = report_bit
        self.refuse_mode = refuse_mode       # GUIDED refused this many times first
        self.arm_tries = 0
        self.mode_tries = 0

    @property
    def ready(self):
        return self.arm_tries >= self.ready_after and time.monotonic() >= self.ready_at

    def periodic(self):
        self.heartbeat()
        present = PREARM if self.report_bit else 0
        health = PREARM if (self.report_bit and (self.ready or self.bit_healthy)) else 0
        self.mav.sys_status_send(present, present, health, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        self.n_periodic += 1
        if self.ekf_from is not None and self.n_periodic >= self.ekf_from:
            flags = 0x33f if self.ready else 0xa7       # ArduCopter 4.x: with / without origin
            self.mav.ekf_status_report_send(flags, 0, 0, 0, 0, 0)
        if not self.ready and self.periodic_text:
            self.mav.statustext_send(mavlink2.MAV_SEVERITY_CRITICAL, f"PreArm: {self.whys[0]}".encode())

    @property
    def whys(self):
        return self.why if isinstance(self.why, list) else [self.why]

    def service(self):
        while True:
            m = self.conn.recv_msg()
            if m is None:
                return
            if m.get_type() == "COMMAND_LONG" and m.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM \
                    and m.param1 > 0.5:
                self.received.append(m)
                self.arm_tries += 1
                if self.arm_tries <= self.ready_after or time.monotonic() < self.ready_at:
                    self.mav.command_ack_send(m.command, mavlink2.MAV_RESULT_FAILED)
                    for why in self.whys:          # one text per failing check, as ArduCopter
                        self.mav.statustext_send(mavlink2.MAV_SEVERITY_CRITICAL, f"Arm: {why}".encode())
                    continue
                self.armed = True
                self.mav.command_ack_send(m.command, mavlink2.MAV_RESULT_ACCEPTED)
                continue
            if m.get_type() == "COMMAND_LONG" and m.command == mavlink2.MAV_CMD_DO_SET_MODE:
                self.received.append(m)
                self.mode_tries += 1
                if self.mode_tries <= self.refuse_mode:
                    self.mav.command_ack_send(m.command, mavlink2.MAV_RESULT_FAILED)
                    self.mav.statustext_send(mavlink2.MAV_SEVERITY_WARNING, b"Mode change failed")
                    continue
                self.mode = int(m.param2)
                self.mav.command_ack_send(m.command, mavlink2.MAV_RESULT_ACCEPTED)
                continue
            self.received.append(m)      # (interval requests: not acknowledged, not awaited)


class FakeSession:
    """What arm_when_ready uses of a Session: the link, readiness, dispatch, pump, events."""

    def __init__(self, link):
        self.link = link
        self.readiness = Readiness(position=True)
        self.events = []
        self._hb_count = 0
        self.ap_armed = False
        self.ap_mode = None

    def event(self, text):
        self.events.append(text)

    def dispatch(self, msg):
        t = msg.get_type()
        self.readiness.feed(msg)
        if t == "HEARTBEAT":
            self._hb_count += 1
            self.ap_armed = rq.is_armed(msg)
            self.ap_mode = rq.mode_name(msg)

    def pump_once(self, timeout_s=0.02):
        msg = self.link.recv(timeout_s=timeout_s)
        if msg is not None:
            self.dispatch(msg)

    def _armed_since(self, hb, wait_s):
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            if self._hb_count > hb and self.ap_armed:
                return True
            self.pump_once()
        return False


@pytest.fixture
def copter(monkeypatch):
    monkeypatch.setattr(arming, "RETRY_S", 0.1)
    made = []

    def make(**kw):
        link, conn = memory_link()
        ap = BootingCopter(conn, **kw)
        stop = threading.Event()

        def serve():
            n = 0
            while not stop.is_set():
                ap.service()
                if n % 20 == 0:
                    ap.periodic()          # ~ every 20 ms: HEARTBEAT, SYS_STATUS, PreArm
                n += 1
                stop.wait(0.001)
        ap.heartbeat()
        link.wait_heartbeat(timeout_s=1.0)
        th = threading.Thread(target=serve, daemon=True)
        th.start()
        made.append((stop, th))
        return FakeSession(link), ap
    yield make
    for stop, th in made:
        stop.set()
        th.join(2)


def test_arms_once_the_autopilot_is_ready_after_refusals_that_clear(copter):
    s, ap = copter(ready_s=1.5)
    arm_when_ready(s, "GUIDED", timeout_s=20.0)
    assert ap.armed and ap.mode == rq.COPTER_MODES["GUIDED"]
    assert ap.arm_tries == 1          # asked once it said it was ready
    ev = " | ".join(s.events)
    assert "waiting for the autopilot to be ready to arm: its pre-arm checks" in ev
    assert "AHRS: waiting for home" in ev


def test_without_the_prearm_bit_refusals_are_retried(copter):
    """An autopilot that reports no pre-arm bit: every refusal is retried until it arms."""
    s, ap = copter(ready_after=4, report_bit=False)
    arm_when_ready(s, "GUIDED", timeout_s=20.0)
    assert ap.armed and ap.arm_tries == 5
    assert any("arming not accepted yet (FAILED: AHRS: waiting for home): trying again" in e
               for e in s.events), s.events


def test_the_ekf_report_is_awaited_where_the_prearm_bit_is_for_another_mode(copter):
    """ArduCopter at boot is in STABILIZE, where its pre-arm bit is healthy while GUIDED still
    refuses ('AHRS: waiting for home'): its EKF_STATUS_REPORT, coming a little after its first
    SYS_STATUS, says the EKF has no origin yet, and the companion waits for it rather than ask."""
    s, ap = copter(ready_s=1.0, bit_healthy=True, ekf_from=10)
    arm_when_ready(s, "GUIDED", timeout_s=20.0)
    assert ap.armed and ap.arm_tries == 1, s.events
    assert any("its EKF (no position estimate yet)" in e for e in s.events), s.events


def test_after_a_refusal_it_arms_once_the_autopilot_says_it_is_ready(copter, monkeypatch):
    """Asked before it said anything (no report within the first wait), refused, and then its
    reports say what it lacks: the companion arms once they say ready, not a retry period later."""
    monkeypatch.setattr(arming, "RETRY_S", 30.0)
    monkeypatch.setattr(arming, "FIRST_STATUS_WAIT_S", 0.0)
    s, ap = copter(ready_s=1.0, report_bit=False, ekf_from=25, periodic_text=False)
    t0 = time.monotonic()
    arm_when_ready(s, "GUIDED", timeout_s=60.0)
    took = time.monotonic() - t0
    assert ap.armed and ap.arm_tries == 2, s.events
    assert took < 15.0, took            # not the 30 s retry period


def test_the_mode_is_set_before_the_wait_and_the_first_attempt(copter):
    """ArduCopter's pre-arm bit is for the mode it is in: GUIDED is asked for first."""
    s, ap = copter(ready_s=1.0)
    arm_when_ready(s, "GUIDED", timeout_s=20.0)
    cmds = [m.command for m in ap.received if m.get_type() == "COMMAND_LONG" and m.command in
            (mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM)]
    assert cmds == [mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM], cmds
    assert sum(1 for e in s.events if e == "mode GUIDED") == 1, s.events


def test_a_reason_that_needs_a_person_is_heard_at_once_among_several(copter):
    """Not ready, and its periodic PreArm text not due (ArduCopter repeats it every 30 s): one
    attempt hears every failing check ("Arm: ..." each, the RC's not last) and ends at once."""
    s, ap = copter(ready_s=10**6, why=["RC not found", "Need Position Estimate"], periodic_text=False)
    t0 = time.monotonic()
    with pytest.raises(rq.RequestError, match="RC not found.*needs a person"):
        arm_when_ready(s, "GUIDED", timeout_s=60.0)
    assert time.monotonic() - t0 < 10.0 and ap.arm_tries == 1 and not ap.armed


def test_a_refused_mode_is_tried_again(copter):
    s, ap = copter(ready_after=0, refuse_mode=2)
    arm_when_ready(s, "GUIDED", timeout_s=20.0)
    assert ap.armed and ap.mode_tries == 3


def test_a_refusal_that_needs_a_person_ends_at_once(copter):
    s, ap = copter(ready_s=10**6, why="Hardware safety switch", report_bit=False)
    t0 = time.monotonic()
    with pytest.raises(rq.RequestError, match="Hardware safety switch.*needs a person"):
        arm_when_ready(s, "GUIDED", timeout_s=60.0)
    assert time.monotonic() - t0 < 10.0 and not ap.armed


def test_not_ready_in_time_names_what_it_waited_for(copter):
    s, ap = copter(ready_s=10**6, why="EKF3 waiting for GPS config data")
    with pytest.raises(rq.RequestError, match="not ready to arm after 1 s.*GPS config"):
        arm_when_ready(s, "GUIDED", timeout_s=1.0)
    assert not ap.armed and ap.arm_tries == 0          # never asked while it said not ready


@pytest.mark.parametrize("text, person", [
    ("PreArm: Hardware safety switch", True), ("PreArm: Radio failsafe on", True),
    ("PreArm: 3D Accel calibration needed", True), ("Arm: Throttle too high", True),
    ("PreArm: Motors: Check frame class and type", True),
    ("PreArm: AHRS: waiting for home", False), ("Arm: Accels inconsistent", False),
    ("PreArm: EKF3 waiting for GPS config data", False), ("PreArm: GPS 1: Bad fix", False),
    ("PreArm: Need Position Estimate", False),
])
def test_refusals_that_need_a_person(text, person):
    assert needs_a_person(refusal_text(text)) is person


def test_ekf_flags_without_a_position_are_not_ready():
    r = Readiness(position=True)
    msg = mavlink2.MAVLink_ekf_status_report_message(mavlink2.EKF_ATTITUDE | mavlink2.EKF_CONST_POS_MODE,
                                                     0, 0, 0, 0, 0)
    r.feed(msg)
    assert "no position estimate" in r.waiting_for()
    r.feed(mavlink2.MAVLink_ekf_status_report_message(0x33f, 0, 0, 0, 0, 0))
    assert r.waiting_for() is None
    nogps = Readiness(position=False)
    nogps.feed(msg)
    assert nogps.waiting_for() is None


def test_a_refusal_without_a_statustext_says_where_its_reason_is():
    """PX4 sends STATUSTEXT to ground-station links only (docs/px4_sitl_check.md): its arming
    refusals reach the companion as an ack code alone, and the message says where to look."""
    from mavobs.companion.arming import arm_refusal_words
    from mavobs.companion.dialects.ardupilot import ArduCopterGuided
    from mavobs.companion.dialects.px4 import PX4Offboard
    px4, apm = PX4Offboard().no_reason_text, ArduCopterGuided().no_reason_text
    assert arm_refusal_words("TEMPORARILY_REJECTED", None, px4) == (
        "TEMPORARILY_REJECTED; PX4 sends its reasons to ground stations only: QGroundControl "
        "on its GCS link shows them")
    assert arm_refusal_words("TEMPORARILY_REJECTED", "Arm: Need Position Estimate", px4) == \
        "TEMPORARILY_REJECTED: Arm: Need Position Estimate"
    assert arm_refusal_words("FAILED", None, apm) == "FAILED"
