"""``sim-vehicle --autopilot px4`` meets PX4 1.16's MAVLink contract, over real loopback UDP with a
plain pymavlink client (what PX4's source and the real 1.16 SITL log say it does; see
sim_vehicle/README.md "PX4 personality"): HEARTBEAT, parameters, arming only where PX4 arms,
OFFBOARD entry only with a live setpoint stream, the stream-loss fallback, takeoff, attitude
setpoints at hover thrust, a pilot's mode change, landing and disarm by the land detector."""

from __future__ import annotations

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as M

from px4_helpers import ALTCTL, HOLD, LAND, OFFBOARD, POSCTL, Px4, quat_from_euler

ACCEPTED = M.MAV_RESULT_ACCEPTED
TEMP_REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED
ARM_DENIED = "Arming denied: Resolve system health failures first"
RATES = 0x07


def as_ground_station(v) -> None:
    """The client sends a MAV_TYPE_GCS HEARTBEAT (every 0.3 s wall) as MAVSDK does: PX4 sends
    STATUSTEXT only to a link that heard one in the last 2.5 s (of simulated time, hence the
    margin for --speedup)."""
    last = [0.0]

    def beat():
        now = time.monotonic()
        if now - last[0] >= 0.3:
            last[0] = now
            v.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    v.also = beat
    beat()
    v.pump(0.2)


@pytest.fixture
def px4():
    made = []

    def start(*extra, **kw):
        v = Px4(*extra, **kw)
        made.append(v)
        as_ground_station(v)
        return v

    yield start
    for v in made:
        v.close()


