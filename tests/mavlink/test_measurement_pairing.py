"""Issue 12, defect 1: each ATTITUDE is paired with the position of its own time_boot_ms,
whatever order the messages of a cycle arrive in (ArduCopter 4.x: ATTITUDE first; sim_vehicle's
old order and the 2015 fixture: position first). The builder used to pair an ATTITUDE with the
last position it had: one cycle old in 4.x order, yet marked fresh."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink.measurement import MAX_MISSES, MeasurementBuilder
from mavobs.model import state as S


def _wire(msg):
    buf = msg.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
    return mavlink.MAVLink(None).decode(bytearray(buf))


def att(t_ms):
    return _wire(mavlink.MAVLink_attitude_message(t_ms, 0.01 * (t_ms % 7), 0.0, 0.0, 0.0, 0.0, 0.0))


def x_of(t_ms):
    """North position of the instant t_ms: moving at 2 m/s (a 10 ms cycle moves it 2 cm)."""
    return 2.0 * t_ms / 1000.0


def lpn(t_ms, stamp_ms=None):
    return _wire(mavlink.MAVLink_local_position_ned_message(
        t_ms if stamp_ms is None else stamp_ms, x_of(t_ms), 0.0, -1.0, 2.0, 0.0, 0.0))


def gpi(t_ms):
    lat = int(round((-35.0 + np.degrees(x_of(t_ms) / 6378137.0)) * 1e7))
    return _wire(mavlink.MAVLink_global_position_int_message(t_ms, lat, 1490000000, 585000, 1000, 200, 0, 0, 0))


def run(b, msgs):
    out = []
    for msg in msgs:
        m = b.feed(msg)
        while m is not None:
            out.append(m)
            m = b.take()
    m = b.flush()
    while m is not None:
        out.append(m)
        m = b.take()
    return out


def cycles(order, t0=1000, n=40, dt=10, pos_every=1, lose=()):
    msgs = []
    for k in range(n):
        t = t0 + k * dt
        pos = [lpn(t)] if k % pos_every == 0 and t not in lose else []
        msgs += ([att(t)] + pos) if order == "4.x" else (pos + [att(t)])
    return msgs


@pytest.mark.parametrize("unpaired", ["drop", "emit"])
@pytest.mark.parametrize("order", ["4.x", "position-first"])
def test_the_position_at_t_is_the_position_of_t_in_either_order(order, unpaired):
    ms = run(MeasurementBuilder(sysid=1, unpaired=unpaired), cycles(order))
    assert len(ms) == 40 and [m.t_us for m in ms] == [(1000 + 10 * k) * 1000 for k in range(40)]
    for m in ms[2:]:           # (live: the first cycles teach the position stream's period)
        assert m.values[S.X] == pytest.approx(x_of(m.t_us // 1000), abs=1e-6)
        assert m.pos_t_us == m.t_us and m.fresh[S.POS].all()
        assert m.dt_s == pytest.approx(0.01)


def test_4x_order_old_behaviour_would_be_one_cycle_old():
    """The figure of the defect: in 4.x order the old builder's x lagged by one cycle (2 cm
    here); the attitude of a measurement is its own either way."""
    ms = run(MeasurementBuilder(sysid=1), cycles("4.x"))
    err = [abs(m.values[S.X] - x_of(m.t_us // 1000)) for m in ms[2:]]
    assert max(err) < 1e-6
    assert ms[-1].values[S.PHI] == pytest.approx(0.01 * ((1000 + 39 * 10) % 7), abs=1e-6)


def test_global_position_source_pairs_too():
    b = MeasurementBuilder(sysid=1, position_source="global")
    msgs = []
    for k in range(30):
        t = 2000 + 20 * k
        msgs += [att(t), gpi(t)]
    ms = run(b, msgs)
    assert len(ms) == 30
    assert all(m.pos_t_us == m.t_us for m in ms[2:])
    x0 = x_of(2000)
    for m in ms[2:]:
        assert m.values[S.X] == pytest.approx(x_of(m.t_us // 1000) - x0, abs=0.02)


def test_a_slower_position_stream_is_not_waited_for_between_its_fixes():
    """ATTITUDE at 100 Hz, LOCAL_POSITION_NED at 50 Hz (4.x order): the live builder holds only
    the ATTITUDEs whose position is due, drops none, and the others carry the last fix."""
    b = MeasurementBuilder(sysid=1)
    ms = run(b, cycles("4.x", pos_every=2))
    assert len(ms) == 40 and b.stats.unpaired == 0
    for k, m in enumerate(ms[4:], start=4):
        t = m.t_us // 1000
        want = t if k % 2 == 0 else t - 10
        assert m.pos_t_us == want * 1000 and m.values[S.X] == pytest.approx(x_of(want), abs=1e-6)
        assert m.fresh[S.POS].all() == (k % 2 == 0)


def test_stamp_jitter_within_a_cycle_still_pairs():
    """ArduPilot stamps each message when it sends it: the position of a cycle may say a few
    ms later than its ATTITUDE."""
    rng = np.random.default_rng(3)
    msgs = []
    for k in range(50):
        t = 1000 + 10 * k
        msgs += [att(t), lpn(t, stamp_ms=t + int(rng.integers(0, 4)))]
    b = MeasurementBuilder(sysid=1)
    ms = run(b, msgs)
    assert len(ms) == 50
    for m in ms[2:]:
        assert m.values[S.X] == pytest.approx(x_of(m.t_us // 1000), abs=1e-6)
        assert 0 <= m.pos_t_us - m.t_us <= 3000


def test_a_lost_position_drops_its_attitude_live_and_keeps_it_in_replay():
    lost = {1200, 1300}
    live = MeasurementBuilder(sysid=1)
    ms = run(live, cycles("4.x", lose=lost))
    got = [m.t_us // 1000 for m in ms]
    assert not lost & set(got) and len(got) == 38
    assert live.stats.unpaired_dropped == 2
    after = next(m for m in ms if m.t_us == 1210_000)
    assert after.dt_s == pytest.approx(0.02)       # the observer steps over the dropped frame
    assert all(m.pos_t_us == m.t_us for m in ms[2:])

    replay = MeasurementBuilder(sysid=1, unpaired="emit")
    ms = run(replay, cycles("4.x", lose=lost))
    assert len(ms) == 40
    m = next(m for m in ms if m.t_us == 1200_000)
    assert m.pos_t_us == 1190_000 and not m.fresh[S.POS].any()


def test_a_position_stream_that_stops_is_not_waited_for_forever():
    """After MAX_MISSES held ATTITUDEs whose position never came, live telemetry flows again
    with the last position (not fresh), and pairing resumes when positions do."""
    msgs = cycles("4.x", n=10)
    msgs += [att(1100 + 10 * k) for k in range(10)]
    msgs += cycles("4.x", t0=1200, n=10)
    b = MeasurementBuilder(sysid=1)
    ms = run(b, msgs)
    assert b.stats.unpaired_dropped == MAX_MISSES
    assert len(ms) == 30 - MAX_MISSES
    tail = [m for m in ms if m.t_us >= 1202_000]
    assert tail and all(m.pos_t_us == m.t_us for m in tail)


def test_the_last_attitude_of_a_log_is_kept():
    b = MeasurementBuilder(sysid=1, unpaired="emit")
    ms = run(b, cycles("4.x", n=5)[:-1])    # the log ends before the last position
    assert [m.t_us // 1000 for m in ms] == [1000, 1010, 1020, 1030, 1040]
    assert ms[-1].pos_t_us == 1030_000
