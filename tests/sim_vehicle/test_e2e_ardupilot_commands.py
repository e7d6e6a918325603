"""Commands answered as ArduCopter 4.x answers them (GCS_Common.cpp, AP_Arming_Copter.cpp),
end to end over UDP loopback with sim-vehicle in a subprocess: disarm only when landed
(land_complete) unless forced, ARM_DISARM param1 exactly 0 / 1, SET/GET_MESSAGE_INTERVAL clamps,
GET_HOME_POSITION, DO_SET_MODE needing MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, refusal logging."""

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import re

from sv_flight import param, takeoff
from sv_helpers import GUIDED, command, level_quat, send_att, set_interval, set_mode, wait_msg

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


def wait_text(conn, needle, timeout=10.0):
    return wait_msg(conn, "STATUSTEXT", timeout, cond=lambda m: needle in m.text)


def stream_thrust(conn, thrust, until, timeout, period_s=0.05):
    """Send a level SET_ATTITUDE_TARGET with ``thrust`` every ``period_s`` wall s (GUID_TIMEOUT
    must not end it) and read until ``until(msg)``; returns that message."""
    t_end = time.monotonic() + timeout
    next_send = 0.0
    while time.monotonic() < t_end:
        now = time.monotonic()
        if now >= next_send:
            send_att(conn, 0, level_quat(), thrust)
            next_send = now + period_s
        m = conn.recv_match(blocking=True, timeout=period_s)
        if m is not None and until(m):
            return m
    raise AssertionError(f"condition not met within {timeout} s of streaming thrust {thrust:.3f}")


def sim_time_of(sim, needle, timeout=10.0) -> float:
    """Simulated time (s) sim-vehicle printed with the status line containing ``needle``."""
    line = sim.read_line_with(needle, timeout)
    return float(re.search(r"t=([0-9.]+)s", line).group(1))


def is_lp(m):
    return m.get_type() == "LOCAL_POSITION_NED"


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


def test_guided_thrust_above_the_lower_limit_on_the_ground_is_not_landed_and_land_disarms(udp_sim):
    """land_detector.cpp update_land_detector: land_complete needs the motors at their lower
    limit. GUIDED thrust of 0.8 hover puts the vehicle down and keeps the motors turning: not
    landed however long it sits (no unforced disarm, no auto-disarm); LAND idles them and
    ends disarmed by itself."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert param(conn, "GUID_OPTIONS", 8) == 8             # thrust is thrust
    assert param(conn, "DISARM_DELAY", 2) == 2
    hover = param(conn, "MOT_THST_HOVER")
    takeoff(conn, 2.0)
    thrust = 0.8 * hover
    lp = stream_thrust(conn, thrust, lambda m: is_lp(m) and m.z > -0.02 and abs(m.vz) < 0.01, 60)
    t0 = lp.time_boot_ms
    # on the ground for the land detector's 1 s + DISARM_DELAY 2 s + 2 s
    stream_thrust(conn, thrust, lambda m: is_lp(m) and m.time_boot_ms - t0 > 5000, 60)
    hb = stream_thrust(conn, thrust, lambda m: m.get_type() == "HEARTBEAT", 10)
    assert armed(hb)
    assert command(conn, ARM, 0) == FAILED                 # flying, as far as it knows
    lp = stream_thrust(conn, thrust, is_lp, 10)
    assert lp.z > -0.02                                    # still on the ground
    hb = stream_thrust(conn, thrust, lambda m: m.get_type() == "HEARTBEAT", 10)
    assert armed(hb)
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND) == ACCEPTED
    wait_text(conn, "Disarming motors (landed)", 20)
    wait_disarmed(conn, 10)
    out, _ = sim.stop()
    assert "Disarm: not landed" in out and "auto-disarm" not in out


def test_disarm_delay_runs_on_land_complete_even_with_the_motors_turning(udp_sim):
    """motors.cpp auto_disarm_check: DISARM_DELAY s of land_complete with the pilot's throttle
    at zero disarm, whatever the motors do: GUIDED thrust of 0.4 hover (under MOT_THST_HOVER / 2,
    which would clear land_complete) on the ground disarms 2 s after arming."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert param(conn, "GUID_OPTIONS", 8) == 8
    assert param(conn, "DISARM_DELAY", 2) == 2
    hover = param(conn, "MOT_THST_HOVER")
    pwm_min, pwm_max = param(conn, "MOT_PWM_MIN"), param(conn, "MOT_PWM_MAX")
    pwm_idle = pwm_min + param(conn, "MOT_SPIN_ARM") * (pwm_max - pwm_min)
    assert set_interval(conn, "SERVO_OUTPUT_RAW", 20) == ACCEPTED
    assert set_mode(conn, GUIDED) == ACCEPTED
    assert command(conn, ARM, 1) == ACCEPTED
    t_arm = sim_time_of(sim, "Arming motors")
    turning = []

    def until(m):
        if m.get_type() == "SERVO_OUTPUT_RAW" and m.servo1_raw > pwm_idle + 50:
            turning.append(m.time_usec * 1e-6)             # above ground idle
        return m.get_type() == "STATUSTEXT" and "Disarming motors (auto-disarm)" in m.text

    stream_thrust(conn, 0.4 * hover, until, 30)
    t_off = sim_time_of(sim, "Disarming motors (auto-disarm)")
    assert t_off - t_arm == pytest.approx(2.0, abs=0.15)   # the autopilot's 10 Hz tick
    assert turning and turning[-1] <= t_off and turning[-1] - turning[0] > 1.0
    wait_disarmed(conn, 10)