def bytewise_int(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


def test_heartbeat_is_px4s_and_boots_in_hold(px4):
    v = px4()
    hb = v.hb
    assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (2, 12, 1, 1)
    assert hb.custom_mode == HOLD and hb.base_mode == 0x1D          # as the real SITL log
    assert hb.system_status == M.MAV_STATE_STANDBY and hb.mavlink_version == 3


def test_parameters_int32_bytewise_and_live(px4):
    v = px4()
    p = v.param("COM_OBL_RC_ACT")
    assert p.param_type == M.MAV_PARAM_TYPE_INT32 and bytewise_int(p.param_value) == 0
    f = v.param("COM_OF_LOSS_T")
    assert f.param_type == M.MAV_PARAM_TYPE_REAL32 and f.param_value == pytest.approx(1.0)
    hover = v.param("MPC_THR_HOVER").param_value
    assert 0.1 < hover < 0.8
    # set an INT32 the way MAVSDK / QGC do: its bytes in the float
    raw = struct.unpack("<f", struct.pack("<i", 4))[0]
    v.conn.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", raw, M.MAV_PARAM_TYPE_INT32)
    echo = v.wait("PARAM_VALUE", cond=lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert bytewise_int(echo.param_value) == 4
    # the whole list, each index once
    v.conn.mav.param_request_list_send(1, 1)
    first = v.wait("PARAM_VALUE")
    seen = {first.param_index}
    while len(seen) < first.param_count:
        seen.add(v.wait("PARAM_VALUE").param_index)
    assert seen == set(range(first.param_count))
    names = set()
    for i in range(first.param_count):
        v.conn.mav.param_request_read_send(1, 1, b"", i)
        names.add(v.wait("PARAM_VALUE", cond=lambda m, i=i: m.param_index == i).param_id)
    assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "MIS_TAKEOFF_ALT", "THR_MDL_FAC"} <= names


def test_start_up_arming_refused_until_ekf2_has_a_position(px4):
    """PX4's start-up (the real SIH log: home at 4.47 s): no home, no global position, the
    pre-arm health bit clear and arming denied; then all of them."""
    v = px4(warmup=None)
    sys0 = v.wait("SYS_STATUS")
    assert v.latest("ATTITUDE").time_boot_ms < 4000        # read well before the start-up ends
    assert not sys0.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    assert not sys0.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS
    assert v.arm() == TEMP_REJECTED
    v.until(lambda s: any(ARM_DENIED in t for t in s.texts), 5, "the arming refusal text")
    home = v.wait("HOME_POSITION", 30)
    assert home.time_usec == pytest.approx(4.5e6, abs=0.05e6)      # the real SIH: 4.47 s
    gp = v.wait("GLOBAL_POSITION_INT", 10)
    assert abs(gp.lat - 473977420) < 2000 and abs(gp.lon - 85455940) < 3000      # PX4 SITL's origin
    st = v.wait("SYS_STATUS", 10, cond=lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    assert st.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS
    assert v.wait("GPS_RAW_INT").fix_type == 3
    assert v.arm() == ACCEPTED
    v.until(lambda s: s.armed, 5, "armed in the HEARTBEAT")


def test_offboard_needs_a_live_stream_ack_accepted_without_change(px4):
    """Disarmed, DO_SET_MODE OFFBOARD without setpoints is ACCEPTED and the HEARTBEAT shows
    OFFBOARD at once (base_mode 0x01: no offboard control mode yet; as PX4 SITL); the arm then
    fails (the intended mode cannot run); with setpoints flowing it stays in OFFBOARD."""
    v = px4()
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.pump(1.5)
    assert v.hb.custom_mode == OFFBOARD and v.hb.base_mode == 0x01
    assert v.arm() == TEMP_REJECTED
    v.until(lambda s: any(ARM_DENIED in t for t in s.texts), 5, "the arming refusal text")
    assert not v.armed
    v.stream(lambda s: s.send_position(0.0, 0.0, 0.0), hz=10)
    v.wait_mode(OFFBOARD, 10)
    # back to Hold for the arming (PX4 arms in OFFBOARD with a stream too; the companion arms in Hold)
    v.stream(None)
    assert v.set_mode(HOLD) == ACCEPTED
    v.wait_mode(HOLD, 5)


def test_takeoff_to_mis_takeoff_alt_then_offboard_position_attitude_and_stream_loss(px4):
    v = px4()
    v.takeoff_and_hold()
    lp = v.wait("LOCAL_POSITION_NED")
    tko = v.param("MIS_TAKEOFF_ALT").param_value
    assert -lp.z == pytest.approx(tko, abs=0.5)
    assert v.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_IN_AIR
    # armed, no stream: refused (after the MAVLink receiver's own ACCEPTED, as PX4 since
    # 2025-04), and the HEARTBEAT says Hold
    n = len(v.acks)
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.until(lambda s: len([a for a in s.acks[n:] if a.command == M.MAV_CMD_DO_SET_MODE]) >= 2, 5,
            "Commander's own ACK")
    assert [a.result for a in v.acks[n:] if a.command == M.MAV_CMD_DO_SET_MODE] == [ACCEPTED, TEMP_REJECTED]
    v.pump(1.2)
    assert v.hb.custom_mode == HOLD
    # stream at 20 Hz for 1 s, then switch: OFFBOARD, holding the setpoint
    v.stream(lambda s: s.send_position(1.0, -1.0, -3.0, 0.0), hz=20)
    v.pump(1.0)
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.wait_mode(OFFBOARD, 5)
    assert v.hb.base_mode == 0x91                                     # as the real SITL log
    def settled(s):
        lp = s.latest("LOCAL_POSITION_NED")
        return math.dist((lp.x, lp.y, lp.z), (1.0, -1.0, -3.0)) < 0.3 and math.hypot(lp.vx, lp.vy, lp.vz) < 0.1
    v.until(settled, 30, "holding the position setpoint within 0.3 m")
    # attitude setpoints, level at MPC_THR_HOVER: it hovers (no climb, no sink)
    hover = v.param("MPC_THR_HOVER").param_value
    q = quat_from_euler(0.0, 0.0, 0.0)
    v.stream(lambda s: s.send_attitude(q, hover), hz=50)
    v.pump(1.0)
    z0 = v.latest("LOCAL_POSITION_NED").z
    v.pump(2.0)
    lp = v.latest("LOCAL_POSITION_NED")
    assert v.hb.custom_mode == OFFBOARD
    assert abs(lp.z - z0) < 0.6 and abs(lp.vz) < 0.3
    # the same at more thrust climbs
    v.stream(lambda s: s.send_attitude(q, min(hover + 0.15, 1.0)), hz=50)
    v.until(lambda s: s.latest("LOCAL_POSITION_NED").vz < -0.5, 5, "a climb at thrust above hover")
    # back to a position, then the stream stops: COM_OBL_RC_ACT 0 -> Position mode, not before
    # COM_OF_LOSS_T (1 s) of simulated time (PX4 SITL's log: 1.06-1.10 s)
    v.stream(lambda s: s.send_position(1.0, -1.0, -3.0, 0.0), hz=20)
    v.pump(1.0)
    v.stream(None)
    tb_last = v.latest("ATTITUDE").time_boot_ms
    v.until(lambda s: any("Failsafe" in t for t in s.texts), 10, "the offboard loss failsafe")
    dt_s = (v.latest("ATTITUDE").time_boot_ms - tb_last) / 1000.0
    assert 1.0 <= dt_s <= 4.0, dt_s
    v.wait_mode(POSCTL, 5)
    assert v.armed
    # Position mode with nobody at the sticks holds where it is
    lp0 = v.latest("LOCAL_POSITION_NED")
    v.pump(2.0)
    lp1 = v.latest("LOCAL_POSITION_NED")
    assert math.dist((lp0.x, lp0.y, lp0.z), (lp1.x, lp1.y, lp1.z)) < 1.0
    # the user's intention is still OFFBOARD (failsafe.cpp's mode fallback): setpoints flowing
    # again put it back in OFFBOARD
    v.stream(lambda s: s.send_position(1.0, -1.0, -3.0, 0.0), hz=20)
    v.wait_mode(OFFBOARD, 5)


def test_pilot_mode_change_leaves_offboard_and_land_disarms(px4):
    v = px4(gcs=True)
    v.takeoff_and_hold()
    v.stream(lambda s: s.send_position(0.0, 0.0, -3.0, 0.0), hz=20)
    v.pump(1.0)
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.wait_mode(OFFBOARD, 5)
    # a ground station (the other link) asks Hold: it leaves OFFBOARD while setpoints still flow
    assert v.gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=10) is not None   # its reply address
    v.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3,
                                0, 0, 0, 0)
    v.wait_mode(HOLD, 5)
    v.pump(1.5)
    assert v.hb.custom_mode == HOLD
    v.stream(None)
    assert v.command(M.MAV_CMD_NAV_LAND) == ACCEPTED
    v.wait_mode(LAND, 5)
    assert v.wait("EXTENDED_SYS_STATE", cond=lambda m: m.landed_state == M.MAV_LANDED_STATE_LANDING)
    v.until(lambda s: not s.armed, 40, "disarmed by the land detector")
    assert any("Landing detected" in t for t in v.texts) and any("Disarmed by landing" in t for t in v.texts)
    v.wait_mode(HOLD, 5)
    assert v.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND
    # the ground-station link carries PX4's "normal" streams (read fresh: what queued while this
    # client was not reading overflowed its socket)
    while v.gcs.recv_match(blocking=False) is not None:
        pass
    n = 0
    t0 = None
    while n < 60:
        m = v.gcs.recv_match(type="ATTITUDE", blocking=True, timeout=5)
        assert m is not None
        t0 = m.time_boot_ms if t0 is None else t0
        n += 1
    rate = (n - 1) / ((m.time_boot_ms - t0) / 1000.0)
    assert 40 <= rate <= 60, rate


