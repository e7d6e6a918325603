"""Requests against a fake autopilot on the in-memory link, and the per-message loop on
pymavlink-built telemetry (no sockets, no clock)."""

import threading

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.loop import CompanionLoop, LoopConfig
from mavobs.companion.mission import MissionRunner, parse_mission
from mavobs.config import ConfigError
from mavobs.controllers import make_controller
from mavobs.mavlink import requests as rq
from mavobs.mavlink.link import memory_link
from mavobs.mavlink.measurement import MeasurementBuilder
from mavobs.mavlink.setpoint import ThrustModel
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer

from .fake_autopilot import FakeAutopilot


@pytest.fixture
def fake():
    link, conn = memory_link()
    ap = FakeAutopilot(conn)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            ap.service()
            stop.wait(0.001)
    ap.heartbeat()
    link.wait_heartbeat(timeout_s=1.0)
    th = threading.Thread(target=serve, daemon=True)
    th.start()
    yield link, ap
    stop.set()
    th.join(2)


def test_message_interval_accepted(fake):
    link, ap = fake
    how = rq.request_telemetry(link, {"ATTITUDE": 100.0, "LOCAL_POSITION_NED": 50.0})
    assert how == ("interval", [])
    assert ap.intervals == {mavlink2.MAVLINK_MSG_ID_ATTITUDE: 10000.0,
                            mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20000.0}


def test_lost_interval_requests_are_resent_until_answered(fake):
    link, ap = fake
    ap.drop_interval = {mavlink2.MAVLINK_MSG_ID_ATTITUDE: 3}      # three lost in a row
    how = rq.request_telemetry(link, {"ATTITUDE": 100.0, "LOCAL_POSITION_NED": 50.0},
                               timeout_s=0.05)
    assert how == ("interval", [])
    assert ap.intervals[mavlink2.MAVLINK_MSG_ID_ATTITUDE] == 10000.0
    assert ap.drop_interval[mavlink2.MAVLINK_MSG_ID_ATTITUDE] == 0


def test_one_unanswered_message_does_not_stop_the_others(fake):
    link, ap = fake
    ap.drop_interval = {mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: -1}   # never answered
    how = rq.request_telemetry(link, {"LOCAL_POSITION_NED": 50.0, "ATTITUDE": 100.0},
                               timeout_s=0.05)
    assert how == ("interval", ["LOCAL_POSITION_NED"])
    assert ap.intervals == {mavlink2.MAVLINK_MSG_ID_ATTITUDE: 10000.0}
    assert not ap.streams                  # no REQUEST_DATA_STREAM: nothing was refused


def test_refused_interval_falls_back_to_data_streams(fake):
    link, ap = fake
    ap.refuse_interval = True
    how = rq.request_telemetry(link, {"ATTITUDE": 100.0, "LOCAL_POSITION_NED": 50.0})
    assert how == ("stream", [])
    import time
    time.sleep(0.05)
    assert ap.streams[mavlink2.MAV_DATA_STREAM_EXTRA1] == 100
    assert ap.streams[mavlink2.MAV_DATA_STREAM_POSITION] == 50


def test_params_read_write_and_restore(fake):
    link, ap = fake
    assert rq.param_read(link, "MOT_THST_HOVER") == pytest.approx(0.39)
    assert rq.param_read(link, "NO_SUCH", timeout_s=0.1, retries=0) is None
    g = rq.ParamGuard(link)
    g.set("GUID_OPTIONS", 8)
    assert ap.params["GUID_OPTIONS"] == 8
    assert g.restore() == [] and ap.params["GUID_OPTIONS"] == 0
    assert rq.set_mode(link, "GUIDED") and ap.mode == 4
    assert rq.arm(link, True) == mavlink2.MAV_RESULT_ACCEPTED and ap.armed


# --- the loop ---------------------------------------------------------------------------
MAV = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(msg):
    return mavlink2.MAVLink(None).decode(bytearray(msg.pack(MAV)))


def frame(t_ms, z_ned=-2.0, roll=0.0):
    return [wire(mavlink2.MAVLink_local_position_ned_message(t_ms, 0.0, 0.0, z_ned, 0, 0, 0)),
            wire(mavlink2.MAVLink_attitude_message(t_ms, roll, 0.0, 0.0, 0, 0, 0))]


