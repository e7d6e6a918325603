"""docs/lockstep.md rule 6: a closed-loop lock-step run is deterministic (same seed -> same
trajectory), with seeded sensor noise on, the client answering every frame."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import (LockstepDriver, SimProc, connect, free_udp_port, level_quat, send_att,
                        set_interval, set_mode, wait_msg)

pytestmark = pytest.mark.e2e
GUIDED_NOGPS = 20


def closed_loop_run(tmp_path, tag, seed):
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    truth = tmp_path / f"truth_{tag}.csv"
    sim = SimProc(["--lockstep", "--lockstep-start-wait", "30", "--out", f"127.0.0.1:{port}",
                   "--stream-rate", "0", "--seed", str(seed), "--duration", "8", "--truth", str(truth),
                   "--truth-rate", "100"])
    seen = []
    try:
        wait_msg(conn, "HEARTBEAT", 60)
        conn.target_system = 1
        assert set_interval(conn, "ATTITUDE", 50) == 0
        assert set_interval(conn, "LOCAL_POSITION_NED", 50) == 0
        assert set_mode(conn, GUIDED_NOGPS) == 0
        send_att(conn, 0, level_quat(), 0.5)          # first setpoint at t = 0: lock-step from boot
        drv = LockstepDriver(conn, period_ms=20)
        drv.next_ms = 20
        armed = {}

        def sp(st, tb):
            lp = st.get("LOCAL_POSITION_NED")
            if tb >= 1000 and not armed:
                conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                armed["t"] = tb
            if tb < 2000:
                thrust, pitch = 0.5, 0.0
            elif tb < 4000:
                thrust, pitch = 0.8, 0.0
            else:       # a feedback law on noisy telemetry: altitude hold + a pitch sweep
                thrust = min(max(0.5 + 0.2 * (lp.z + 3.0), 0.0), 1.0)
                pitch = math.radians(5) * math.sin(tb / 500.0)
            send_att(conn, tb, level_quat(pitch_ned=pitch), thrust)
            seen.append((tb, round(st["ATTITUDE"].pitch, 7), lp and round(lp.z, 6)))

        drv.run(sp, lambda st: False, 7.5, wall_timeout=60)
        assert sim.wait(30) == 0
    finally:
        sim.stop()
        conn.close()
    return truth.read_text(), seen


def test_same_seed_same_trajectory(tmp_path):
    a, seen_a = closed_loop_run(tmp_path, "a", seed=3)
    b, seen_b = closed_loop_run(tmp_path, "b", seed=3)
    assert seen_a == seen_b
    assert a == b
    rows = a.splitlines()
    z_col = rows[0].split(",").index("z")
    assert max(float(r.split(",")[z_col]) for r in rows[1:]) > 2.0      # it did fly