def test_disarm_in_the_air_refused_unless_forced_and_fallback_param(px4):
    v = px4()
    raw = struct.unpack("<f", struct.pack("<i", 1))[0]          # COM_OBL_RC_ACT 1: Altitude mode
    v.conn.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", raw, M.MAV_PARAM_TYPE_INT32)
    v.wait("PARAM_VALUE", cond=lambda m: m.param_id == "COM_OBL_RC_ACT")
    v.takeoff_and_hold()
    assert v.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == TEMP_REJECTED
    assert v.armed
    v.stream(lambda s: s.send_position(0.0, 0.0, -3.0, 0.0), hz=20)
    v.pump(1.0)
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.wait_mode(OFFBOARD, 5)
    v.stream(None)
    v.wait_mode(ALTCTL, 10)
    assert v.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == ACCEPTED
    v.until(lambda s: not s.armed, 5, "disarmed by force")


def rate_hz(v, mtype: str, n: int) -> float:
    """Messages per second of simulated time (their time_boot_ms), n of them."""
    first = v.wait(mtype, 10)
    last = first
    for _ in range(n - 1):
        last = v.wait(mtype, 10)
    return (n - 1) / ((last.time_boot_ms - first.time_boot_ms) / 1000.0)


def count_over(v, types, sim_s: float) -> dict:
    """How many of each of ``types`` arrive while ATTITUDE's time_boot_ms advances ``sim_s``."""
    counts = dict.fromkeys(types, 0)
    t0 = v.wait("ATTITUDE", 10).time_boot_ms
    t_end = time.monotonic() + 60.0
    while time.monotonic() < t_end:
        m = v._one(1.0)
        if m is None:
            continue
        t = m.get_type()
        if t == "ATTITUDE" and m.time_boot_ms - t0 >= sim_s * 1000:
            return counts
        if t in counts:
            counts[t] += 1
    raise AssertionError(f"ATTITUDE did not advance {sim_s} s within 60 s")


