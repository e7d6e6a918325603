"""SET_ATTITUDE_TARGET building: frames, body-rate feed-forward, thrust model, bounds."""

import math

import numpy as np
import pytest

from mavobs.controllers.base import Command
from mavobs.mavlink import frames
from mavobs.mavlink.setpoint import (IGNORE_BODY_RATES, SetpointLimits, ThrustModel, build_setpoint,
                                     limit_tilt, tilt_rad)

TM = ThrustModel(hover_thrust_norm=0.4, hover_thrust_n=10.0, angle_boost=False)
#: no low-pass, no hold bound: the raw conversion of the feed-forward
RAW = SetpointLimits(rate_ff_tau_s=0.0, hold_s=math.inf)


def cmd(att=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), thrust=10.0):
    return Command(np.zeros(4), np.array(att, float), np.array(rates, float), thrust)


def test_level_hover_is_unit_quaternion_and_hover_throttle():
    sp = build_setpoint(cmd(), 1234, TM)
    np.testing.assert_allclose(sp.q_ned_frd, [1, 0, 0, 0], atol=1e-12)
    assert sp.thrust_norm == pytest.approx(0.4) and sp.time_boot_ms == 1234 and sp.type_mask == 0


def test_model_attitude_round_trips_through_the_ned_frd_quaternion():
    att = (0.1, -0.2, 0.7)     # model frame: positive pitch nose down, positive yaw left
    sp = build_setpoint(cmd(att), 0, TM)
    r, p, y = frames.euler_from_quat(sp.q_ned_frd)
    np.testing.assert_allclose([r, p, y], [0.1, 0.2, -0.7], atol=1e-9)   # NED: pitch, yaw flip
    np.testing.assert_allclose(frames.model_euler_from_quat_ned_frd(sp.q_ned_frd), att, atol=1e-9)


def test_euler_rate_feed_forward_becomes_frd_body_rates():
    att, deta = (0.2, 0.1, 0.0), (0.3, -0.1, 0.5)
    sp = build_setpoint(cmd(att, deta), 0, TM, RAW)
    back = frames.body_rates_frd_to_model_euler_rates(att, sp.body_rates_frd)
    np.testing.assert_allclose(back, deta, atol=1e-9)
    # pure yaw rate at level: r_frd = -dpsi (model yaw is left-positive)
    sp = build_setpoint(cmd((0, 0, 0), (0, 0, 0.5)), 0, TM, RAW)
    np.testing.assert_allclose(sp.body_rates_frd, [0, 0, -0.5], atol=1e-12)
    sp = build_setpoint(cmd(), 0, TM, rate_ff=False)
    assert sp.type_mask == IGNORE_BODY_RATES


def test_angle_boost_is_divided_out_and_thrust_is_bounded():
    boost = ThrustModel(0.4, 10.0, angle_boost=True)
    att = (0.3, 0.2, 0.0)
    sp = build_setpoint(cmd(att, thrust=10.0), 0, boost)
    assert sp.thrust_norm == pytest.approx(0.4 * math.cos(0.3) * math.cos(0.2))
    assert sp.thrust_n == pytest.approx(10.0)
    lim = SetpointLimits(thrust_max_norm=0.6)
    sp = build_setpoint(cmd(thrust=30.0), 0, TM, lim)
    assert sp.thrust_norm == 0.6 and sp.thrust_limited and sp.thrust_n == pytest.approx(15.0)
    sp = build_setpoint(cmd(thrust=-5.0), 0, TM)
    assert sp.thrust_norm == SetpointLimits().thrust_min_norm


def test_tilt_is_limited_keeping_direction():
    lim = SetpointLimits(max_tilt_rad=math.radians(20))
    sp = build_setpoint(cmd((0.5, 0.4, 0.0)), 0, TM, lim)
    phi, th, _ = sp.att_model_rad
    assert sp.tilt_limited and tilt_rad(phi, th) == pytest.approx(math.radians(20), abs=1e-6)
    assert phi / th == pytest.approx(0.5 / 0.4)
    assert limit_tilt(0.1, 0.1, 0.5) == (0.1, 0.1, False)


def test_non_finite_command_is_refused():
    with pytest.raises(ValueError):
        build_setpoint(cmd((math.nan, 0, 0)), 0, TM)


# -- the feed-forward bounds: what ArduCopter does with a held setpoint ----------------------

def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _held(q, w_frd, hold_s, dt=0.0025):
    """ArduCopter's AC_AttitudeControl::input_quaternion on a setpoint held ``hold_s``: the stored
    NED->FRD quaternion rotated by the body rate every loop, q <- q * from_axis_angle(w dt).
    Returns the worst tilt (deg) of the target over the hold and its final heading change."""
    w = np.asarray(w_frd, float)
    n = np.linalg.norm(w)
    step = (np.r_[math.cos(n * dt / 2), math.sin(n * dt / 2) * w / n] if n > 0
            else np.array([1.0, 0, 0, 0]))
    worst = 0.0
    for _ in range(int(round(hold_s / dt))):
        q = _qmul(q, step)
        q /= np.linalg.norm(q)
        worst = max(worst, math.degrees(math.acos(min(1.0, 1 - 2 * (q[1] ** 2 + q[2] ** 2)))))
    return worst, q


