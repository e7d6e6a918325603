"""End to end over real UDP (issue 12): sim-vehicle --ekf-warmup 42 boots as the measured ArduCopter
4.7.0-dev SITL did, seen by a pymavlink client: in GUIDED arming refused with up to 4 "Arm: ..."
texts until the EKF has a position, "PreArm: Need Position Estimate" at 30.1 s, SYS_STATUS's
pre-arm bit, EKF_STATUS_REPORT's flags (none, 0x400, 0xa7, 0x33f), GLOBAL_POSITION_INT 0 until the
GPS fix, GPS_GLOBAL_ORIGIN and HOME_POSITION at the origin (19.6 s), LOCAL_POSITION_NED only with
the position (41.8 s), then an arm accepted; --prearm-fail refuses for good."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import GUIDED, command, level_quat, send_att, set_interval, set_mode

pytestmark = pytest.mark.e2e
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


def _streams(conn):
    # free-running at up to 50x: a few messages at 2 Hz (the default 4 Hz of every stream
    # overflows the client's socket, and an ACK is lost)
    for name in ("SYS_STATUS", "EKF_STATUS_REPORT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
        assert set_interval(conn, name, 2) == 0


def _collect(conn, until_ms, wall_s=60.0):
    """Every message up to the first with time_boot_ms >= until_ms: (t_ms of the last stamped
    message before it, message)."""
    import time
    t_end = time.monotonic() + wall_s
    out, t_ms = [], 0
    while time.monotonic() < t_end:
        m = conn.recv_match(blocking=True, timeout=1.0)
        if m is None:
            continue
        tb = getattr(m, "time_boot_ms", None)
        if tb is not None:
            t_ms = tb
        out.append((t_ms, m))
        if t_ms >= until_ms:
            return out
    raise AssertionError(f"simulated time did not reach {until_ms} ms")


def test_warm_up_refuses_arming_until_the_position_then_arms(udp_sim):
    # set up at t = 0 (held until a first setpoint, which then goes unanswered: free-running
    # after --lockstep-timeout), so GUIDED (a mode that needs a position) is set at boot
    # whatever the load: its pre-arm checks never pass before the position, and their first
    # display is the 30 s one (a pass -> fail change would show them 4 s later)
    sim, conn = udp_sim("--ekf-warmup", "42", "--lockstep-start-wait", "20")
    assert set_mode(conn, GUIDED) == mavlink.MAV_RESULT_ACCEPTED     # disarmed: no position needed
    _streams(conn)
    assert command(conn, mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_FAILED
    assert command(conn, ARM, 1) == mavlink.MAV_RESULT_FAILED
    send_att(conn, 0, level_quat(), 0.5)
    got = _collect(conn, 43_000)
    texts = [(t, m.text) for t, m in got if m.get_type() == "STATUSTEXT"]
    said = [s for _, s in texts]
    # the boot's refusal: every failing check, in AP_Arming_Copter's order
    arm = [s for s in said if s.startswith("Arm: ")]
    assert arm[:4] == ["Arm: Need Alt Estimate", "Arm: Accels inconsistent", "Arm: EKF attitude is bad",
                       "Arm: AHRS: waiting for home"], texts
    assert not any("still initialising" in s for s in said), texts
    prearm = [(t, s) for t, s in texts if s.startswith("PreArm: ")]
    assert [s for _, s in prearm] == ["PreArm: Need Position Estimate"], prearm
    assert 29_500 <= prearm[0][0] <= 31_000, prearm
    for s in ("EKF3 IMU0 initialised", "EKF3 IMU1 tilt alignment complete", "GPS 1: detected u-blox",
              "EKF3 IMU0 origin set", "Field Elevation Set: 584m", "EKF3 IMU1 is using GPS"):
        assert s in said, (s, texts)
    assert said.index("EKF3 IMU0 origin set") < said.index("PreArm: Need Position Estimate") \
        < said.index("EKF3 IMU0 is using GPS")
    # (a message without time_boot_ms is dated by the last stamped one: up to a frame early)
    lp = [t for t, m in got if m.get_type() == "LOCAL_POSITION_NED"]
    assert lp and min(lp) >= 41_500, min(lp, default=None)
    flags = [(t, m.flags) for t, m in got if m.get_type() == "EKF_STATUS_REPORT"]
    assert flags and min(t for t, _ in flags) >= 3_000, flags[:3]
    assert {f for t, f in flags if t < 5_300} <= {0x400}
    assert {f for t, f in flags if 6_500 <= t < 41_000} == {0xa7}
    assert {f for t, f in flags if t >= 42_500} == {0x33f}
    bits = [(t, bool(m.onboard_control_sensors_health & PREARM)) for t, m in got if m.get_type() == "SYS_STATUS"]
    assert not any(ok for t, ok in bits if t < 41_000) and any(ok for t, ok in bits if t >= 42_500)
    gp = [(t, m) for t, m in got if m.get_type() == "GLOBAL_POSITION_INT"]
    assert all(m.lat == 0 for t, m in gp if t < 9_500) and all(m.lat != 0 for t, m in gp if t >= 10_500)
    # announced at the origin, unsolicited: the origin, then home
    ann = [(t, m.get_type()) for t, m in got if m.get_type() in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION")]
    assert [n for _, n in ann] == ["GPS_GLOBAL_ORIGIN", "HOME_POSITION"], ann
    assert all(19_000 <= t <= 19_700 for t, _ in ann), ann
    assert command(conn, mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_ACCEPTED
    assert command(conn, ARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    out, err = sim.stop()
    assert "Traceback" not in err


def test_prearm_fail_never_clears_but_a_forced_arm_goes(udp_sim):
    sim, conn = udp_sim("--prearm-fail", "Hardware safety switch")
    _streams(conn)
    assert command(conn, ARM, 1) == mavlink.MAV_RESULT_FAILED
    got = _collect(conn, 62_500)
    texts = [(t, m.text) for t, m in got if m.get_type() == "STATUSTEXT"]
    assert "Arm: Hardware safety switch" in [s for _, s in texts]
    shown = [t for t, s in texts if s == "PreArm: Hardware safety switch"]
    assert len(shown) == 2 and 30_000 <= shown[0] <= 31_500 and 60_000 <= shown[1] <= 62_500, shown
    assert all(not m.onboard_control_sensors_health & PREARM for _, m in got if m.get_type() == "SYS_STATUS")
    assert command(conn, ARM, 1, 2989) == mavlink.MAV_RESULT_ACCEPTED
    sim.stop()