def test_force_arm_is_2989_or_21196_and_a_forced_disarm_needs_21196(udp_sim):
    """GCS.h / GCS_Common.cpp handle_command_component_arm_disarm (ArduPilot 4.x): param2
    magic_force_arm_value 2989 or magic_force_arm_disarm_value 21196 arm past the checks (here
    LAND, which does not allow arming); only 21196 forces a disarm."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND) == ACCEPTED
    assert command(conn, ARM, 1) == FAILED                 # Arm: Mode not armable
    assert command(conn, ARM, 1, 1234) == FAILED           # not a magic value
    for code in (2989, 21196):
        assert command(conn, ARM, 1, code) == ACCEPTED, code
        wait_text(conn, "Arming motors")
        wait_text(conn, "Disarming motors (landed)")       # LAND on the ground: land_complete
    takeoff(conn, 3.0)
    assert command(conn, ARM, 0, 2989) == FAILED           # 2989 does not force a disarm
    lp = wait_msg(conn, "LOCAL_POSITION_NED", 10)
    assert lp.z < -2.5 and armed(fresh_hb(conn))
    assert command(conn, ARM, 0, 21196) == ACCEPTED
    assert not armed(fresh_hb(conn))
    out, _ = sim.stop()
    assert out.count("Arming motors") == 3 and out.count("Disarm: not landed") == 1


def test_request_message_for_an_id_it_cannot_send_is_failed_as_ardupilot(udp_sim):
    """GCS_Common.cpp handle_command_request_message: an id mapping to no ap_message is
    MAV_RESULT_FAILED (the command is supported; UNSUPPORTED is for unknown commands)."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    req = mavlink.MAV_CMD_REQUEST_MESSAGE
    for msgid in (12345, mavlink.MAVLINK_MSG_ID_WIND_COV, 2 ** 24 - 1, 0x7FFFFFFF):
        assert command(conn, req, msgid) == FAILED, msgid
    assert command(conn, req, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACCEPTED
    wait_msg(conn, "AUTOPILOT_VERSION", 10)
    assert command(conn, 31337) == UNSUPPORTED
    out, _ = sim.stop()
    assert "command 512 unsupported" not in out
