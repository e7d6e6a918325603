"""Pairing by time: each ATTITUDE is measured with the position of its own time_boot_ms,
whichever comes first (ArduCopter 4.x sends ATTITUDE first; sim_vehicle's old order sends the
position first). Messages are built and decoded by pymavlink."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink.measurement import LOCAL_SPAN_MIN_MS, MAX_MISSES, RATE_WINDOW_MS, MeasurementBuilder
from mavobs.model import state as S


def _wire(msg):
    buf = msg.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
    return mavlink.MAVLink(None).decode(bytearray(buf))


def att(t_ms):
    return _wire(mavlink.MAVLink_attitude_message(t_ms, 0.01, 0.02, 0.3, 0.0, 0.0, 0.0))


def lpn(t_ms):
    """A vehicle flying north at 2 m/s: x = 2 t (NED north), so each instant's position differs."""
    return _wire(mavlink.MAVLink_local_position_ned_message(t_ms, 2.0 * t_ms / 1000.0, 0.0, -5.0,
                                                             2.0, 0.0, 0.0))


def cycles(times_ms, order, jitter_ms=None, drop_pos=()):
    """One cycle's messages per time: 'att-first' (ArduCopter 4.x) or 'pos-first'; the
    position's stamp ``jitter_ms[i]`` ms after the ATTITUDE's; positions of the cycles in
    ``drop_pos`` lost."""
    out = []
    for i, t in enumerate(times_ms):
        pos = [] if i in drop_pos else [lpn(t + (jitter_ms[i] if jitter_ms is not None else 0))]
        out += [att(t)] + pos if order == "att-first" else pos + [att(t)]
    return out


def run(msgs, **kw):
    b = MeasurementBuilder(sysid=1, compid=1, position_source="local", **kw)
    ms = []
    for m in msgs:
        r = b.feed(m)
        if r is not None:
            ms.append(r)
    r = b.flush()
    if r is not None:
        ms.append(r)
    return b, ms


def north_m(m):
    return m.values[S.X]      # model NWU: x north


@pytest.mark.parametrize("hold", ["always", "auto"])
def test_attitude_first_at_4_hz_is_paired_with_its_own_instants_position(hold):
    times = list(range(1000, 11000, 250))
    b, ms = run(cycles(times, "att-first"), hold=hold)
    assert [m.t_us for m in ms] == [t * 1000 for t in times]     # one per ATTITUDE, in order
    start = 0 if hold == "always" else 1     # auto learns the order on the first cycle
    for m in ms[start:]:
        assert m.pos_t_us == m.t_us
        assert north_m(m) == pytest.approx(2.0 * m.t_us * 1e-6)
        assert m.fresh[S.X]
    # without pairing the position is one cycle (250 ms, 0.5 m here) old
    _, old = run(cycles(times, "att-first"), hold="never")
    assert north_m(old[5]) == pytest.approx(2.0 * (old[5].t_us * 1e-6 - 0.25))


@pytest.mark.parametrize("hold", ["always", "auto"])
def test_position_first_order_is_unchanged(hold):
    times = list(range(1000, 5000, 10))
    _, ms = run(cycles(times, "pos-first"), hold=hold)
    _, old = run(cycles(times, "pos-first"), hold="never")
    assert len(ms) == len(old) == len(times)
    for a, o in zip(ms, old):
        assert a.t_us == o.t_us and a.pos_t_us == a.t_us and np.array_equal(a.values, o.values)


def test_auto_holds_with_stamp_jitter_and_through_a_rate_change():
    """4 Hz set-up, then 100 Hz (a companion's rate request), positions stamped 0-3 ms after
    their ATTITUDE: paired again within two frames of the change."""
    rng = np.random.default_rng(7)
    times = list(range(1000, 6000, 250)) + list(range(6000, 8000, 10))
    jit = rng.integers(0, 4, size=len(times))
    _, ms = run(cycles(times, "att-first", jitter_ms=jit), hold="auto")
    assert len(ms) == len(times)
    i100 = times.index(6000)
    for k, m in enumerate(ms[1:], start=1):
        if k in (i100, i100 + 1):
            continue
        assert 0 <= m.pos_t_us - m.t_us <= 3000, (k, m.t_us, m.pos_t_us)


@pytest.mark.parametrize("hold", ["always", "auto"])
def test_a_lost_position_releases_its_attitude_with_the_previous_one(hold):
    times = list(range(1000, 3000, 10))
    lost = {50, 51, 120}
    b, ms = run(cycles(times, "att-first", drop_pos=lost), hold=hold)
    assert [m.t_us for m in ms] == [t * 1000 for t in times]
    for i in lost:
        m = ms[i]
        assert m.pos_t_us < m.t_us and not m.fresh[S.X]
    assert ms[52].pos_t_us == ms[52].t_us and ms[121].pos_t_us == ms[121].t_us
    assert b.stats.unpaired >= len(lost)


