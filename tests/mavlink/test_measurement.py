"""The telemetry -> measurement path, on messages built with pymavlink (no hand-made framing)."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink.measurement import MeasurementBuilder, inputs_from_servo
from mavobs.model import mixing, state as S
from mavobs.model.params import load_vehicle

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def _wire(msg, src=1):
    """Pack and decode through pymavlink so the message carries its source ids."""
    mav = mavlink.MAVLink(None, srcSystem=src, srcComponent=1)
    buf = msg.pack(mav)
    return mavlink.MAVLink(None).decode(bytearray(buf))


def att(t_ms, roll=0.1, pitch=0.2, yaw=0.3, p=0.0, q=0.0, r=0.0, src=1):
    return _wire(mavlink.MAVLink_attitude_message(t_ms, roll, pitch, yaw, p, q, r), src)


def lpn(t_ms, x=1.0, y=2.0, z=-3.0, vx=0.5, vy=0.0, vz=0.0):
    return _wire(mavlink.MAVLink_local_position_ned_message(t_ms, x, y, z, vx, vy, vz))


def test_attitude_and_local_position_become_model_frame_values():
    b = MeasurementBuilder(sysid=1)
    assert b.feed(lpn(100)) is None
    m = b.feed(att(110))
    assert m.t_us == 110_000 and m.segment == 0 and m.dt_s is None
    np.testing.assert_allclose(m.values[S.POS], [1.0, -2.0, 3.0])   # NED -> NWU
    np.testing.assert_allclose(m.values[S.ATT], [0.1, -0.2, -0.3], atol=1e-6)
    assert m.fresh.all() and m.position_source == "local"
    m2 = b.feed(att(130))
    assert m2.dt_s == pytest.approx(0.02)
    assert not m2.fresh[S.POS].any() and m2.fresh[S.ATT].all()


def test_out_of_order_duplicate_reset_and_gap_are_counted_not_fatal():
    b = MeasurementBuilder(sysid=1, gap_s=0.5)
    assert b.feed(att(1000)) is not None
    assert b.feed(att(1000)) is None            # duplicate
    assert b.feed(att(990)) is None             # out of order
    m = b.feed(att(2000))                       # gap of 1 s
    assert m.gap and m.dt_s is None
    m = b.feed(att(60000))                      # another gap
    m = b.feed(att(10))                         # reboot: new segment
    assert m.segment == 1
    s = b.stats
    assert (s.duplicates, s.out_of_order, s.gaps, s.resets) == (1, 1, 2, 1)


def test_a_run_of_small_backward_jumps_is_a_reboot():
    b = MeasurementBuilder(sysid=1)
    b.feed(att(3000))
    got = [b.feed(att(100 + 20 * i)) for i in range(MeasurementBuilder.RESET_AFTER_BACK)]
    assert all(g is None for g in got[:-1])
    assert got[-1] is not None and got[-1].segment == 1


def test_other_systems_and_nonfinite_fields_are_dropped():
    b = MeasurementBuilder(sysid=1)
    assert b.feed(att(10, src=2)) is None
    assert b.feed(att(20, roll=float("nan"))) is None
    assert b.stats.other_system == 1 and b.stats.nonfinite == 1
    assert b.feed(att(30)) is not None


def test_global_position_is_converted_about_the_first_fix():
    b = MeasurementBuilder(sysid=1)
    lat0, lon0 = -35.3632621, 149.1652374
    b.feed(_wire(mavlink.MAVLink_global_position_int_message(100, int(lat0 * 1e7), int(lon0 * 1e7), 584000, 0, 0, 0, 0, 0)))
    dlat = 10.0 / 6378137.0 * 180 / math.pi     # 10 m north
    b.feed(_wire(mavlink.MAVLink_global_position_int_message(200, int(round((lat0 + dlat) * 1e7)), int(lon0 * 1e7), 589000, 0, 100, -200, -50, 0)))
    m = b.feed(att(210))
    assert m.position_source == "global"
    np.testing.assert_allclose(m.values[S.POS], [10.0, 0.0, 5.0], atol=0.02)
    np.testing.assert_allclose(m.values[S.VEL], [1.0, 2.0, 0.5])


def test_body_rates_become_euler_rates():
    b = MeasurementBuilder(sysid=1)
    m = b.feed(att(10, roll=0.0, pitch=0.0, yaw=0.0, p=0.1, q=0.2, r=0.3))
    np.testing.assert_allclose(m.values[S.RATE], [0.1, -0.2, -0.3], atol=1e-6)


def test_servo_outputs_rebuild_the_hover_wrench():
    p = load_vehicle("ekbf_smc")
    w = np.full(4, p.hover_rotor_speed_rad_s)
    pwm = mixing.servo_pwm_from_rotor_speeds(w, p)
    msg = mavlink.MAVLink_servo_output_raw_message(0, 0, *[int(round(v)) for v in pwm], 0, 0, 0, 0)
    u = inputs_from_servo(msg, p)
    assert u[S.U_THRUST] == pytest.approx(p.hover_thrust_n, rel=0.01)
    assert inputs_from_servo(mavlink.MAVLink_servo_output_raw_message(0, 0, 0, 0, 0, 0, 0, 0, 0, 0), p) is None
