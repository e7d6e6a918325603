"""Fuzzing the companion/replay receive path (issue 6): random bytes through pymavlink's parser
into the MeasurementBuilder, and valid-CRC messages with hostile fields. Outcome: no exception,
no NaN or absurd value in any measurement, hostile messages counted as dropped."""

import math

import numpy as np
from hypothesis import given, settings, strategies as st, HealthCheck
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink.measurement import MAX_ANGLE_RAD, MAX_RATE_RAD_S, MeasurementBuilder, inputs_from_servo
from mavobs.model.params import load_vehicle

FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                   st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e30, -1e30, 0.0]))
VEHICLE = load_vehicle("ekbf_smc")


def _check(meas):
    if meas is None:
        return
    v = meas.values[meas.have]
    assert np.all(np.isfinite(v))
    att = meas.values[6:9]
    assert np.all(np.abs(att[np.isfinite(att)]) <= MAX_ANGLE_RAD + 1e-9)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(min_size=0, max_size=600), st.integers(0, 2**31))
def test_random_bytes_never_crash_the_receive_path(data, seed):
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    b = MeasurementBuilder()
    # splice a valid message in so the builder locks on and random bytes follow it
    good = mavlink.MAVLink_attitude_message(10, 0, 0, 0, 0, 0, 0).pack(mavlink.MAVLink(None, 1, 1))
    for buf in (good, data, good[: seed % len(good)], data[::-1]):
        try:
            msgs = rx.parse_buffer(bytearray(buf)) or []
        except mavlink.MAVError:
            msgs = []
        for m in msgs:
            _check(b.feed(m))


@settings(max_examples=200, deadline=None)
@given(st.lists(FLOATS, min_size=6, max_size=6), st.integers(0, 2**32 - 1))
def test_hostile_attitude_fields_are_dropped_not_propagated(fields, t_ms):
    tx = mavlink.MAVLink(None, 1, 1)
    rx = mavlink.MAVLink(None)
    b = MeasurementBuilder(sysid=1)
    msg = rx.decode(bytearray(mavlink.MAVLink_attitude_message(t_ms, *fields).pack(tx)))
    meas = b.feed(msg)
    sane = all(math.isfinite(f) for f in msg.to_dict().values() if isinstance(f, float)) and \
        all(abs(f) <= MAX_ANGLE_RAD for f in (msg.roll, msg.pitch, msg.yaw)) and \
        all(abs(f) <= MAX_RATE_RAD_S for f in (msg.rollspeed, msg.pitchspeed, msg.yawspeed))
    assert (meas is not None) == sane
    _check(meas)


@settings(max_examples=100, deadline=None)
@given(st.lists(FLOATS, min_size=6, max_size=6), st.lists(st.integers(-2**31, 2**31 - 1), min_size=3, max_size=3))
def test_hostile_positions_never_reach_a_measurement(lfields, gfields):
    tx = mavlink.MAVLink(None, 1, 1)
    rx = mavlink.MAVLink(None)
    b = MeasurementBuilder(sysid=1)
    for m in (mavlink.MAVLink_local_position_ned_message(5, *lfields),
              mavlink.MAVLink_global_position_int_message(6, gfields[0], gfields[1], gfields[2], 0, 0, 0, 0, 0),
              mavlink.MAVLink_attitude_message(7, 0, 0, 0, 0, 0, 0)):
        _check(b.feed(rx.decode(bytearray(m.pack(tx)))))


@given(st.lists(st.integers(0, 65535), min_size=4, max_size=4))
def test_servo_inputs_are_finite_or_none(pwm):
    msg = mavlink.MAVLink_servo_output_raw_message(0, 0, *pwm, 0, 0, 0, 0)
    u = inputs_from_servo(msg, VEHICLE)
    assert u is None or np.all(np.isfinite(u))
