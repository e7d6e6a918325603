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


def _set_interval(conn, msgid, interval_us, tries=4):
    """SET_MESSAGE_INTERVAL's ACK result, sent again when the ACK is lost (see _interval)."""
    for i in range(tries):
        try:
            return command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, interval_us, timeout=5.0)
        except AssertionError:
            if i == tries - 1:
                raise


def _interval(conn, msgid, tries=4):
    """GET_MESSAGE_INTERVAL's (ACK result, interval_us), asked again when an answer is lost, as a
    GCS does (UDP: with ATTITUDE at 1 kHz a loaded reader can fall behind the stream and the
    kernel drops datagrams past the socket's buffer)."""
    for i in range(tries):
        try:
            res = command(conn, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, msgid, timeout=5.0)
            mi = wait_msg(conn, "MESSAGE_INTERVAL", 5.0, cond=lambda m: m.message_id == msgid & 0xFFFF)
            return res, mi.interval_us
        except AssertionError:
            if i == tries - 1:
                raise


def test_set_message_interval_clamps_as_ardupilot_and_get_always_answers(udp_sim):
    # real time: the cases below set ATTITUDE to 1 kHz, which at --speedup 4 is 4,000 datagrams
    # a second that a loaded reader cannot keep up with (the kernel drops what its buffer cannot
    # hold, COMMAND_ACKs among them, however often they are asked for)
    sim, conn = udp_sim("--speedup", "1", "--stream-rate", "4", lockstep=False)
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    cases = [(2.0 ** 31, 60_000_000), (1e15, 60_000_000), (90e6, 60_000_000), (1.0, 1000),
             (-5.0, 1000), (500.0, 1000), (20_000.0, 20_000), (-1.0, -1), (0.0, 250_000)]
    for iv, want in cases:
        assert _set_interval(conn, att, iv) == ACCEPTED, iv
        assert _interval(conn, att) == (ACCEPTED, want), iv
    # ids without a message: SET fails; GET answers 0 (not available) and FAILED
    assert _set_interval(conn, 12345, 100_000) == FAILED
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


# --- NAV_TAKEOFF, HEARTBEAT / EXTENDED_SYS_STATE, AUTOPILOT_CAPABILITIES, arming checks ---------

TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF


def command_int(conn, cmd, frame, *params, timeout=10.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_int_send(conn.target_system or 1, 1, frame, cmd, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6])
    return wait_msg(conn, "COMMAND_ACK", timeout, cond=lambda m: m.command == cmd).result


