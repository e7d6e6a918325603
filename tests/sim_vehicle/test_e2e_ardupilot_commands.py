"""Commands answered as ArduCopter 4.x answers them (GCS_Common.cpp, AP_Arming_Copter.cpp),
end to end over UDP loopback with sim-vehicle in a subprocess: disarm only when landed
(land_complete) unless forced, ARM_DISARM param1 exactly 0 / 1, SET/GET_MESSAGE_INTERVAL clamps,
GET_HOME_POSITION, DO_SET_MODE needing MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, refusal logging."""

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_flight import param, takeoff
from sv_helpers import GUIDED, command, set_mode, wait_msg

pytestmark = pytest.mark.e2e

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ACCEPTED, FAILED, DENIED, UNSUPPORTED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_FAILED,
                                         mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_UNSUPPORTED)
LAND = 9


def fresh_hb(conn, timeout=10.0):
    """A HEARTBEAT sent after this call (the one already queued may predate a change)."""
    first = wait_msg(conn, "HEARTBEAT", timeout)
    t0 = first.get_header().seq if hasattr(first, "get_header") else None
    return wait_msg(conn, "HEARTBEAT", timeout, cond=lambda m: t0 is None or m.get_header().seq != t0)


def armed(hb) -> bool:
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def wait_disarmed(conn, timeout):
    return wait_msg(conn, "HEARTBEAT", timeout, cond=lambda m: not armed(m))


def test_unforced_disarm_in_flight_is_refused_and_forced_disarms(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    takeoff(conn, 5.0)
    assert command(conn, ARM, 0) == FAILED                 # AP_Arming_Copter::disarm: not landed
    assert armed(fresh_hb(conn))
    lp = wait_msg(conn, "LOCAL_POSITION_NED", 10)
    assert lp.z < -4.0                                     # still flying, not falling
    assert command(conn, ARM, 0, 21196) == ACCEPTED        # forced: at once
    assert not armed(fresh_hb(conn))


def test_unforced_disarm_is_refused_while_land_descends_then_land_disarms(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    takeoff(conn, 5.0)
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND) == ACCEPTED
    wait_msg(conn, "LOCAL_POSITION_NED", 10, cond=lambda m: m.vz > 0.3)      # descending
    assert command(conn, ARM, 0) == FAILED                 # LAND is no exception in ArduCopter
    assert armed(fresh_hb(conn))
    # the companion's flow (mavobs session._land): near the ground and still -> unforced disarm,
    # then a disarmed HEARTBEAT within 10 s; LAND disarms by itself once the land detector trips
    wait_msg(conn, "LOCAL_POSITION_NED", 60, cond=lambda m: m.z > -0.3 and abs(m.vz) < 0.05)
    assert command(conn, ARM, 0) in (ACCEPTED, FAILED)
    wait_disarmed(conn, 10)
    out, _ = sim.stop()
    assert "Disarming motors (landed)" in out or "Disarming motors (command)" in out


def test_unforced_disarm_is_accepted_once_landed_for_a_second(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    takeoff(conn, 2.0)
    assert command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                   50_000) == ACCEPTED
    # GUIDED: a position target below the ground puts it down; motors idle there
    t_end = time.monotonic() + 60
    landed = None
    while time.monotonic() < t_end and landed is None:
        conn.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                    0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0, 0)
        landed = conn.recv_match(type="EXTENDED_SYS_STATE", blocking=True, timeout=0.2,
                                 condition=f"EXTENDED_SYS_STATE.landed_state == {mavlink.MAV_LANDED_STATE_ON_GROUND}")
    assert landed is not None
    # 1.5 s of simulated time on the ground (ArduCopter's land detector trips after 1 s)
    t0 = wait_msg(conn, "LOCAL_POSITION_NED", 10).time_boot_ms
    wait_msg(conn, "LOCAL_POSITION_NED", 30, cond=lambda m: m.time_boot_ms - t0 > 1500)
    assert command(conn, ARM, 0) == ACCEPTED
    assert not armed(fresh_hb(conn))
    out, _ = sim.stop()
    assert "Disarming motors (command)" in out