def make_loop(observer="hgo", mission="hold@2", events=None):
    veh = load_vehicle("ekbf_smc")
    obs = make_observer(observer, veh)
    ctrl = make_controller("backstepping", veh)
    loop = CompanionLoop(obs, veh, controller=ctrl, mission=MissionRunner(parse_mission(mission)),
                         thrust=ThrustModel(veh.hover_throttle, veh.hover_thrust_n, True),
                         config=LoopConfig(rate_hz=50), builder=MeasurementBuilder(sysid=1),
                         on_event=(events.append if events is not None else None))
    return loop


def test_setpoints_every_20_ms_of_telemetry_time_answering_the_frame():
    loop = make_loop()
    for t in range(1000, 1050, 10):
        for m in frame(t):
            loop.feed(m)
    loop.start_control()
    sent = []
    for t in range(1050, 1550, 10):         # 100 Hz telemetry
        for m in frame(t):
            sp = loop.feed(m)
            if sp is not None:
                sent.append(sp)
    times = [sp.time_boot_ms for sp in sent]
    assert times[0] == 1050 and np.all(np.diff(times) == 20)
    q = np.array([sp.q_ned_frd for sp in sent])
    np.testing.assert_allclose(q[:, 0], 1.0, atol=1e-3)   # hovering where it is: level
    thr = np.array([sp.thrust_norm for sp in sent])
    assert np.all(np.abs(thr - load_vehicle("ekbf_smc").hover_throttle) < 0.05)


def test_a_copy_of_a_frame_not_older_than_the_last_answer_gets_the_last_answer_again():
    # docs/lockstep.md rules 3a, 3b: a lock-stepped autopilot sends the awaited frame again when
    # no answer came: for the frame we answered, ours was lost; for a later one we were not due
    # at, the same answer says "alive, wait on your next frame". The observer does not step twice.
    loop = make_loop()
    for t in range(1000, 1050, 10):
        for m in frame(t):
            loop.feed(m)
    loop.start_control()
    for t in range(1050, 1130, 10):
        for m in frame(t):
            sp = loop.feed(m)
    last = loop.last_sp
    assert last.time_boot_ms == 1110 and sp is None        # 1120 was not a send time
    steps = loop.stats.observer_steps
    again = [loop.feed(m) for m in frame(1120)]             # a copy of the frame not due at
    assert again[0] is None and again[1] is last
    again = [loop.feed(m) for m in frame(1110)]             # older than the newest: dropped
    assert again == [None, None]
    for m in frame(1130):
        sp = loop.feed(m)
    assert sp is not None and sp.time_boot_ms == 1130
    again = [loop.feed(m) for m in frame(1130)]             # a copy of the answered frame
    assert again[0] is None and again[1] is sp
    assert loop.stats.resent_setpoints == 2 and loop.stats.observer_steps == steps + 1


def test_gap_and_divergence_stop_control_then_resume():
    events = []
    loop = make_loop(mission="hold@20", events=events)
    t = 1000
    for _ in range(5):
        for m in frame(t):
            loop.feed(m)
        t += 10
    loop.start_control()
    for _ in range(60):                     # past the 0.5 s settle: the mission runs
        for m in frame(t):
            loop.feed(m)
        t += 10
    assert loop.stats.hover_setpoints == 25 and loop.stats.setpoints == 30
    assert loop.flown_by_us
    t += 3000                               # 3 s without telemetry
    t_gap_end = t
    sent_after = []
    for k in range(200):
        for m in frame(t):
            sp = loop.feed(m)
            if sp is not None:
                sent_after.append((t, sp.type_mask))
        if k == 0:
            # paused for lost telemetry: the autopilot flew it meanwhile (ground contact now
            # is no crash of ours)
            assert loop.paused_until_us is not None and not loop.flown_by_us
        t += 10
    assert any("telemetry gap" in e for e in events)
    assert any("control resumed" in e for e in events)
    # level hover setpoints (no rate feed-forward) while the observer re-converges for
    # resume_after_s, then the controller's again
    hover = [tt for tt, mask in sent_after if mask == 7]
    ctrl = [tt for tt, mask in sent_after if mask == 0]
    # (the frame that ends the gap is answered too: a lock-stepped autopilot waits for it)
    assert hover[0] == t_gap_end and hover[-1] < t_gap_end + 1000 <= ctrl[0]
    # an attitude jump the observer cannot follow: divergence -> fault, reset, no crash
    n0 = loop.stats.observer_faults
    for m in frame(t, roll=2.5):
        loop.feed(m)
    assert loop.stats.observer_faults == n0 + 1
    assert any("diverged" in e for e in events)
    # paused for our own observer fault: we still fly it (hover setpoints); a ground contact
    # now is a crash (a gust test once reported one as 'after a link fault', exit 0)
    assert loop.paused_until_us is not None and loop.flown_by_us


