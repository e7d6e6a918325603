"""docs/lockstep.md rule 6 with output faults: a lock-stepped closed-loop run through 20 % loss
and 50 ms of jitter is deterministic, whatever the client's wall-clock timing and however many
set-up packets went before the flight.

Two mechanisms made such runs differ: the sim did not wait on every frame the client
answered (after a lost or overtaken frame its period estimate doubled) and applied those
answers at whatever simulated time it had reached, a wall-clock race; and the faults were
drawn from one sequential stream, so every extra set-up packet shifted the pattern the flight
met. Run b below answers each frame after a random wall delay (a loaded machine) and sends
extra commands during the set-up; its trajectory must equal run a's."""

from __future__ import annotations

import math
import random
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import LockstepDriver, SimProc, connect, free_udp_port, level_quat, send_att
from sv_security import command_retry, stats_of

pytestmark = pytest.mark.e2e
GUIDED_NOGPS = 20
MSG = mavlink


def lossy_closed_loop(tmp_path, tag, loaded: bool):
    port = free_udp_port()
    truth = tmp_path / f"truth_{tag}.csv"
    # the client sends first (the sim listens): the set-up does not hang on whether the one
    # HEARTBEAT the sim sends at t = 0, during --lockstep-start-wait, gets through the loss
    sim = SimProc(["--lockstep", "--lockstep-start-wait", "30", "--no-out", "--listen", f"127.0.0.1:{port}",
                   "--stream-rate", "0", "--seed", "3", "--duration", "6", "--truth", str(truth),
                   "--truth-rate", "100", "--loss", "0.2", "--jitter", "50",
                   # a client starved of CPU for 1 s on a loaded box would be dropped from
                   # lock-step at the default timeout, and the two runs differ for that alone
                   "--lockstep-timeout", "3"])
    rng = random.Random(tag)
    conn = connect(f"udpout:127.0.0.1:{port}")
    try:
        conn.target_system = 1
        conn.mav.heartbeat_send(MSG.MAV_TYPE_GCS, MSG.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        for name in ("ATTITUDE", "LOCAL_POSITION_NED"):
            msgid = getattr(MSG, f"MAVLINK_MSG_ID_{name}")
            # (the first tries may come before the sim has bound its port)
            command_retry(conn, MSG.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / 50, tries=30)
            if loaded:      # more set-up traffic (each ACK a packet through the faults)
                for _ in range(3):
                    command_retry(conn, MSG.MAV_CMD_GET_MESSAGE_INTERVAL, msgid)
        command_retry(conn, MSG.MAV_CMD_DO_SET_MODE, MSG.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED_NOGPS)
        send_att(conn, 0, level_quat(), 0.5)          # lock-step from t = 0
        drv = LockstepDriver(conn, period_ms=20)
        drv.next_ms = 20
        armed = {}

        def sp(st, tb):
            if loaded:
                time.sleep(rng.uniform(0.0, 0.006))   # a client that answers late in wall time
            lp = st.get("LOCAL_POSITION_NED")
            if tb >= 1000 and not armed:
                conn.mav.command_long_send(1, 1, MSG.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                armed["t"] = tb
            if tb < 2000 or lp is None:
                thrust, pitch = 0.5, 0.0
            elif tb < 3000:
                thrust, pitch = 0.8, 0.0
            else:       # a feedback law on what arrived: altitude hold + a pitch sweep
                thrust = min(max(0.5 + 0.2 * (lp.z + 2.0), 0.0), 1.0)
                pitch = math.radians(5) * math.sin(tb / 500.0)
            send_att(conn, tb, level_quat(pitch_ned=pitch), thrust)

        drv.run(sp, lambda st: False, 5.5, wall_timeout=90)
        assert sim.wait(30) == 0
        out, _ = sim.stop()
    finally:
        sim.stop()
        conn.close()
    return truth.read_text(), stats_of(out), drv.sent


def test_lossy_lockstep_run_does_not_depend_on_wall_timing_or_setup_traffic(tmp_path):
    a, st_a, n_a = lossy_closed_loop(tmp_path, "a", loaded=False)
    b, st_b, n_b = lossy_closed_loop(tmp_path, "b", loaded=True)
    rows = a.splitlines()
    z_col = rows[0].split(",").index("z")
    assert max(float(r.split(",")[z_col]) for r in rows[1:]) > 1.0      # it did fly
    # every answer applied at a wait (none while the sim ran on), in both runs
    assert st_a.get("lockstep_unawaited", 0) == 0 and st_b.get("lockstep_unawaited", 0) == 0, (st_a, st_b)
    assert n_a == n_b
    assert a == b
