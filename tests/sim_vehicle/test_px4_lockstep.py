"""`sim-vehicle --autopilot px4 --lockstep` (docs/lockstep.md, its PX4 section), driven by a
scripted lock-step client over UDP loopback: PX4's flow (arm in Hold, MAV_CMD_NAV_TAKEOFF,
OFFBOARD on the setpoint stream, AUTO.LAND) answered frame by frame from boot.

- rule 6: the same seed gives the same truth, to the last digit, whatever the client's wall
  timing: run b answers after random wall delays and sends extra commands after its answers
  (the emulator applies what a lock-step peer sends after an answer at the next awaited
  frame, so a command's simulated time does not depend on when it arrives);
- PX4's rules in simulated time: the 4.5 s start-up (an arm before it is refused), the
  take-off's COM_SPOOLUP_TIME, the land detector's disarm;
- rule 8: AUTO.LAND ends lock-step at once (no wait for an answer that never comes);
- rule 4: a peer that stops answering is dropped after --lockstep-timeout and COM_OF_LOSS_T
  then applies in simulated time (Position mode 1.08 s after the last setpoint)."""

from __future__ import annotations

import math
import random
import re
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import LockstepDriver, SimProc, connect, free_udp_port, level_quat, send_att, wait_msg

pytestmark = pytest.mark.e2e
MSG = mavlink
OFFBOARD, LAND, POSCTL, TAKEOFF = (6, 0), (4, 6), (3, 0), (4, 2)
HOVER = 0.306          # MPC_THR_HOVER of the default vehicle (the emulator's PX4 table)


def cm(main_sub):
    return main_sub[0] << 16 | main_sub[1] << 24


def _cmd(conn, cmd, *p):
    p = [*p, *[0.0] * (7 - len(p))]
    conn.mav.command_long_send(1, 1, cmd, 0, *p)


def _mode(conn, main_sub):
    _cmd(conn, MSG.MAV_CMD_DO_SET_MODE, MSG.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *main_sub)


def _setup(conn):
    """At t = 0, during --lockstep-start-wait: 50 Hz ATTITUDE and LOCAL_POSITION_NED."""
    wait_msg(conn, "HEARTBEAT", 60)
    conn.target_system = 1
    for name in ("ATTITUDE", "LOCAL_POSITION_NED"):
        msgid = getattr(MSG, f"MAVLINK_MSG_ID_{name}")
        for _ in range(30):          # (the first tries may come before the emulator listens)
            _cmd(conn, MSG.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 20000)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
            if ack is not None and ack.command == MSG.MAV_CMD_SET_MESSAGE_INTERVAL:
                assert ack.result == 0
                break
        else:
            raise AssertionError(f"no answer to SET_MESSAGE_INTERVAL {name}")


