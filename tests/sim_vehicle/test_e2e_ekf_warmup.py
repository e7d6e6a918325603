"""End to end over real UDP (issue 12): sim-vehicle --ekf-warmup as ArduCopter 4.x boots, seen by a
pymavlink client: arming refused with "Arm: AHRS: ..." until the EKF has its origin, the
"PreArm: ..." text at 30 s, SYS_STATUS's pre-arm bit, EKF_STATUS_REPORT's flags, no
LOCAL_POSITION_NED before the origin, GPS_GLOBAL_ORIGIN and HOME_POSITION when it comes, then
an arm accepted; --prearm-fail refuses for good."""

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


def test_warm_up_refuses_arming_until_the_origin_then_arms(udp_sim):
    # set up at t = 0 (held until a first setpoint, which then goes unanswered: free-running
    # after --lockstep-timeout), so GUIDED (a mode that needs a position) is set before the
    # alignment whatever the load: the pre-arm checks then never pass before the origin, and
    # their first display is the 30 s one (a pass -> fail change would show them 4 s later)
    sim, conn = udp_sim("--ekf-warmup", "40", "--ekf-align", "20", "--lockstep-start-wait", "20")
    assert set_mode(conn, GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    _streams(conn)
    assert command(conn, mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_FAILED
    assert command(conn, ARM, 1) == mavlink.MAV_RESULT_FAILED
    send_att(conn, 0, level_quat(), 0.5)
    got = _collect(conn, 41_000)
    texts = [(t, m.text) for t, m in got if m.get_type() == "STATUSTEXT"]
    assert "Arm: AHRS: EKF3 still initialising" in [s for _, s in texts], texts
    prearm = [t for t, s in texts if s == "PreArm: AHRS: waiting for home"]
    assert prearm and all(30_000 <= t <= 31_500 for t in prearm), prearm
    assert any(s == "EKF3 IMU0 origin set" for _, s in texts)
    lp = [t for t, m in got if m.get_type() == "LOCAL_POSITION_NED"]
    assert lp and min(lp) >= 40_000
    # (a message without time_boot_ms is dated by the last stamped one: up to a frame early)
    flags = [(t, m.flags) for t, m in got if m.get_type() == "EKF_STATUS_REPORT"]
    assert {f for t, f in flags if t < 19_000} <= {0x400}
    assert {f for t, f in flags if 20_500 <= t < 39_000} == {0xa7}
    assert {f for t, f in flags if t >= 40_500} == {0x33f}
    bits = [(t, bool(m.onboard_control_sensors_health & PREARM)) for t, m in got if m.get_type() == "SYS_STATUS"]
    assert not any(ok for t, ok in bits if t < 39_000) and any(ok for t, ok in bits if t >= 40_000)
    gp = [(t, m) for t, m in got if m.get_type() == "GLOBAL_POSITION_INT"]
    assert all(m.lat == 0 for t, m in gp if t < 20_000) and all(m.lat != 0 for t, m in gp if t >= 20_000)
    # announced at the origin, unsolicited: the origin, then home
    ann = [m.get_type() for t, m in got if m.get_type() in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION")]
    assert ann == ["GPS_GLOBAL_ORIGIN", "HOME_POSITION"]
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
