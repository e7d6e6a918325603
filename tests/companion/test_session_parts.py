"""The parts a companion Session is composed of, in-process with a fake clock: the health
watch (stale telemetry, stopped streams told from a link dropout, a lost link, a dead peer),
the take-over watch, the telemetry time counted over reboots, the setpoint stream's length."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.clock import FakeClock
from mavobs.companion.health import LINK_GAP_S, STREAMS_STOPPED_S, Health
from mavobs.companion.publish import SetpointStream
from mavobs.companion.signals import TakenOver
from mavobs.companion.streams import TelemetryStreams
from mavobs.companion.watch import AutopilotWatch
from mavobs.mavlink.link import LinkError


class FakeLink:
    """What the parts read of a link: its URL and the wall seconds since anything arrived
    (on the same fake clock)."""

    url = "memory:test"

    def __init__(self, clock):
        self.clock = clock
        self.last_rx = None

    def rx(self):
        self.last_rx = self.clock.now_s()

    def seconds_since_rx(self):
        return float("inf") if self.last_rx is None else self.clock.now_s() - self.last_rx


class FakeStreams:
    """A TelemetryStreams stand-in that records its re-requests."""

    def __init__(self, asked_hz=50.0):
        self.asked_hz = asked_hz
        self.requesting = False
        self.resent_at = []
        self.clock = None

    def resend(self, link):
        self.resent_at.append(link.clock.now_s())


def _health(monitor=False, link_timeout_s=10.0, stale_s=0.5):
    clock = FakeClock(100.0)
    streams = FakeStreams()
    said = []
    h = Health(clock, streams, said.append, stale_s=stale_s, link_timeout_s=link_timeout_s,
               monitor=monitor)
    return clock, streams, said, h, FakeLink(clock)


def _message(clock, h, link):
    link.rx()
    h.on_message(clock.now_s())


def test_stale_telemetry_is_said_once_while_controlling_and_its_return_too():
    clock, _, said, h, link = _health()
    _message(clock, h, link)
    h.on_measurement()
    clock.advance(0.4)
    h.check(link, controlling=True, hold_text="it holds")
    assert not said
    clock.advance(0.2)
    h.check(link, controlling=True, hold_text="it holds")
    h.check(link, controlling=True, hold_text="it holds")
    assert len(said) == 1 and said[0].startswith("telemetry stale (0.6 s") and "it holds" in said[0]
    clock.advance(0.3)
    _message(clock, h, link)
    h.on_measurement()
    assert said[-1] == "telemetry back after 0.9 s without it"


def test_stale_telemetry_is_not_said_while_not_controlling():
    clock, _, said, h, link = _health()
    _message(clock, h, link)
    h.on_measurement()
    clock.advance(1.0)
    h.check(link, controlling=False, hold_text="-")
    assert not said


def test_stopped_streams_are_asked_for_again_every_threshold_while_heartbeats_arrive():
    clock, streams, said, h, link = _health()
    h.watch_streams = True
    _message(clock, h, link)
    h.on_measurement()
    t0 = clock.now_s()
    for _ in range(int(6.0 / 0.25)):            # HEARTBEATs (and other messages) every 0.25 s
        clock.advance(0.25)
        _message(clock, h, link)
        h.check(link, controlling=True, hold_text="-")
    # asked again once the threshold passed, then every threshold (not on every pass)
    assert [round(t - t0, 2) for t in streams.resent_at] == [2.25, 4.5]
    assert any(s.startswith("no ATTITUDE for 2.2 s") for s in said), said


def test_streams_are_not_watched_before_the_mission_or_the_monitor_starts():
    clock, streams, _, h, link = _health()
    _message(clock, h, link)
    h.on_measurement()
    for _ in range(20):
        clock.advance(0.25)
        _message(clock, h, link)
        h.check(link, controlling=False, hold_text="-")
    assert streams.resent_at == []


def test_a_link_dropout_is_not_stopped_streams_until_the_link_lived_again_for_the_threshold():
    clock, streams, _, h, link = _health()
    h.watch_streams = True
    _message(clock, h, link)
    h.on_measurement()
    clock.advance(LINK_GAP_S + 1.0)              # nothing at all: a dropout
    h.check(link, controlling=True, hold_text="-")
    assert streams.resent_at == []
    t_back = clock.now_s()
    for _ in range(12):                          # it ends with HEARTBEATs, still no ATTITUDE
        _message(clock, h, link)
        h.check(link, controlling=True, hold_text="-")
        clock.advance(0.25)
    assert len(streams.resent_at) == 1
    assert streams.resent_at[0] - t_back > STREAMS_STOPPED_S


def test_a_silent_link_is_lost_after_link_timeout():
    clock, _, _, h, link = _health(link_timeout_s=3.0)
    _message(clock, h, link)
    clock.advance(2.9)
    h.check(link, controlling=True, hold_text="-")
    assert not h.link_lost
    clock.advance(0.2)
    with pytest.raises(LinkError, match="nothing received on memory:test for 3 s"):
        h.check(link, controlling=True, hold_text="-")
    assert h.link_lost


def test_a_dead_peer_is_named_once_the_link_is_quiet():
    clock, _, _, h, link = _health()
    _message(clock, h, link)
    clock.advance(0.4)
    h.check(link, controlling=False, hold_text="-", peer_alive=lambda: False)   # not quiet yet
    clock.advance(0.2)
    with pytest.raises(LinkError, match="has exited"):
        h.check(link, controlling=False, hold_text="-", peer_alive=lambda: False)
    assert h.link_lost


def test_a_monitor_gives_up_on_stopped_streams_a_flight_does_not():
    for monitor in (True, False):
        clock, streams, _, h, link = _health(monitor=monitor, link_timeout_s=4.0)
        h.watch_streams = True
        _message(clock, h, link)
        h.on_measurement()
        err = None
        try:
            for _ in range(40):
                clock.advance(0.25)
                _message(clock, h, link)
                h.check(link, controlling=not monitor, hold_text="-")
        except LinkError as exc:
            err = exc
        if monitor:
            assert err is not None and "telemetry lost" in str(err) and not h.link_lost
        else:
            assert err is None and len(streams.resent_at) >= 3


class FakeLoop:
    def __init__(self):
        self.last_meas = None
        self.stopped = 0

    def stop_control(self):
        self.stopped += 1


class FakeDialect:
    land_mode = "LAND"


def _hb(mode_number, armed):
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0, mode_number, 4, 3)


GUIDED, LOITER, LAND = 4, 5, 9


def test_the_watch_arms_on_our_mode_then_a_mode_change_is_a_take_over():
    w, loop, d = AutopilotWatch(), FakeLoop(), FakeDialect()
    w.on_heartbeat(_hb(GUIDED, False), loop, d)            # not watching: state only
    assert (w.mode, w.armed, w.hb_count) == ("GUIDED", False, 1)
    w.our_modes = frozenset({"GUIDED"})
    w.state = "waiting"
    w.on_heartbeat(_hb(GUIDED, False), loop, d)
    assert w.state == "waiting"
    w.on_heartbeat(_hb(GUIDED, True), loop, d)
    assert w.state == "armed"
    w.on_heartbeat(_hb(GUIDED, True), loop, d)
    with pytest.raises(TakenOver, match=r"pilot took over \(mode LOITER\)"):
        w.on_heartbeat(_hb(LOITER, True), loop, d)
    assert w.state is None and loop.stopped == 1


def test_a_disarm_we_did_not_send_is_a_take_over():
    w, loop, d = AutopilotWatch(), FakeLoop(), FakeDialect()
    w.our_modes, w.state = frozenset({"GUIDED"}), "armed"
    with pytest.raises(TakenOver, match="disarmed mid-flight, not by us"):
        w.on_heartbeat(_hb(GUIDED, False), loop, d)
    assert w.disarmed_since(0)


def test_while_landing_our_mode_and_land_are_ours_another_armed_mode_is_a_pilots():
    w, loop, d = AutopilotWatch(), FakeLoop(), FakeDialect()
    w.our_modes, w.state = frozenset({"GUIDED"}), "land"
    w.on_heartbeat(_hb(GUIDED, True), loop, d)      # sent just before our LAND
    w.on_heartbeat(_hb(LAND, True), loop, d)
    w.on_heartbeat(_hb(LAND, False), loop, d)
    assert w.state == "land"
    with pytest.raises(TakenOver, match="during our landing"):
        w.on_heartbeat(_hb(LOITER, True), loop, d)
    assert loop.stopped == 0                        # no setpoints to stop while landing


def test_telemetry_time_is_counted_across_a_reboot():
    s = TelemetryStreams(50.0, control=False, say=lambda t: None, signing_hint=lambda: None)
    s.start_count(1_000_000)
    s.on_segment(None, 0, 1_000_000)
    s.on_segment(None, 0, 3_000_000)
    assert s.counted_us() == 2_000_000
    s.on_segment(None, 1, 100_000)               # time_boot_ms went back: a new segment
    assert s.counted_us() == 2_000_000
    s.on_segment(None, 1, 1_100_000)
    assert s.counted_us() == 3_000_000


class _Sp:
    def __init__(self, ms):
        self.time_boot_ms = ms


def test_the_setpoint_stream_lasts_no_longer_than_the_wall_clock_allowed(monkeypatch):
    from mavobs.companion import publish
    monkeypatch.setattr(publish, "send_setpoint", lambda link, sp: None)
    clock = FakeClock(5.0)
    st = SetpointStream(clock)
    assert st.streamed_s() == 0.0
    for ms in range(1000, 3001, 20):             # 2 s of autopilot time answered at once
        st.send(None, _Sp(ms))
    clock.advance(0.1)
    assert st.n == 101 and st.streamed_s() == pytest.approx(0.1)
    clock.advance(5.0)
    assert st.streamed_s() == pytest.approx(2.0)
    st.reset()
    assert st.n == 0 and st.streamed_s() == 0.0


def test_a_held_attitude_waits_four_times_the_longest_recent_pairing_within_bounds():
    from mavobs.companion.pairing import PAIR_WAIT_MAX_S, PAIR_WAIT_MIN_S, PAIR_WAIT_S, PairWait
    clock = FakeClock(10.0)
    p = PairWait()
    assert p.remaining_s(clock) == 0.0 and p.wait_s() == PAIR_WAIT_S
    p.update(1_000, False, clock.now_s())            # the builder holds the ATTITUDE at t_us 1000
    clock.advance(0.01)
    assert p.remaining_s(clock) == pytest.approx(PAIR_WAIT_S - 0.01)
    p.update(None, True, clock.now_s())              # its position came 10 ms later
    assert p.held is None and p.wait_s() == pytest.approx(0.04)
    p.update(2_000, False, clock.now_s())
    p.update(None, False, clock.now_s())             # answered without it: not a pairing delay
    assert p.wait_s() == pytest.approx(0.04)
    p.update(3_000, False, clock.now_s())
    clock.advance(0.001)
    p.update(None, True, clock.now_s())
    assert p.wait_s() == pytest.approx(0.04)         # the longest of the recent ones
    p2 = PairWait()
    p2.update(1, False, 0.0)
    p2.update(None, True, 0.001)
    assert p2.wait_s() == PAIR_WAIT_MIN_S
    p2.update(2, False, 0.0)
    p2.update(None, True, 0.5)
    assert p2.wait_s() == PAIR_WAIT_MAX_S


class FakePX4:
    land_mode = "AUTO.LAND"
    name = "PX4 OFFBOARD"
    stream_loss_s = 1.0
    stream_loss_param = "COM_OF_LOSS_T"
    stream_loss_text = "PX4's offboard-loss failsafe"


def _px4_hb(main, armed):
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
        (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0) | 1, main << 16, 4, 3)


def test_a_silence_longer_than_com_of_loss_t_is_the_failsafes_not_a_pilots():
    """PX4 (docs/px4_sitl_check.md): the stream stopped for COM_OF_LOSS_T, it falls back to
    Position and re-enters OFFBOARD on the next setpoint. Its HEARTBEAT read after our silence
    names the failsafe; a mode change while we stream is a pilot's."""
    w, loop, d = AutopilotWatch(), FakeLoop(), FakePX4()
    w.our_modes, w.state = frozenset({"OFFBOARD"}), "armed"
    w.on_heartbeat(_px4_hb(6, True), loop, d, silent_s=0.02)
    with pytest.raises(TakenOver, match=r"no setpoint sent for 3\.0 s .*COM_OF_LOSS_T 1 s: "
                       r"PX4's offboard-loss failsafe has the vehicle \(mode POSCTL\)"):
        w.on_heartbeat(_px4_hb(3, True), loop, d, silent_s=3.0)
    assert w.state is None and loop.stopped == 1
    w.state = "armed"
    with pytest.raises(TakenOver, match=r"pilot took over \(mode POSCTL\)"):
        w.on_heartbeat(_px4_hb(3, True), loop, d, silent_s=0.02)


