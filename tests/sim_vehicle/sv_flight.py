"""The GUIDED flight used by the UDP and serial end-to-end tests: arm, take off to 5 m, hold with
SET_ATTITUDE_TARGET for 10 s of simulated time, tilt, then stop and watch GUID_TIMEOUT."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import GUIDED, LockstepDriver, command, level_quat, send_att, set_interval, set_mode, wait_msg


def param(conn, name, value=None, timeout=10.0):
    if value is not None:
        conn.mav.param_set_send(1, 1, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32)
    else:
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    return wait_msg(conn, "PARAM_VALUE", timeout, cond=lambda m: m.param_id == name).param_value


def hover_free_running(conn, alt=10.0, streams=(("ATTITUDE", 5), ("LOCAL_POSITION_NED", 5))):
    """GUIDED, arm, take off and a position target ``alt`` m up, set up while an emulator started
    with --lockstep-start-wait holds at t = 0 (the target goes unanswered: then it free-runs), so
    whatever the load the vehicle reaches its hover at the same simulated time."""
    for name, hz in streams:
        assert set_interval(conn, name, hz) == mavlink.MAV_RESULT_ACCEPTED
    assert set_mode(conn, GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == mavlink.MAV_RESULT_ACCEPTED
    conn.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                0, 0, -alt, 0, 0, 0, 0, 0, 0, 0, 0)


def takeoff(conn, alt=5.0):
    assert set_interval(conn, "ATTITUDE", 50) == mavlink.MAV_RESULT_ACCEPTED
    assert set_interval(conn, "LOCAL_POSITION_NED", 50) == mavlink.MAV_RESULT_ACCEPTED
    assert set_interval(conn, "ATTITUDE_TARGET", 10) == mavlink.MAV_RESULT_ACCEPTED
    assert set_mode(conn, GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert command(conn, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == mavlink.MAV_RESULT_ACCEPTED
    return wait_msg(conn, "LOCAL_POSITION_NED", 30, cond=lambda m: m.z < -(alt - 0.1) and abs(m.vz) < 0.05)


def hold(conn, thrust_as_thrust: bool, seconds=10.0, drv=None):
    """Hold with a level quaternion (synchronising lock-step first); returns (start, end,
    max deviation m) of LOCAL_POSITION_NED and the driver."""
    hover = param(conn, "MOT_THST_HOVER") if thrust_as_thrust else None
    rec = {"dev": 0.0}

    def thrust(st):
        if not thrust_as_thrust:
            return 0.5                                  # climb rate zero
        lp = st.get("LOCAL_POSITION_NED")
        if lp is None or "ref" not in rec:
            return hover
        # the client closes its own altitude loop when thrust is thrust
        return min(max(hover + 0.08 * (lp.z - rec["ref"][2]) + 0.15 * lp.vz, 0.0), 1.0)

    def sp(st, tb):
        send_att(conn, tb, level_quat(), thrust(st))

    def until(st):
        lp = st.get("LOCAL_POSITION_NED")
        if lp is not None:
            if "ref" not in rec:
                rec["ref"] = (lp.x, lp.y, lp.z)
            r = rec["ref"]
            rec["dev"] = max(rec["dev"], math.dist((lp.x, lp.y, lp.z), r))
        return False

    if drv is None:
        drv = LockstepDriver(conn, period_ms=20)
        drv.sync(sp)
    drv.run(sp, until, seconds)
    return rec["ref"], drv.state["LOCAL_POSITION_NED"], rec["dev"], drv


def tilt(conn, drv, pitch_ned=0.0, roll_ned=0.0, seconds=2.0):
    start = {}

    def until(st):
        if "LOCAL_POSITION_NED" in st and not start:
            start["lp"] = st["LOCAL_POSITION_NED"]
        return False

    drv.run(lambda st, tb: send_att(conn, tb, level_quat(pitch_ned=pitch_ned, roll_ned=roll_ned), 0.5),
            until, seconds)
    return start["lp"], drv.state["LOCAL_POSITION_NED"], drv.state["ATTITUDE"]


def stop_and_wait_level(conn, drv):
    """Stop answering; returns (time of the last setpoint, the first ATTITUDE_TARGET after it
    reporting a level target)."""
    last_setpoint_ms = drv.next_ms - drv.period_ms
    m = wait_msg(conn, "ATTITUDE_TARGET", 30,
                 cond=lambda m: m.time_boot_ms > last_setpoint_ms and abs(m.q[1]) < 1e-4 and abs(m.q[2]) < 1e-4)
    return last_setpoint_ms, m
