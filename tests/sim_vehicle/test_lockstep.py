"""The lock-step contract (docs/lockstep.md): unit rules of clock.Lockstep, and end to end a
slow client that the emulator waits for, frame by frame, then drops after the timeout."""

import time

import pytest

from sim_vehicle.clock import Lockstep
from sv_helpers import level_quat, send_att, set_interval, set_mode, wait_msg


def test_period_is_the_difference_of_the_last_two_setpoints_clamped():
    ls = Lockstep()
    assert not ls.frame_sent(100)                  # no peer: free-running
    ls.on_setpoint("a", 100)
    assert ls.period_ms() == Lockstep.DEFAULT_PERIOD_MS
    ls.on_setpoint("a", 110)
    assert ls.period_ms() == 10
    ls.on_setpoint("a", 111)
    assert ls.period_ms() == 1                     # clamped to [1, 1000]
    ls.on_setpoint("a", 5000)
    assert ls.period_ms() == 1000


def test_a_repeated_or_late_setpoint_time_leaves_the_period_alone():
    # a duplicated packet or a re-sent answer (docs/lockstep.md rule 3a): once made P = 1 ms
    ls = Lockstep()
    ls.on_setpoint("a", 100)
    ls.on_setpoint("a", 120)
    ls.on_setpoint("a", 120)
    ls.on_setpoint("a", 110)
    assert ls.period_ms() == 20 and ls.sp_ms == [100, 120]
    assert not ls.frame_sent(130) and ls.frame_sent(140)
    ls.on_setpoint("a", 140)
    assert not ls.waiting


def test_waits_on_the_first_frame_at_or_after_last_plus_period_until_answered():
    ls = Lockstep()
    ls.on_setpoint("a", 0)
    ls.on_setpoint("a", 20)
    assert not ls.frame_sent(30)
    assert ls.frame_sent(40) and ls.waiting
    ls.on_setpoint("a", 39)                        # answers an older frame: still waiting
    assert ls.waiting
    ls.on_setpoint("a", 40)
    assert not ls.waiting
    ls.on_setpoint("b", 60)                        # another peer takes over, history restarts
    assert ls.peer == "b" and ls.sp_ms == [60]
    assert ls.frame_sent(80)
    ls.drop()
    assert ls.peer is None and not ls.waiting and not ls.frame_sent(200)


@pytest.mark.e2e
def test_emulator_waits_for_a_slow_client_then_drops_it(udp_sim):
    sim, conn = udp_sim("--lockstep-start-wait", "30")
    assert set_interval(conn, "ATTITUDE", 100) == 0
    assert set_mode(conn, 20) == 0
    send_att(conn, 0, level_quat(), 0.5)          # peer from t = 0, period 20 ms by default
    answered = []
    for _ in range(6):
        m = wait_msg(conn, "ATTITUDE", 10, cond=lambda m: m.time_boot_ms >= (answered[-1] + 20 if answered else 20))
        time.sleep(0.1)                            # a slow companion: 100 ms wall per frame
        # nothing newer than the frame we are answering may have been sent meanwhile
        extra = conn.recv_match(type="ATTITUDE", blocking=False)
        # (a repeat of the frame itself, sent while the emulator waits, is not newer)
        assert extra is None or extra.time_boot_ms <= m.time_boot_ms, \
            (m.time_boot_ms, extra.time_boot_ms, answered)
        send_att(conn, m.time_boot_ms, level_quat(), 0.5)
        answered.append(m.time_boot_ms)
    assert answered == [20, 40, 60, 80, 100, 120]   # every 20 ms frame waited for, none skipped
    # silence: after --lockstep-timeout (1 s wall) the emulator free-runs again
    t0 = time.monotonic()
    m = wait_msg(conn, "ATTITUDE", 20, cond=lambda m: m.time_boot_ms > answered[-1] + 5000)
    assert time.monotonic() - t0 < 10