def test_nav_takeoff_needs_land_complete_not_ground_contact(udp_sim):
    """takeoff.cpp Mode::do_user_takeoff: armed and ap.land_complete ("can't takeoff again"),
    not "on the ground". GUIDED thrust of 0.6 hover keeps the vehicle on the ground but is
    above MOT_THST_HOVER / 2, which clears land_complete: FAILED (ours took off). With the
    thrust at zero the land detector says landed again after 1 s and the takeoff is taken.
    GCS_MAVLINK_Copter::handle_MAV_CMD_NAV_TAKEOFF: COMMAND_INT in a frame other than
    GLOBAL_RELATIVE_ALT is DENIED."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert command(conn, TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == FAILED          # disarmed
    assert param(conn, "GUID_OPTIONS", 8) == 8
    hover = param(conn, "MOT_THST_HOVER")
    assert set_interval(conn, "LOCAL_POSITION_NED", 20) == ACCEPTED
    assert set_mode(conn, GUIDED) == ACCEPTED
    assert command(conn, ARM, 1) == ACCEPTED
    t0 = wait_msg(conn, "LOCAL_POSITION_NED", 10).time_boot_ms
    lp = stream_thrust(conn, 0.6 * hover, lambda m: is_lp(m) and m.time_boot_ms - t0 > 2000, 30)
    assert lp.z > -0.02                                                       # on the ground
    assert command(conn, TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == FAILED          # but not landed
    lp = stream_thrust(conn, 0.6 * hover, is_lp, 10)
    assert lp.z > -0.02 and armed(fresh_hb(conn))
    # thrust 0: the motors at their lower limit, land_complete 1 s later
    t0 = stream_thrust(conn, 0.0, is_lp, 10).time_boot_ms
    stream_thrust(conn, 0.0, lambda m: is_lp(m) and m.time_boot_ms - t0 > 2000, 30)
    assert command_int(conn, TAKEOFF, mavlink.MAV_FRAME_LOCAL_NED, 0, 0, 0, 0, 0, 0, 3.0) == DENIED
    assert command_int(conn, TAKEOFF, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, 0, 0, 0, 0, 0, 3.0) == ACCEPTED
    wait_msg(conn, "LOCAL_POSITION_NED", 30, cond=lambda m: m.z < -2.8)
    assert command(conn, TAKEOFF, 0, 0, 0, 0, 0, 0, 6.0) == FAILED          # flying


def test_heartbeat_system_status_and_landed_state_are_arducopters(udp_sim):
    """GCS_MAVLINK_Copter::vehicle_system_status: CRITICAL in a failsafe, STANDBY while
    land_complete (armed on the ground too), else ACTIVE; ::landed_state: ON_GROUND while
    land_complete, LANDING in LAND, TAKEOFF in GUIDED's takeoff until complete, else IN_AIR.
    Ours said ACTIVE whenever armed, never CRITICAL, and only ON_GROUND / IN_AIR from ground
    contact."""
    M = mavlink
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert set_interval(conn, "EXTENDED_SYS_STATE", 10) == ACCEPTED
    assert set_interval(conn, "LOCAL_POSITION_NED", 10) == ACCEPTED
    assert fresh_hb(conn).system_status == M.MAV_STATE_STANDBY
    assert set_mode(conn, GUIDED) == ACCEPTED
    assert command(conn, ARM, 1) == ACCEPTED
    hb = fresh_hb(conn)
    assert armed(hb) and hb.system_status == M.MAV_STATE_STANDBY            # armed, landed
    assert wait_msg(conn, "EXTENDED_SYS_STATE", 10).landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert command(conn, TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0) == ACCEPTED
    seen = {"ext": [], "hb": []}

    def record(m):
        if m.get_type() == "EXTENDED_SYS_STATE":
            seen["ext"].append(m.landed_state)
        elif m.get_type() == "HEARTBEAT" and m.get_srcSystem() == conn.target_system:
            seen["hb"].append((m.system_status, m.custom_mode, armed(m)))
        return m

    def until(pred, timeout):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            m = conn.recv_match(blocking=True, timeout=0.2)
            if m is not None and pred(record(m)):
                return m
        raise AssertionError(f"not within {timeout} s: {seen}")

    until(lambda m: m.get_type() == "EXTENDED_SYS_STATE" and m.landed_state == M.MAV_LANDED_STATE_IN_AIR, 30)
    lp = wait_msg(conn, "LOCAL_POSITION_NED", 10)
    assert lp.z < -4.0                                                        # complete near 5 m
    assert seen["ext"].count(M.MAV_LANDED_STATE_TAKEOFF) >= 10                # >= 1 s of take-off
    assert set(seen["ext"]) == {M.MAV_LANDED_STATE_TAKEOFF, M.MAV_LANDED_STATE_IN_AIR}
    assert seen["hb"] and all(s == M.MAV_STATE_ACTIVE for s, _, _ in seen["hb"])
    seen["ext"].clear()
    seen["hb"].clear()
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND) == ACCEPTED
    until(lambda m: m.get_type() == "HEARTBEAT" and not armed(m), 60)
    assert seen["ext"].count(M.MAV_LANDED_STATE_LANDING) >= 50                # the descent
    assert seen["ext"][-1] == M.MAV_LANDED_STATE_ON_GROUND
    assert seen["hb"][-1] == (M.MAV_STATE_STANDBY, LAND, False)
    # GCS failsafe (FS_GCS_ENABLE 2: LAND): CRITICAL until the GCS is heard again
    assert param(conn, "FS_GCS_ENABLE", 2) == 2
    assert param(conn, "FS_GCS_TIMEOUT", 2) == 2
    takeoff(conn, 3.0)
    conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = until(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == conn.target_system
               and m.system_status == M.MAV_STATE_CRITICAL, 30)
    assert hb.custom_mode == LAND and armed(hb)


def test_request_autopilot_capabilities_needs_param1_1(udp_sim):
    """GCS_Common.cpp handle_command_request_autopilot_capabilities: param1 must be 1, else
    FAILED and no AUTOPILOT_VERSION (ours answered whatever param1 said)."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    cap = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
    for p1 in (0, 2, 0.5):
        assert command(conn, cap, p1) == FAILED, p1
        fresh_hb(conn)                           # replies follow their ACK: none came before
    assert command(conn, cap, 1) == ACCEPTED
    av = wait_msg(conn, "AUTOPILOT_VERSION", 10)
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_arming_refuses_a_high_throttle_and_a_forced_arm_skips_it(udp_sim):
    """AP_Arming_Copter::arm_checks: "Throttle too high" for a positive pilot climb rate
    outside GUIDED (a GCS arming in GUIDED skips it); a forced arm (2989) skips arm_checks.
    Ours armed in ALT_HOLD at any throttle."""
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    alt_hold = 2
    assert command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, alt_hold) == ACCEPTED
    conn.mav.rc_channels_override_send(conn.target_system, 1, 0, 0, 1800, 0, 0, 0, 0, 0)
    fresh_hb(conn)
    assert command(conn, ARM, 1) == FAILED
    wait_text(conn, "Arm: Throttle too high")
    assert not armed(fresh_hb(conn))
    assert command(conn, ARM, 1, 2989) == ACCEPTED
    assert armed(fresh_hb(conn))
    assert command(conn, ARM, 0, 21196) == ACCEPTED
    assert set_mode(conn, GUIDED) == ACCEPTED
    assert command(conn, ARM, 1) == ACCEPTED                                  # GUIDED from a GCS
    assert armed(fresh_hb(conn))
