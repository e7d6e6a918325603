"""The companion flies the emulator in ArduCopter 4.x's message order (ATTITUDE before the
positions of the same time_boot_ms, their stamps a few ms apart) and logs, at each instant,
the position of that instant: the measured position is checked against the emulator's truth
at the same time (noise off, so any difference is a pairing error)."""

import numpy as np
import pytest

from mavobs.companion.score import read_csv
from mavobs.model import state as S

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("jitter_ms", [0, 3])
def test_logged_position_is_the_truth_of_the_same_instant_in_ardupilot4_order(fly, monkeypatch, jitter_ms):
    monkeypatch.setenv("SIM_VEHICLE_MSG_ORDER", "ardupilot4")
    monkeypatch.setenv("SIM_VEHICLE_CYCLE_JITTER_MS", str(jitter_ms))
    f = fly("hgo", "backstepping", mission="hold@1+helix@4", sim_args=["--no-noise"])
    assert f.result.exit_code == 0, f.events
    log = read_csv(f.session.opts.log)
    sp = np.flatnonzero(np.isfinite(log["sp_thrust_norm"]))
    ctrl = np.zeros(len(log["t_s"]), dtype=bool)
    ctrl[sp[0]:sp[-1] + 1] = True                   # every measurement of the mission
    assert ctrl.sum() > 400
    meas = np.column_stack([log["y_x"], log["y_y"], log["y_z"]])[ctrl]
    truth = f.score.truth[ctrl][:, S.POS]
    speed = np.linalg.norm(f.score.truth[ctrl][:, S.VEL], axis=1)
    err = np.linalg.norm(meas - truth, axis=1)
    # a position one 100 Hz cycle old is speed x 10 ms away (about 4 mm on the helix); the
    # stamps' jitter moves the position's instant by up to jitter_ms (speed x 3 ms)
    bound = 1e-4 + speed * jitter_ms * 1e-3
    assert np.max(speed) > 0.2                      # the helix moves: an old position would show
    print(f"pairing error max {np.max(err) * 1e3:.3f} mm, mean {np.mean(err) * 1e3:.3f} mm, "
          f"speed max {np.max(speed):.2f} m/s")
    # the first frame or two at 100 Hz may still carry the set-up's 4 Hz position (its
    # stream's period is learnt from its intervals), and a sender descheduled for over
    # PAIR_WAIT_S between ATTITUDE and its position (a loaded machine) releases that frame
    # with the previous position: rare, never most (without pairing every row is late)
    late = np.flatnonzero(err > bound + 2e-4)
    assert len(late) <= 2 + 0.02 * len(err), (late, err[late])
    st = f.session.loop.builder.stats
    assert st.paired >= 0.98 * ctrl.sum(), st.as_dict()