def test_the_session_sends_no_setpoint_after_a_silence_longer_than_com_of_loss_t(monkeypatch):
    """The backlog a stalled companion answers when it runs again: its first setpoint after a
    silence over COM_OF_LOSS_T in OFFBOARD is not sent (PX4 would re-enter OFFBOARD on it)."""
    from mavobs.companion import publish
    from mavobs.companion.session import Session
    sent = []
    monkeypatch.setattr(publish, "send_setpoint", lambda link, sp: sent.append(sp.time_boot_ms))
    clock = FakeClock(10.0)
    s = Session.__new__(Session)                  # only the parts _after_feed touches
    s.dialect, s.watch, s.loop = FakePX4(), AutopilotWatch(), FakeLoop()
    s.dialect.control_modes = frozenset({"OFFBOARD"})
    s.watch.our_modes, s.watch.state, s.watch.mode, s.watch.armed = (
        frozenset({"OFFBOARD"}), "armed", "OFFBOARD", True)
    s.setpoints = SetpointStream(clock)
    s.link = None

    class _Rate:
        def add(self, t):
            pass
    s.sp_rate = _Rate()
    s.loop.stats = type("St", (), {"measurements": 0})()
    for ms in (1000, 1020, 1040):
        s._after_feed(_Sp(ms), 0)
        clock.advance(0.02)
    clock.advance(3.0)                            # SIGSTOP, SIGCONT
    with pytest.raises(TakenOver, match="no setpoint sent for 3.0 s"):
        s._after_feed(_Sp(1060), 0)
    assert sent == [1000, 1020, 1040] and s.loop.stopped == 1


def test_the_silence_counts_from_the_send_not_from_a_stop_at_its_return(monkeypatch):
    """A process stopped as its send returns (a SIGSTOP takes effect at the syscall's exit) is
    thawed with the send done: the silence before its next setpoint counts from the send."""
    from mavobs.companion import publish
    clock = FakeClock(100.0)
    monkeypatch.setattr(publish, "send_setpoint", lambda link, sp: clock.advance(3.0))
    st = SetpointStream(clock)
    st.send(None, _Sp(1000))                     # stopped for 3 s as the send returned
    assert st.silent_s() == pytest.approx(3.0)
