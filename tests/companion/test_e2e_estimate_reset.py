"""A reset of the autopilot's own estimate mid-flight (sim-vehicle --ekf-reset: an EKF3 lane
switch moving the reported position 3 m and the yaw 20 deg while the vehicle does not move):
the companion restarts its observer there and moves its reference with the estimate, as
ArduCopter moves its own targets, so the vehicle does not fly the step and nothing is taken for
a divergence or a lost track."""

import numpy as np
import pytest

from mavobs.model import state as S

pytestmark = pytest.mark.e2e

RESET_T_S = 20.0


def test_an_ekf_reset_mid_hold_is_not_flown_nor_a_fault(fly):
    f = fly("hgo", "backstepping", mission="hold@25",
            sim_args=["--ekf-reset", f"{RESET_T_S}:3,-2,0.5,20", "--no-noise"])
    ev = " | ".join(f.events)
    assert f.result.exit_code == 0, ev
    hold_t0 = dict(f.result.phases)["hold"]
    assert hold_t0 + 2 < RESET_T_S < hold_t0 + 23, (hold_t0, ev)      # the reset came mid-hold
    said = [e for e in f.events if "estimate reset" in e]
    assert len(said) == 1 and "reference moved with it" in said[0], ev
    loop = f.session.loop
    assert loop.stats.autopilot_resets == 1 and loop.stats.control_faults == 0, ev
    r = loop.autopilot_resets[0]
    assert abs(r.t_us * 1e-6 - RESET_T_S) < 0.1
    # NED (3, -2, 0.5) is NWU (3, 2, -0.5); yaw 20 deg clockwise is -20 deg in the model's psi
    assert np.allclose(r.dpos_m, [3.0, 2.0, -0.5], atol=0.15), r
    assert abs(np.degrees(r.dyaw_rad) + 20.0) < 2.0, r
    assert "control lost" not in ev and "diverged" not in ev
    from mavobs.companion import summary
    rows = dict((k, v) for k, _, v in summary.run_rows(f.session))
    assert rows["autopilot resets"].startswith(f"t={RESET_T_S:.2f} s")
    doc = summary.run_doc(f.session, 0)
    assert len(doc["autopilot_resets"]) == 1 and doc["autopilot_resets"][0]["t_s"] == pytest.approx(RESET_T_S, abs=0.1)
    # the truth does not fly the step: it stays within 0.15 m of where it hovered before
    tr = f.score.truth
    t = f.score.t
    before = tr[(t > RESET_T_S - 3) & (t < RESET_T_S), :][:, S.POS].mean(axis=0)
    after = tr[(t > RESET_T_S) & (t < RESET_T_S + 5), :][:, S.POS]
    assert np.max(np.linalg.norm(after - before, axis=1)) < 0.15