def test_auto_stops_holding_when_positions_stop_and_resumes_when_they_come_back():
    """A position stream that stops (an EKF that lost its origin): after MAX_MISSES held
    ATTITUDEs in a row released unpaired, none is held (no added latency live); every
    ATTITUDE still gives one measurement, in order."""
    times = list(range(1000, 4000, 10))
    gone = set(range(100, 200))
    b = MeasurementBuilder(sysid=1, compid=1, position_source="local", hold="auto")
    immediate, got = [], []
    for msg in cycles(times, "att-first", drop_pos=gone):
        r = b.feed(msg)
        extra = b.take()
        got += [m.t_us for m in (r, extra) if m is not None]
        if msg.get_type() == "ATTITUDE":
            now = msg.time_boot_ms * 1000
            immediate.append(now in (r.t_us if r else None, extra.t_us if extra else None))
    assert got == sorted(got) and len(set(got)) == len(got)
    assert all(immediate[100 + MAX_MISSES + 1:200])   # no longer held while the positions are gone
    assert not any(immediate[210:])                   # held (and paired) again once they are back


def test_slower_position_stream_pairs_when_due_and_adds_no_hold_otherwise():
    """ATTITUDE 10 Hz, positions 2 Hz in 4.x order: auto holds only the ATTITUDEs that have
    a position of their instant coming."""
    times = list(range(1000, 11000, 100))
    msgs = []
    for t in times:
        msgs.append(att(t))
        if t % 500 == 0:
            msgs.append(lpn(t))
    b = MeasurementBuilder(sysid=1, compid=1, position_source="local", hold="auto")
    late = 0
    for msg in msgs:
        r = b.feed(msg)
        if msg.get_type() == "ATTITUDE":
            if r is None:
                late += 1
        elif r is not None:
            assert r.pos_t_us == r.t_us
    assert late <= len(times) // 5 + 1     # only the due ones (one in five) waited
    assert b.stats.paired >= len(times) // 5 - 4    # (until its period is learnt)


def test_a_reboot_while_held_emits_the_old_clocks_attitude_in_its_segment():
    msgs = cycles(list(range(60000, 61000, 250)), "att-first")[:-1]   # last position lost
    msgs += cycles(list(range(100, 1100, 250)), "att-first")
    _, ms = run(msgs, hold="always")
    assert [m.segment for m in ms] == [0] * 4 + [1] * 4
    assert ms[3].t_us == 60_750_000 and ms[3].pos_t_us == 60_500_000
    assert all(m.pos_t_us == m.t_us for m in ms[4:])


# --- the position source in 'auto': recent rates, with hysteresis (issue 12 defect 4) -------
def gpi(t_ms, north_m=0.0):
    lat = int(round((47.0 + north_m / 111_320.0) * 1e7))
    return _wire(mavlink.MAVLink_global_position_int_message(t_ms, lat, 85_000_000, 500_000, 5_000,
                                                             0, 0, 0, 0))


def test_a_local_position_that_starts_late_takes_over_within_the_rate_window():
    """ArduCopter 4.x: GLOBAL_POSITION_INT from boot, LOCAL_POSITION_NED only once the EKF has
    its origin (here 40 s later), both at 10 Hz. Compared on counts since boot, the local
    position was ignored until about 120 s (three times its start); on counts over the last
    10 s, until about 50 s (a live flight armed a few seconds after the origin flew on the
    quantised global fix); compared over its own span, it takes over once it has lasted
    LOCAL_SPAN_MIN_MS. The source switches once."""
    b = MeasurementBuilder(sysid=1, compid=1, position_source="auto", hold="never")
    srcs = []
    for k in range(1500):                         # 150 s at 10 Hz
        t = 1000 + 100 * k
        b.feed(att(t))
        b.feed(gpi(t))
        if t >= 41_000:
            b.feed(lpn(t))
        m = b.feed(att(t + 50))
        srcs.append((t, m.position_source))
    first_local = next(t for t, s in srcs if s == "local")
    assert 41_000 + LOCAL_SPAN_MIN_MS <= first_local <= 41_000 + LOCAL_SPAN_MIN_MS + 500, first_local
    assert all(s == "local" for t, s in srcs if t > first_local)
    changes = sum(1 for (_, a), (_, c) in zip(srcs, srcs[1:]) if a != c)
    assert b.stats.source_switches == changes == 1


def test_rates_jittering_about_the_ratio_do_not_flip_the_source():
    """Global 10 Hz, local alternating 6-7 Hz (ratio 1.4-1.7 about DENSER_RATIO): one switch to
    global and it stays (the old rule on counts flipped back and forth)."""
    rng = np.random.default_rng(3)
    b = MeasurementBuilder(sysid=1, compid=1, position_source="auto", hold="never")
    srcs = []
    for k in range(2000):
        t = 1000 + 100 * k
        b.feed(gpi(t))
        if rng.random() < (0.62 if (k // 50) % 2 else 0.70):
            b.feed(lpn(t + 1))
        srcs.append(b.feed(att(t + 2)).position_source)
    changes = sum(1 for a, c in zip(srcs, srcs[1:]) if a != c)
    assert changes <= 2 and b.stats.source_switches == changes, (changes, b.stats.source_switches)