def px4_flight(tmp_path, tag, loaded: bool, extra=()):
    """Fly PX4's flow lock-stepped from boot; returns (truth text, sim output, answers)."""
    port = free_udp_port()
    truth = tmp_path / f"truth_{tag}.csv"
    sim = SimProc(["--autopilot", "px4", "--lockstep", "--lockstep-start-wait", "30", "--offboard-port", str(port),
                   "--offboard-local-port", "0", "--gcs-port", "0", "--seed", "3", "--duration", "23",
                   "--truth", str(truth), "--truth-rate", "100", "--lockstep-timeout", "3", *extra], ready=False)
    rng = random.Random(tag)
    conn = connect(f"udpin:127.0.0.1:{port}")
    done = {}
    try:
        _setup(conn)
        send_att(conn, 0, level_quat(), HOVER)       # lock-step from t = 0
        drv = LockstepDriver(conn, period_ms=20)
        drv.next_ms = 20

        def sp(st, tb):
            if loaded:
                time.sleep(rng.uniform(0.0, 0.006))   # a client that answers late in wall time
            lp = st.get("LOCAL_POSITION_NED")
            thrust, pitch = HOVER, 0.0
            if lp is not None and tb >= 11000:
                # a feedback law on the noisy telemetry: altitude hold at 2.5 m + a pitch sweep
                thrust = min(max(HOVER + 0.15 * (2.5 + lp.z) + 0.1 * lp.vz, 0.0), 1.0)
                pitch = math.radians(3) * math.sin(tb / 400.0)
            send_att(conn, tb, level_quat(pitch_ned=pitch), thrust)
            # the commands after the answer, as mavobs sends DO_SET_MODE OFFBOARD once its
            # setpoints have streamed a second; run b sends them later in wall time
            if loaded:
                time.sleep(rng.uniform(0.0, 0.004))
            if tb >= 2000 and "early" not in done:
                done["early"] = tb                    # before PX4's 4.5 s start-up: refused
                _cmd(conn, MSG.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if tb >= 5000 and "arm" not in done:
                done["arm"] = tb
                _cmd(conn, MSG.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if tb >= 5200 and "takeoff" not in done:
                done["takeoff"] = tb
                _cmd(conn, MSG.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan, math.nan)
            if tb >= 11000 and "offboard" not in done:
                done["offboard"] = tb
                _mode(conn, OFFBOARD)
            if loaded and tb % 500 == 0:
                # more traffic: applied at the next awaited frame, changes nothing
                _cmd(conn, MSG.MAV_CMD_GET_MESSAGE_INTERVAL, MSG.MAVLINK_MSG_ID_ATTITUDE)

        drv.run(sp, lambda st: False, 13.9, wall_timeout=120)
        # the last frame unanswered: AUTO.LAND instead (rule 8: lock-step ends at once)
        _mode(conn, LAND)
        assert sim.wait(60) == 0
        out, _ = sim.stop()
    finally:
        sim.stop()
        conn.close()
    return truth.read_text(), out, drv.sent


def _rows(text):
    rows = text.splitlines()
    head = rows[0].split(",")
    return head, [r.split(",") for r in rows[1:]]


def test_px4_lockstep_same_seed_same_flight_whatever_the_wall_timing(tmp_path):
    a, out_a, n_a = px4_flight(tmp_path, "a", loaded=False)
    b, out_b, n_b = px4_flight(tmp_path, "b", loaded=True)
    head, rows = _rows(a)
    ci, ca, cz = head.index("mode"), head.index("armed"), head.index("z")
    modes = []
    for r in rows:
        if not modes or modes[-1] != int(r[ci]):
            modes.append(int(r[ci]))
    # PX4's flow in simulated time: the early arm refused (start-up), Hold -> Takeoff -> Hold ->
    # Offboard -> Land, disarmed by the land detector before --duration (then OFFBOARD, disarmed:
    # PX4 goes back to the last armable mode asked, as a real PX4 SITL did)
    assert "Arming denied" in out_a and "Armed by external command" in out_a, out_a
    hold = cm((4, 3))
    assert modes == [hold, cm(TAKEOFF), hold, cm(OFFBOARD), cm(LAND), cm(OFFBOARD)], [hex(m) for m in modes]
    assert max(float(r[cz]) for r in rows) > 2.0 and rows[-1][ca] == "0"
    assert "Disarmed by landing" in out_a
    # the take-off waited COM_SPOOLUP_TIME (1 s) after the arm: still on the ground 0.9 s after it
    t_arm = float(re.search(r"t=([0-9.]+)s Armed by external command", out_a).group(1))
    z_at = {round(float(r[0]), 2): float(r[cz]) for r in rows}
    assert z_at[round(t_arm + 0.9, 2)] - z_at[round(t_arm, 2)] < 0.01
    assert "lock-step peer silent" not in out_a + out_b       # rule 8 at the landing: no wait
    assert n_a == n_b > 500
    assert a == b


def test_px4_lockstep_offboard_loss_in_simulated_time(tmp_path):
    """The peer stops answering in OFFBOARD: dropped after --lockstep-timeout (wall), then
    COM_OF_LOSS_T (1 s) + 0.08 s in simulated time (a real PX4 SITL's log: 1.06-1.10 s after
    the last setpoint): Position mode."""
    port = free_udp_port()
    truth = tmp_path / "truth.csv"
    sim = SimProc(["--autopilot", "px4", "--lockstep", "--lockstep-start-wait", "30", "--offboard-port", str(port),
                   "--offboard-local-port", "0", "--gcs-port", "0", "--seed", "3", "--duration", "6",
                   "--truth", str(truth), "--truth-rate", "100", "--lockstep-timeout", "0.5"], ready=True)
    conn = connect(f"udpin:127.0.0.1:{port}")
    try:
        _setup(conn)
        send_att(conn, 0, level_quat(), HOVER)
        drv = LockstepDriver(conn, period_ms=20)
        drv.next_ms = 20
        done = {}

        def sp(st, tb):
            if tb >= 100 and "arm" not in done:
                done["arm"] = tb
                _cmd(conn, MSG.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if tb >= 200 and "off" not in done:
                done["off"] = tb
                _mode(conn, OFFBOARD)
            send_att(conn, tb, level_quat(), HOVER + 0.05 if tb < 1500 else HOVER)

        drv.run(sp, lambda st: False, 2.0, wall_timeout=60)
        last_ms = drv.next_ms - 20              # the last frame answered
        assert sim.wait(60) == 0
        out, _ = sim.stop()
    finally:
        sim.stop()
        conn.close()
    drop = re.search(r"t=([0-9.]+)s lock-step peer silent for 0.5 s after frame t=([0-9.]+)s: dropped", out)
    fs = re.search(r"t=([0-9.]+)s offboard signal lost: switching to Position", out)
    assert drop and fs, out
    assert int(round(float(drop.group(2)) * 1000)) == last_ms + 20
    assert float(fs.group(1)) == pytest.approx(last_ms / 1000 + 1.08, abs=1e-3)
    head, rows = _rows(truth.read_text())
    assert int(rows[-1][head.index("mode")]) == cm(POSCTL) and rows[-1][head.index("armed")] == "1"
