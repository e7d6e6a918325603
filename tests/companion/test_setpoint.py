"""SET_ATTITUDE_TARGET building: frames, body-rate feed-forward, thrust model, bounds."""

import math

import numpy as np
import pytest

from mavobs.controllers.base import Command
from mavobs.mavlink import frames
from mavobs.mavlink.setpoint import (IGNORE_BODY_RATES, SetpointLimits, ThrustModel, build_setpoint,
                                     limit_tilt, tilt_rad)

TM = ThrustModel(hover_thrust_norm=0.4, hover_thrust_n=10.0, angle_boost=False)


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
    sp = build_setpoint(cmd(att, deta), 0, TM)
    back = frames.body_rates_frd_to_model_euler_rates(att, sp.body_rates_frd)
    np.testing.assert_allclose(back, deta, atol=1e-9)
    # pure yaw rate at level: r_frd = -dpsi (model yaw is left-positive)
    sp = build_setpoint(cmd((0, 0, 0), (0, 0, 0.5)), 0, TM)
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