@pytest.mark.e2e
def test_an_unanswered_frame_is_sent_again_and_the_run_goes_on(udp_sim):
    """A frame lost on its way (a full receive buffer under load) is sent again after 0.2 s of
    waiting (rule 3a); before, the run stalled for the whole timeout and fell out of lock-step.
    The client here "loses" the first copy of every frame it must answer."""
    sim, conn = udp_sim("--lockstep-start-wait", "30", "--lockstep-timeout", "5")
    assert set_interval(conn, "ATTITUDE", 50) == 0
    assert set_mode(conn, 20) == 0
    send_att(conn, 0, level_quat(), 0.5)
    seen: dict[int, int] = {}
    answered = []
    t0 = time.monotonic()
    while len(answered) < 5:
        assert time.monotonic() - t0 < 20, (answered, seen)
        m = wait_msg(conn, "ATTITUDE", 4)
        seen[m.time_boot_ms] = seen.get(m.time_boot_ms, 0) + 1
        due = m.time_boot_ms >= (answered[-1] if answered else 0) + 20
        if due and seen[m.time_boot_ms] == 2:          # answer the copy, never the first
            send_att(conn, m.time_boot_ms, level_quat(), 0.5)
            answered.append(m.time_boot_ms)
    wall = time.monotonic() - t0
    assert answered == [20, 40, 60, 80, 100]
    # each frame waited ~0.2 s for its copy, far from the 5 s timeout that drops the peer
    assert wall < 5 * 1.5, wall
    out, _ = sim.stop()
    assert "dropped, free-running" not in out


def test_a_peer_not_due_at_the_awaited_frame_moves_the_wait_to_the_next_frame():
    # rule 3b: P is 20 ms until two setpoints came; a 30 Hz peer answers every 30 ms
    ls = Lockstep()
    ls.on_setpoint("a", 1000)
    assert ls.frame_sent(1020) and ls.waiting_ms == 1020
    ls.on_setpoint("a", 1000)                       # the copy answered with the last setpoint
    assert ls.repeats == 1 and ls.sp_ms == [1000] and ls.waiting
    ls.step_to_next_frame()
    assert not ls.waiting and ls.frame_sent(1030)   # waits on the very next frame
    ls.on_setpoint("a", 1030)
    assert not ls.waiting and ls.period_ms() == 30
    assert not ls.frame_sent(1050) and ls.frame_sent(1060)


def test_lossy_period_is_the_shortest_recent_interval_so_a_lost_frame_does_not_skip_a_wait():
    # 20 % loss: the frame at 40 was lost, the peer answered 60; taken as P, 40 ms made the sim
    # run past the frame at 80, which the peer answers, and apply that answer late
    plain, lossy = Lockstep(), Lockstep(lossy=True)
    for ls in (plain, lossy):
        for t in (0, 20, 60):
            ls.on_setpoint("a", t)
    assert plain.period_ms() == 40 and not plain.frame_sent(80)
    assert lossy.period_ms() == 20 and lossy.frame_sent(80)


def test_lossy_period_before_two_setpoints_and_after_a_long_gap():
    ls = Lockstep(lossy=True)
    ls.on_setpoint("a", 1000)
    assert ls.period_ms() == Lockstep.DEFAULT_PERIOD_MS
    ls.on_setpoint("a", 1040)                      # the first frame after the first answer lost
    assert ls.period_ms() == 20                    # the default is still a candidate
    ls.on_setpoint("a", 1060)
    ls.on_setpoint("a", 9000)                      # a long gap says nothing of the period
    assert ls.period_ms() == 20
    ls.on_setpoint("a", 9000)                      # a repeat: no interval
    assert ls.intervals_ms == [40, 20, 7940]


def test_lossy_window_forgets_old_intervals():
    ls = Lockstep(lossy=True)
    t = 0
    ls.on_setpoint("a", t)
    ls.step_to_next_frame()                        # a 30 ms peer refuted the 20 ms default
    for _ in range(Lockstep.PERIOD_WINDOW + 1):
        t += 30
        ls.on_setpoint("a", t)
    assert ls.period_ms() == 30
    for _ in range(Lockstep.PERIOD_WINDOW):        # the peer slowed down to 60 ms
        t += 60
        ls.on_setpoint("a", t)
    assert ls.period_ms() == 60


def test_lossy_rule_3b_step_forgets_the_intervals_and_the_default():
    # a 30 Hz peer on 50 Hz frames answers every 40 ms: P = 20 waits on a frame it does not answer
    ls = Lockstep(lossy=True)
    ls.on_setpoint("a", 1000)
    assert ls.frame_sent(1020)
    ls.on_setpoint("a", 1000)                      # its last setpoint again: not due
    ls.step_to_next_frame()
    assert ls.frame_sent(1040)
    ls.on_setpoint("a", 1040)
    assert not ls.waiting and ls.period_ms() == 40
    assert not ls.frame_sent(1060) and ls.frame_sent(1080)
    ls.on_setpoint("b", 0)                         # a new peer starts from the default again
    assert ls.period_ms() == Lockstep.DEFAULT_PERIOD_MS and not ls.default_refuted
