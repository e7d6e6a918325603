"""The autopilot dialects' pure parts: mode numbers as each autopilot reads them, the words that
mean a disarm, what each refuses; and the gust alignment the session hands to the mission."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.dialects.ardupilot import ArduCopterGuided
from mavobs.companion.dialects.px4 import PX4Offboard
from mavobs.companion.mission import align_gust, parse_mission
from mavobs.errors import UserError
from mavobs.mavlink import requests as rq


class _Hb:
    def __init__(self, autopilot, custom_mode):
        self.autopilot, self.custom_mode = autopilot, custom_mode


def test_arducopter_modes_are_its_numbers():
    d = ArduCopterGuided()
    assert d.arm_mode == "GUIDED" and ArduCopterGuided(nogps=True).arm_mode == "GUIDED_NOGPS"
    assert d.mode_params("LAND") == (float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 9.0, 0.0)
    assert d.custom_mode("GUIDED") == 4 and d.control_modes == {"GUIDED", "GUIDED_NOGPS"}
    assert not d.setup_modes
    assert d.is_disarm_text("Disarming motors") and not d.is_disarm_text("Arming motors")


@pytest.mark.parametrize("name", ["OFFBOARD", "POSCTL", "AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND",
                                  "AUTO.RTL"])
def test_px4_modes_round_trip_through_the_heartbeat(name):
    cm = rq.px4_custom_mode(name)
    assert rq.mode_name(_Hb(mavlink2.MAV_AUTOPILOT_PX4, cm)) == name
    main, sub = rq.px4_mode_numbers(name)
    assert cm == main << 16 | sub << 24
    # DO_SET_MODE as MAVSDK sends it: base mode custom, main, sub
    assert PX4Offboard().mode_params(name) == (1.0, float(main), float(sub))


def test_px4_mode_numbers_are_px4s():
    # px4_custom_mode.h: OFFBOARD main 6; AUTO 4 with LOITER 3, LAND 6
    assert rq.px4_custom_mode("OFFBOARD") == 0x00060000
    assert rq.px4_custom_mode("AUTO.LOITER") == 0x03040000
    assert rq.px4_custom_mode("AUTO.LAND") == 0x06040000
    with pytest.raises(KeyError):
        rq.px4_mode_numbers("GUIDED")


def test_px4_flies_offboard_after_hold_and_takeoff_and_refuses_nogps():
    d = PX4Offboard()
    assert d.arm_mode == "AUTO.LOITER" and d.control_modes == {"OFFBOARD"}
    assert d.setup_modes == {"AUTO.LOITER", "AUTO.TAKEOFF"} and d.land_mode == "AUTO.LAND"
    assert d.is_disarm_text("Disarmed by external command\t")
    assert not d.is_disarm_text("Armed by external command")

    class Opts:
        nogps = True
    with pytest.raises(UserError, match="--nogps"):
        d.refuse(Opts())
    Opts.nogps = False
    d.refuse(Opts())


def test_px4_arm_refusal_texts_are_read_as_refusals():
    from mavobs.companion.arming import refusal_text
    assert refusal_text("Arming denied: Resolve system health failures first\t") == \
        "Resolve system health failures first"
    assert refusal_text("Preflight Fail: No valid global position estimate") == \
        "No valid global position estimate"
    assert refusal_text("Takeoff detected") is None


def test_a_gust_phase_is_aligned_to_the_first_window_it_can_reach():
    phases = parse_mission("hold@2+gust@5")
    out, window, notes = align_gust(phases, t_control_s=10.0, windows=[(5.0, 1.0), (20.0, 4.0)],
                                    lead_s=2.0)
    # hold 2 s, then 6 s more, so the gust phase starts at 18 s, 2 s before the window at 20 s
    assert window == (20.0, 4.0)
    assert [p.kind for p in out] == ["hold", "hold", "gust"] and abs(out[0].duration_s - 6.0) < 1e-9
    assert any("holding 6.0 s" in n for n in notes)
    out, window, notes = align_gust(phases, 10.0, [(5.0, 1.0)], 2.0)
    assert window is None and out == list(phases) and "no scheduled gust left" in notes[0]
    assert align_gust(parse_mission("hold@2"), 10.0, [(20.0, 1.0)], 2.0)[1] is None


def test_a_bytewise_integer_parameter_is_read_as_its_bytes_and_a_cast_one_as_its_value():
    """PX4 packs an INT32 parameter's bytes into PARAM_VALUE's float (CA_ROTOR_COUNT 4 reads as
    a denormal 5.6e-45 taken as a float); ArduPilot casts it (4 -> 4.0)."""
    import struct
    from types import SimpleNamespace

    from pymavlink.dialects.v20 import ardupilotmega as m2

    from mavobs.mavlink.requests import param_value
    packed = struct.unpack("<f", struct.pack("<i", 4))[0]
    px4 = SimpleNamespace(param_value=packed, param_type=m2.MAV_PARAM_TYPE_INT32)
    assert param_value(px4, bytewise=True) == 4.0
    assert param_value(px4) < 1e-30                       # the same bytes taken as a float
    neg = SimpleNamespace(param_value=struct.unpack("<f", struct.pack("<i", -1))[0],
                          param_type=m2.MAV_PARAM_TYPE_INT32)
    assert param_value(neg, bytewise=True) == -1.0
    ap = SimpleNamespace(param_value=4.0, param_type=m2.MAV_PARAM_TYPE_INT8)
    assert param_value(ap) == 4.0
    real = SimpleNamespace(param_value=0.49, param_type=m2.MAV_PARAM_TYPE_REAL32)
    assert param_value(real, bytewise=True) == pytest.approx(0.49)
