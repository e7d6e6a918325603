"""sim_vehicle's frame order (issue 12): ArduCopter 4.x sends a bucket lowest ap_message first
(GCS_MAVLINK::update_send, GCS.h), so ATTITUDE (3) precedes GLOBAL_POSITION_INT (5) and
LOCAL_POSITION_NED (56) of the same time_boot_ms; the old order put ATTITUDE last."""

import pytest

from sim_vehicle.telemetry import Telemetry


def _due(order):
    tel = Telemetry(None, default_hz=4.0, order=order)
    return tel.due(0)


def test_ardupilot4_order_sends_attitude_before_the_positions():
    out = _due("ardupilot4")
    assert out.index("ATTITUDE") < out.index("GLOBAL_POSITION_INT") < out.index("SERVO_OUTPUT_RAW") \
        < out.index("LOCAL_POSITION_NED") < out.index("ATTITUDE_TARGET")
    assert out[-1] == "HEARTBEAT"     # pushed by the 1 Hz task, after the streams of its instant


def test_position_first_order_sends_attitude_last():
    out = _due("position-first")
    assert out[-1] == "ATTITUDE" and out.index("LOCAL_POSITION_NED") < out.index("ATTITUDE")


def test_cycle_jitter_is_seeded_non_decreasing_and_bounded():
    a = Telemetry(None, cycle_jitter_ms=3, seed=5)
    b = Telemetry(None, cycle_jitter_ms=3, seed=5)
    for _ in range(50):
        oa, ob = a.stamp_offsets_ms(12), b.stamp_offsets_ms(12)
        assert oa == ob and oa[0] == 0 and oa == sorted(oa) and max(oa) <= 3
    assert Telemetry(None).stamp_offsets_ms(5) == [0] * 5


def test_unknown_order_is_refused():
    with pytest.raises(ValueError, match="message order"):
        Telemetry(None, order="px4")
