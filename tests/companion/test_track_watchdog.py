"""The control-lost watchdog (LoopConfig.max_track_error_m) through the real telemetry path:
measured positions fed to a CompanionLoop in control, the reference a hold at the start point.
It trips on 2 s in all beyond the bound within any 6 s (a steady drift or a growing swing),
never on short excursions, never in the grace after control starts, and not when off."""

import dataclasses

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.loop import LoopConfig

from .test_requests_and_loop import make_loop, wire

HZ = 50
EDGE_S = 0.05       # every excursion is a motion (15-30 m/s edges, reported as such), not a
                    # jump: a step with zero velocity is an estimate reset (estimator_reset),
                    # which moves the reference with it and is no tracking error


def frame(t_ms, z_ned, vz_ned):
    return [wire(mavlink2.MAVLink_local_position_ned_message(t_ms, 0.0, 0.0, z_ned, 0, 0, vz_ned)),
            wire(mavlink2.MAVLink_attitude_message(t_ms, 0.0, 0.0, 0.0, 0, 0, 0))]


def trapezoid(t, start, end, amp=1.5):
    """0 before ``start``, ``amp`` from ``start + EDGE_S`` to ``end - EDGE_S``, linear edges."""
    return amp * max(0.0, min(1.0, (t - start) / EDGE_S, (end - t) / EDGE_S))


def fly(offset_m, seconds=30.0, **cfg):
    """Feed ``seconds`` of telemetry at HZ, the altitude ``offset_m(t_s)`` below the 2 m hold;
    returns (loop, t_s when control was declared lost or None)."""
    loop = make_loop(mission="hold@60")
    if cfg:
        loop.config = dataclasses.replace(loop.config, **cfg)
    t0_ms = 1000
    for m in frame(t0_ms, -2.0, 0.0):
        loop.feed(m)
    loop.start_control()
    h = 1e-4
    for i in range(1, int(seconds * HZ)):
        t_ms = t0_ms + i * 1000 // HZ
        t_s = (t_ms - t0_ms) * 1e-3
        vz = (offset_m(t_s + h) - offset_m(t_s - h)) / (2 * h)
        for m in frame(t_ms, -2.0 + offset_m(t_s), vz):
            loop.feed(m)
        if loop.lost_track is not None:
            return loop, t_s
    return loop, None


def test_a_steady_drift_trips_2_s_after_the_grace():
    loop, t = fly(lambda t: trapezoid(t, 5.95, 1e9))
    assert loop.stats.autopilot_resets == 0           # a motion, not an estimate reset
    assert t is not None and 7.9 <= t <= 8.2, (t, loop.lost_track)
    assert "more than 1 m from the reference" in loop.lost_track


def test_a_swing_in_and_out_of_the_bound_trips():
    # beyond 1 m half of each second from t = 6 s: 2 s of 6 are reached about 4 s in
    loop, t = fly(lambda t: trapezoid(t % 1.0, 0.0, 0.5) if t > 6.0 else 0.0)
    assert t is not None and 9.5 <= t <= 10.6, (t, loop.lost_track)


def test_short_excursions_never_trip():
    # 0.3 s beyond the bound every 2 s: 0.9 s of each 6 s
    loop, t = fly(lambda t: trapezoid(t % 2.0, 0.0, 0.3), seconds=40.0)
    assert t is None, loop.lost_track


def test_no_trip_in_the_grace_after_control_starts():
    loop, t = fly(lambda t: trapezoid(t, 1.0, 4.9), seconds=20.0)
    assert t is None, loop.lost_track


def test_zero_turns_it_off():
    loop, t = fly(lambda t: trapezoid(t, 5.95, 1e9, amp=5.0), seconds=20.0, max_track_error_m=0.0)
    assert t is None, loop.lost_track


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_bad_bounds_are_refused(bad):
    with pytest.raises(ValueError, match="max track error"):
        LoopConfig(max_track_error_m=bad)