def test_held_feed_forward_cannot_tilt_the_target_beyond_the_hold_margin():
    """The bound's promise, checked against input_quaternion's integration: whatever the
    feed-forward, holding the sent setpoint for hold_s tilts the target at most hold_tilt_rad
    beyond the sent attitude and never beyond max_tilt_rad."""
    lim = SetpointLimits(rate_ff_tau_s=0.0, hold_s=3.0, hold_tilt_rad=math.radians(5.0),
                         hold_yaw_rad=math.radians(30.0))
    rng = np.random.default_rng(7)
    cut = 0
    for _ in range(40):
        att = rng.uniform([-0.6, -0.6, -3.0], [0.6, 0.6, 3.0])
        deta = rng.normal(0.0, 1.0, 3) * rng.choice([0.01, 0.3, 3.0])
        sp = build_setpoint(cmd(att, deta), 0, TM, lim)
        tilt0 = math.degrees(tilt_rad(*sp.att_model_rad[:2]))
        worst, q_end = _held(sp.q_ned_frd.copy(), sp.body_rates_frd, lim.hold_s, dt=0.01)
        assert worst <= min(35.0, tilt0 + 5.0) + 0.05, (att, deta, sp.body_rates_frd)
        assert abs(sp.body_rates_frd[2]) * lim.hold_s <= math.radians(30.0) + 1e-9
        cut += sp.rate_limited
    assert 0 < cut < 40        # both sides of the bound were exercised


def test_feed_forward_within_the_hold_bound_passes_unchanged():
    lim = SetpointLimits(rate_ff_tau_s=0.0, hold_s=3.0, hold_tilt_rad=math.radians(5.0))
    att, deta = (0.1, 0.05, 0.3), (0.01, -0.02, 0.1)
    sp = build_setpoint(cmd(att, deta), 0, TM, lim)
    raw = build_setpoint(cmd(att, deta), 0, TM, RAW)
    np.testing.assert_allclose(sp.body_rates_frd, raw.body_rates_frd, atol=1e-12)
    assert not sp.rate_limited
    # a roll/pitch rate beyond it keeps its direction, scaled to the bound; yaw clipped alone
    sp = build_setpoint(cmd((0, 0, 0), (0.5, 0.3, 2.0)), 0, TM, lim)
    raw = build_setpoint(cmd((0, 0, 0), (0.5, 0.3, 2.0)), 0, TM, RAW)
    p, q, r = sp.body_rates_frd
    assert math.hypot(p, q) == pytest.approx(math.radians(5.0) / 3.0)
    assert p / q == pytest.approx(raw.body_rates_frd[0] / raw.body_rates_frd[1])
    assert abs(r) == pytest.approx(lim.hold_yaw_rad / 3.0) and np.sign(r) == np.sign(raw.body_rates_frd[2])
    assert sp.rate_limited


def test_hold_bound_leaves_no_roll_pitch_rate_at_the_tilt_limit():
    """A target already at max_tilt_rad has no tilt margin left: a held roll/pitch rate would
    carry the autopilot's target beyond the limit."""
    lim = SetpointLimits(rate_ff_tau_s=0.0, hold_s=3.0, hold_tilt_rad=math.radians(20.0),
                         max_tilt_rad=math.radians(20.0))
    sp = build_setpoint(cmd((0.5, 0.4, 0.0), (0.3, 0.3, 0.0)), 0, TM, lim)
    assert sp.tilt_limited and math.hypot(*sp.body_rates_frd[:2]) == pytest.approx(0.0, abs=1e-9)
    # a longer GUID_TIMEOUT leaves a smaller rate
    a = build_setpoint(cmd((0, 0, 0), (0.5, 0, 0)), 0, TM, SetpointLimits(hold_s=1.0, rate_ff_tau_s=0.0))
    b = build_setpoint(cmd((0, 0, 0), (0.5, 0, 0)), 0, TM, SetpointLimits(hold_s=5.0, rate_ff_tau_s=0.0))
    assert abs(a.body_rates_frd[0]) == pytest.approx(5.0 * abs(b.body_rates_frd[0]))


def test_feed_forward_low_pass_is_first_order_from_the_rates_last_sent():
    lim = SetpointLimits(rate_ff_tau_s=0.1, hold_s=math.inf)
    step = cmd((0, 0, 0), (1.0, 0.0, 0.0))
    prev, dt = np.zeros(3), 0.02
    seen = []
    for _ in range(25):       # 0.5 s = 5 time constants
        sp = build_setpoint(step, 0, TM, lim, prev_rates_frd=prev, dt_s=dt)
        prev = sp.body_rates_frd
        seen.append(prev[0])
    a = dt / (0.1 + dt)
    np.testing.assert_allclose(seen, 1.0 - (1.0 - a) ** np.arange(1, 26), rtol=1e-9)
    assert 0.55 < seen[4] < 0.65 and seen[-1] > 0.98      # ~63 % after one time constant
    # no previous rates (first setpoint, after a hover setpoint's zeros it is zeros): unfiltered
    sp = build_setpoint(step, 0, TM, lim)
    assert sp.body_rates_frd[0] == pytest.approx(1.0)


def test_feed_forward_limits_are_validated():
    for bad in (dict(hold_s=0.0), dict(hold_s=-1.0), dict(hold_tilt_rad=-0.1),
                dict(rate_ff_tau_s=math.nan), dict(max_rate_ff_rad_s=-1.0)):
        with pytest.raises(ValueError):
            SetpointLimits(**bad)


def test_loop_config_takes_the_autopilots_guid_timeout_as_the_hold_time():
    from mavobs.companion.loop import LoopConfig
    c = LoopConfig()
    assert c.limits.hold_s == 3.0                       # ArduCopter's default GUID_TIMEOUT
    assert c.with_guid_timeout(1.5).limits.hold_s == 1.5
    assert c.with_guid_timeout(1.5).limits.hold_tilt_rad == c.limits.hold_tilt_rad
    for unreadable in (None, 0.0, -1.0, math.nan):
        assert c.with_guid_timeout(unreadable) is c