def test_onboard_stream_rates(px4):
    """PX4's "onboard" stream set on the API link (mavlink_main.cpp)."""
    v = px4()
    assert rate_hz(v, "ATTITUDE", 200) == pytest.approx(100, rel=0.1)
    assert rate_hz(v, "GLOBAL_POSITION_INT", 100) == pytest.approx(50, rel=0.1)
    assert rate_hz(v, "LOCAL_POSITION_NED", 60) == pytest.approx(30, rel=0.1)
    counts = count_over(v, ("SYS_STATUS", "HEARTBEAT", "EXTENDED_SYS_STATE", "GPS_RAW_INT"), 4.0)
    assert counts["SYS_STATUS"] == pytest.approx(20, abs=2)
    assert counts["EXTENDED_SYS_STATE"] == pytest.approx(20, abs=2)
    assert counts["GPS_RAW_INT"] == pytest.approx(20, abs=2)
    assert counts["HEARTBEAT"] == pytest.approx(4, abs=1)
    # SET_MESSAGE_INTERVAL on this link
    assert v.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000) == ACCEPTED
    assert rate_hz(v, "LOCAL_POSITION_NED", 60) == pytest.approx(50, rel=0.1)
    assert v.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACCEPTED
    av = v.wait("AUTOPILOT_VERSION", 5)
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE


def test_px4_option_mistakes_are_one_line_exit_2():
    import subprocess
    import sys
    for argv, needle in ((["--lockstep", "--lockstep-timeout", "0"], "--lockstep-timeout"),
                         (["--offboard-port", "70000"], "0..65535"),
                         (["--out", "127.0.0.1:14550"], "--out")):
        r = subprocess.run([sys.executable, "-m", "sim_vehicle", "--autopilot", "px4", "--duration", "1", *argv],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, (argv, r.stdout, r.stderr)
        assert needle in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_port_in_use_is_refused():
    import socket
    import subprocess
    import sys
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        port = s.getsockname()[1]
        r = subprocess.run([sys.executable, "-m", "sim_vehicle", "--autopilot", "px4", "--duration", "1",
                            "--offboard-local-port", str(port), "--gcs-port", "0"],
                           capture_output=True, text=True, timeout=120)
    finally:
        s.close()
    assert r.returncode == 2 and "already in use" in r.stderr and "Traceback" not in r.stderr


def test_velocity_and_body_rate_setpoints(px4):
    """MAVSDK's set_velocity_ned (velocity + yaw, LOCAL_NED) and set_attitude_rate (ATTITUDE_IGNORE,
    body rates + thrust), as PX4 flies them in OFFBOARD."""
    v = px4()
    v.takeoff_and_hold()
    vel_mask = 0b100111000111          # velocity + yaw

    def vel(s):
        s.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, vel_mask, 0, 0, 0,
                                                      1.0, 0.0, 0.0, 0, 0, 0, 0.0, 0)
    v.stream(vel, hz=20)
    v.pump(1.0)
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.wait_mode(OFFBOARD, 5)
    v.until(lambda s: abs(s.latest("LOCAL_POSITION_NED").vx - 1.0) < 0.15
            and abs(s.latest("LOCAL_POSITION_NED").vz) < 0.2, 20, "1 m/s north")
    hover = v.param("MPC_THR_HOVER").param_value
    yaw_rate = 0.5

    def rates(s):
        s.conn.mav.set_attitude_target_send(0, 1, 1, M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, [1, 0, 0, 0],
                                            0.0, 0.0, yaw_rate, hover)
    v.stream(rates, hz=50)
    v.until(lambda s: abs(s.latest("ATTITUDE").yawspeed - yaw_rate) < 0.1, 10, "the body yaw rate")
    v.stream(lambda s: s.send_position(0.0, 0.0, -3.0, 0.0), hz=20)
    v.until(lambda s: abs(s.latest("ATTITUDE").yawspeed) < 0.1 and s.latest("LOCAL_POSITION_NED").z < -2.0, 20,
            "back to a position hold")
    assert v.hb.custom_mode == OFFBOARD and v.armed