def test_mission_spec_errors_are_config_errors():
    with pytest.raises(ConfigError):
        parse_mission("loop-the-loop")
    with pytest.raises(ConfigError):
        parse_mission("hold@-1")
    ph = parse_mission("helix@15+gust@10")
    assert [p.kind for p in ph] == ["helix", "gust"] and ph[1].gust
    r = MissionRunner(ph)
    r.start(0.0, (1.0, 2.0, 3.0), 0.0)
    np.testing.assert_allclose(r.reference(0.0).pos_m, (1.0, 2.0, 3.0), atol=1e-12)
    end = r.reference(14.999).pos_m
    np.testing.assert_allclose(r.reference(15.5).pos_m, end, atol=1e-2)   # hold where helix ended
    assert r.reference(25.1) is None and r.done


def test_console_outlives_a_stream_that_has_gone_away():
    """`mavobs run ... | head` or a hung-up terminal: writes fail, the flight must not."""
    from mavobs.companion.report import Console

    class Gone:
        def __init__(self):
            self.writes = 0

        def write(self, text):
            self.writes += 1
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    s = Gone()
    c = Console(stream=s)
    c.event("armed")
    c.event("taking off")
    c.status(lambda: "t=1.00s")
    assert c.events == ["armed", "taking off"]
    assert s.writes == 1                      # dropped after the first failure


def test_mission_length_counts_the_leg_to_the_first_waypoint():
    """A waypoint phase flies from where the vehicle is to its first waypoint first (no step
    in the reference); the mission's length, chained as it is flown, counts that leg."""
    from mavobs.trajectories import make_trajectory
    own = make_trajectory("waypoints:square").duration_s
    r = MissionRunner(parse_mission("hold@2+waypoints:square"))
    at_wp1 = r.total_duration_s(start_m=(0.0, 0.0, 2.0))
    far = r.total_duration_s(start_m=(3.0, 0.0, 2.0))
    assert at_wp1 == pytest.approx(2.0 + own, abs=1e-6)     # already there: the file's own length
    assert far > at_wp1 + 1.0
    r.start(0.0, np.array([3.0, 0.0, 2.0]), 0.0)
    assert r.reference(2.0).pos_m == pytest.approx([3.0, 0.0, 2.0])  # the waypoint phase begins here
    assert r.reference(far - 1e-6) is not None and r.reference(far + 1e-6) is None


@pytest.mark.parametrize("spec, total", [("hold@0.2+hold@0.5", 0.7), ("hold@0.3+hold@0.4", 0.7),
                                         ("hold@0.1+hold@4", 4.1), ("hold@27.2+helix@15+gust@14", 56.2)])
def test_mission_length_with_decimal_durations_ends(spec, total):
    """(a + b) - a rounds below b: asking for the next phase's start once never moved on, and
    the length loop span forever with the vehicle in the air (the demo's aligned hold: ~30 %)."""
    r = MissionRunner(parse_mission(spec))
    assert r.total_duration_s((0.0, 0.0, 2.0)) == pytest.approx(total)
    r.start(0.0, np.array([0.0, 0.0, 2.0]), 0.0)
    assert r.reference(total - 1e-6) is not None and r.reference(total) is None


def test_signals_nohup_is_respected_and_a_second_hangup_cannot_abandon_the_landing():
    import os
    import signal

    from mavobs.companion.session import Terminated, terminate_as_interrupt
    old = signal.getsignal(signal.SIGHUP)
    try:
        signal.signal(signal.SIGHUP, signal.SIG_IGN)           # as nohup starts us
        with terminate_as_interrupt():
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
        with terminate_as_interrupt():
            assert signal.getsignal(signal.SIGHUP) not in (signal.SIG_IGN, signal.SIG_DFL)
            with pytest.raises(Terminated) as ei:
                os.kill(os.getpid(), signal.SIGTERM)      # handled before kill() returns
            assert ei.value.exit_code == 143 and ei.value.name == "SIGTERM"
            # terminated once: a hang-up now (the ssh session's second one) is ignored
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_DFL   # put back on exit
    finally:
        signal.signal(signal.SIGHUP, old)
