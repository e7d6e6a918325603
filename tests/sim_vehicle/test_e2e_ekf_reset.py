"""End to end over real UDP (issue 12): sim-vehicle --ekf-reset moves the reported estimate for
good at its time, with the lane-switch STATUSTEXTs; SIMSTATE (the truth) does not move."""

import math

import pytest

from sv_helpers import level_quat, send_att, set_interval, wait_msg

pytestmark = pytest.mark.e2e


def test_reset_moves_the_estimate_not_the_truth(udp_sim):
    # set up at t = 0 (held there until a setpoint, which goes unanswered: then free-running)
    sim, conn = udp_sim("--ekf-reset", "3:4,-3,0.5,30", "--lockstep-start-wait", "20")
    for name in ("LOCAL_POSITION_NED", "ATTITUDE", "SIMSTATE"):
        assert set_interval(conn, name, 10) == 0
    send_att(conn, 0, level_quat(), 0.5)
    lp0 = wait_msg(conn, "LOCAL_POSITION_NED", 20, cond=lambda m: m.time_boot_ms < 3000)
    texts, lps, atts, truth = [], [], [], []
    while not lps or lps[-1].time_boot_ms < 4000:
        m = conn.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE", "SIMSTATE", "STATUSTEXT"],
                            blocking=True, timeout=10)
        assert m is not None
        {"LOCAL_POSITION_NED": lps, "ATTITUDE": atts, "SIMSTATE": truth, "STATUSTEXT": texts}[m.get_type()].append(m)
    after = [m for m in lps if m.time_boot_ms >= 3000]
    assert after and all((m.x - lp0.x, m.y - lp0.y, m.z - lp0.z) == pytest.approx((4.0, -3.0, 0.5), abs=1e-6)
                         for m in after)
    assert all(m.x == pytest.approx(lp0.x, abs=1e-6) for m in lps if m.time_boot_ms < 3000)
    yaw = [m.yaw for m in atts if m.time_boot_ms >= 3000]
    assert yaw and all(y == pytest.approx(math.radians(30), abs=1e-6) for y in yaw)
    assert all(abs(m.yaw) < 1e-6 for m in truth)
    assert [t.text for t in texts][:2] == ["EKF3 lane switch 1", "EKF primary changed:1"]
    sim.stop()
