"""End to end over real UDP loopback: sim-vehicle --lockstep in a subprocess, a pymavlink client
answering each telemetry frame (docs/lockstep.md): GUIDED, arm, take off, hold with
SET_ATTITUDE_TARGET, tilt, stop and level after GUID_TIMEOUT."""

import math

import pytest

from sv_flight import hold, param, stop_and_wait_level, takeoff, tilt

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("thrust_as_thrust", [False, True], ids=["climb-rate", "thrust"])
def test_guided_takeoff_hold_tilt_and_guid_timeout(udp_sim, thrust_as_thrust):
    sim, conn = udp_sim()
    if thrust_as_thrust:
        assert param(conn, "GUID_OPTIONS", 8) == 8
    top = takeoff(conn, 5.0)
    assert top.z == pytest.approx(-5.0, abs=0.1)

    ref, end, dev, drv = hold(conn, thrust_as_thrust, seconds=10.0)
    assert end.time_boot_ms - drv.phase_start_ms >= 10_000
    assert dev < 0.5, f"held within {dev:.3f} m"
    assert drv.sent >= 10_000 / 20 * 0.9          # a setpoint per 20 ms of telemetry time

    # nose down 10 deg (NED pitch < 0): accelerates north; right roll 10 deg: east
    p0, p1, att = tilt(conn, drv, pitch_ned=math.radians(-10), seconds=2.0)
    assert att.pitch == pytest.approx(math.radians(-10), abs=0.02)
    assert p1.vx > 1.0 and p1.x - p0.x > 0.8 and abs(p1.vy) < 0.1
    p0, p1, att = tilt(conn, drv, roll_ned=math.radians(10), seconds=2.0)
    assert att.roll == pytest.approx(math.radians(10), abs=0.02)
    assert p1.vy - p0.vy > 1.0

    # stop the setpoints: level (target quaternion level, climb rate 0) after GUID_TIMEOUT
    timeout_s = param(conn, "GUID_TIMEOUT")
    last, lv = stop_and_wait_level(conn, drv)
    assert (lv.time_boot_ms - last) / 1000 == pytest.approx(timeout_s, abs=0.2)
    out, err = sim.stop()
    assert "Traceback" not in err