def test_arm_disarm_param1_other_than_0_or_1_is_unsupported(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert set_mode(conn, GUIDED) == ACCEPTED
    for p1 in (0.5, 2.0, -1.0):
        assert command(conn, ARM, p1) == UNSUPPORTED, p1
    assert not armed(fresh_hb(conn))
    assert command(conn, ARM, 1) == ACCEPTED
    for p1 in (0.5, 0.0001, 2.0):
        assert command(conn, ARM, p1) == UNSUPPORTED, p1
    assert armed(fresh_hb(conn))
    assert command(conn, ARM, 0) == ACCEPTED                 # on the ground: land_complete


def _interval(conn, msgid):
    res = command(conn, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, msgid)
    mi = wait_msg(conn, "MESSAGE_INTERVAL", 10, cond=lambda m: m.message_id == msgid & 0xFFFF)
    return res, mi.interval_us


def test_set_message_interval_clamps_as_ardupilot_and_get_always_answers(udp_sim):
    sim, conn = udp_sim("--speedup", "4", "--stream-rate", "4", lockstep=False)
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    set_iv = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    cases = [(2.0 ** 31, 60_000_000), (1e15, 60_000_000), (90e6, 60_000_000), (1.0, 1000),
             (-5.0, 1000), (500.0, 1000), (20_000.0, 20_000), (-1.0, -1), (0.0, 250_000)]
    for iv, want in cases:
        assert command(conn, set_iv, att, iv) == ACCEPTED, iv
        assert _interval(conn, att) == (ACCEPTED, want), iv
    # ids without a message: SET fails; GET answers 0 (not available) and FAILED
    assert command(conn, set_iv, 12345, 100_000) == FAILED
    assert _interval(conn, 12345) == (FAILED, 0)
    assert _interval(conn, 70_000) == (FAILED, 0)
    out, _ = sim.stop()
    assert "telemetry_error=" not in out and "MESSAGE_INTERVAL not sent" not in out


def test_get_home_position_and_request_message_242_answer_home(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    origin = (-35.363261, 149.165230, 584.0)                 # SimConfig's default home
    for cmd, p in ((mavlink.MAV_CMD_GET_HOME_POSITION, ()),
                   (mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HOME_POSITION,))):
        assert command(conn, cmd, *p) == ACCEPTED
        hp = wait_msg(conn, "HOME_POSITION", 10)
        assert hp.latitude == round(origin[0] * 1e7) and hp.longitude == round(origin[1] * 1e7)
        assert hp.altitude == pytest.approx(origin[2] * 1000, abs=1)
        assert (hp.x, hp.y, hp.z) == pytest.approx((0.0, 0.0, 0.0), abs=0.01)
    # GET_HOME_POSITION also sends the EKF origin, as ArduPilot does
    assert command(conn, mavlink.MAV_CMD_GET_HOME_POSITION) == ACCEPTED
    go = wait_msg(conn, "GPS_GLOBAL_ORIGIN", 10)
    assert go.latitude == round(origin[0] * 1e7)
    out, _ = sim.stop()
    assert "command 410 unsupported" not in out


def test_do_set_mode_needs_the_custom_mode_flag_like_set_mode(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, 0, GUIDED) == DENIED
    assert fresh_hb(conn).custom_mode == 0                   # still STABILIZE
    conn.mav.set_mode_send(1, 0, GUIDED)
    ack = wait_msg(conn, "COMMAND_ACK", 10, cond=lambda m: m.command == mavlink.MAVLINK_MSG_ID_SET_MODE)
    assert ack.result == DENIED
    assert fresh_hb(conn).custom_mode == 0
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED) == ACCEPTED
    assert fresh_hb(conn).custom_mode == GUIDED
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99) == FAILED


def test_each_distinct_refusal_reason_is_printed_once_and_all_are_counted(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    q = [1.0, 0.0, 0.0, 0.0]

    def att(mask):
        conn.mav.set_attitude_target_send(0, 1, 1, mask, q, 0, 0, 0, 0.5)

    for _ in range(3):
        att(0b111)                                           # STABILIZE: ignored
    assert set_mode(conn, GUIDED) == ACCEPTED
    for _ in range(3):
        att(0b111 | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
    for _ in range(2):
        conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    assert param(conn, "GUID_TIMEOUT", 99.0) == pytest.approx(3.0)      # refused, old value echoed
    assert param(conn, "GUID_TIMEOUT", 99.0) == pytest.approx(3.0)
    param(conn, "GUID_TIMEOUT")                              # everything before it was handled
    out, _ = sim.stop()
    for needle in ("SET_ATTITUDE_TARGET ignored in STABILIZE", "THROTTLE_IGNORE set",
                   "PARAM_REQUEST_READ of unknown 'NO_SUCH_PARAM'", "PARAM_SET refused"):
        assert out.count(needle) == 1, (needle, out)
    assert "bad_setpoint=6" in out and "bad_param=4" in out