def test_bad_input_is_counted_and_the_vehicle_flies_on(px4):
    """Garbage, truncated packets, NaN setpoints, unsupported frames and commands, a NaN PARAM_SET:
    dropped and counted, never a crash; the HEARTBEAT keeps coming and the vehicle still arms."""
    v = px4()
    for junk in (b"\x00" * 10, b"\xfd\x09garbage", bytes(range(256)), b"\xfe"):
        v.conn.write(junk)          # to the vehicle's address, as pymavlink replies
    nan = float("nan")
    v.conn.mav.set_attitude_target_send(0, 1, 1, RATES, [nan, 0, 0, 0], 0, 0, 0, 0.5)
    v.conn.mav.set_attitude_target_send(0, 1, 1, RATES, [1, 0, 0, 0], 0, 0, 0, nan)
    v.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_GLOBAL, 0, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0)
    v.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111111, 0, 0, 0,
                                                  0, 0, 0, 0, 0, 0, 0, 0)
    v.conn.mav.param_set_send(1, 1, b"MPC_THR_HOVER", nan, M.MAV_PARAM_TYPE_REAL32)
    echo = v.wait("PARAM_VALUE", cond=lambda m: m.param_id == "MPC_THR_HOVER")
    assert 0.1 < echo.param_value < 0.8                                  # unchanged
    assert v.command(31999) == M.MAV_RESULT_UNSUPPORTED
    assert v.command(M.MAV_CMD_COMPONENT_ARM_DISARM, nan) != ACCEPTED
    v.wait("HEARTBEAT", 5)
    v.pump(1.5)
    assert v.hb.custom_mode == HOLD                                       # no setpoint counted
    assert v.arm() == ACCEPTED
    out, err = v.sim.stop()
    assert "Traceback" not in out + err
    stats = next(line for line in out.splitlines() if "stats" in line)
    assert "bad_setpoint=" in stats and "bad_setpoint=0" not in stats, stats


def test_speedup_runs_simulated_time_faster(px4):
    v = px4("--speedup", "3")
    a = v.wait("ATTITUDE", 10)
    t0 = time.monotonic()
    b = v.wait("ATTITUDE", 10, cond=lambda m: m.time_boot_ms - a.time_boot_ms >= 6000)
    assert b.time_boot_ms - a.time_boot_ms >= 6000
    assert time.monotonic() - t0 < 5.0          # 6 s of simulated time in 2 s of wall time, with margin


def test_servo_outputs_follow_thr_mdl_fac(px4):
    """SERVO_OUTPUT_RAW in hover: PWM 1000 + 1000 u with PX4's thrust model thrust = (1 - f) u + f u^2
    (THR_MDL_FAC f): u = the hover thrust at f = 0, its square root at f = 1."""
    v = px4()
    v.takeoff_and_hold()
    hover = v.param("MPC_THR_HOVER").param_value

    def mean_pwm():
        vals = []
        for _ in range(20):
            m = v.wait("SERVO_OUTPUT_RAW", 5)
            vals.append((m.servo1_raw + m.servo2_raw + m.servo3_raw + m.servo4_raw) / 4.0)
        return sum(vals) / len(vals)
    assert mean_pwm() == pytest.approx(1000 + 1000 * hover, abs=40)
    v.conn.mav.param_set_send(1, 1, b"THR_MDL_FAC", 1.0, M.MAV_PARAM_TYPE_REAL32)
    v.wait("PARAM_VALUE", cond=lambda m: m.param_id == "THR_MDL_FAC" and m.param_value == 1.0)
    assert mean_pwm() == pytest.approx(1000 + 1000 * math.sqrt(hover), abs=40)


def test_return_climbs_comes_home_lands_and_disarms(px4):
    """MAV_CMD_NAV_RETURN_TO_LAUNCH: AUTO.RTL climbs to RTL_RETURN_ALT, flies home, lands; the land
    detector disarms it."""
    v = px4()
    v.conn.mav.param_set_send(1, 1, b"RTL_RETURN_ALT", 4.0, M.MAV_PARAM_TYPE_REAL32)
    v.wait("PARAM_VALUE", cond=lambda m: m.param_id == "RTL_RETURN_ALT")
    v.takeoff_and_hold()
    v.stream(lambda s: s.send_position(4.0, 0.0, -3.0, 0.0), hz=20)
    v.pump(1.0)
    assert v.set_mode(OFFBOARD) == ACCEPTED
    v.until(lambda s: s.latest("LOCAL_POSITION_NED").x > 3.5, 30, "4 m north")
    v.stream(None)
    assert v.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
    v.wait_mode(0x05040000, 5)
    assert any("Returning to launch" in t for t in v.texts)
    v.until(lambda s: s.latest("LOCAL_POSITION_NED").z < -3.7, 20, "the climb to RTL_RETURN_ALT")
    v.until(lambda s: abs(s.latest("LOCAL_POSITION_NED").x) < 1.0, 30, "back over home")
    v.until(lambda s: not s.armed, 60, "landed and disarmed")
    lp = v.latest("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 1.5 and abs(lp.z) < 0.3
