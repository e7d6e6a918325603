"""The companion flies the emulator in ArduCopter 4.x's message order (ATTITUDE before the
positions of the same time_boot_ms, their stamps a few ms apart) and logs, at each instant,
the position of that instant: the measured position is checked against the emulator's truth
at the same time (noise off, so any difference is a pairing error)."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from mavobs.companion.score import read_csv
from mavobs.model import state as S

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("jitter_ms", [0, 3])
def test_logged_position_is_the_truth_of_the_same_instant_in_ardupilot4_order(fly, monkeypatch, jitter_ms,
                                                                             tmp_path):
    monkeypatch.setenv("SIM_VEHICLE_MSG_ORDER", "ardupilot4")
    monkeypatch.setenv("SIM_VEHICLE_CYCLE_JITTER_MS", str(jitter_ms))
    sim_tlog = f"{tmp_path}/sim.tlog"
    f = fly("hgo", "backstepping", mission="hold@1+helix@4", sim_args=["--no-noise", "--tlog", sim_tlog])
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

    # the same flight replayed from the emulator's tlog (as a user runs it): every row's
    # measured position is the truth at that row's time
    out = tmp_path / "replay.csv"
    r = subprocess.run([sys.executable, "-m", "mavobs", "replay", sim_tlog, "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(x["time_boot_ms"]) * 1e-3 for x in rows])
    meas = np.array([[float(x["meas_x_m"]), float(x["meas_y_m"]), float(x["meas_z_m"])] for x in rows])
    tr = read_csv(str(tmp_path / "truth_hgo_backstepping.csv"))
    tt = tr["t_s"]
    truth = np.column_stack([np.interp(t, tt, tr[n]) for n in ("x", "y", "z")])
    sel = (t >= f.score.t[sp[0]]) & (t <= f.score.t[sp[-1]])
    assert sel.sum() > 200
    err = np.linalg.norm(meas[sel] - truth[sel], axis=1)
    speed = np.interp(t[sel], tt, np.sqrt(tr["vx"] ** 2 + tr["vy"] ** 2 + tr["vz"] ** 2))
    bad = np.flatnonzero(err > 1e-4 + speed * jitter_ms * 1e-3 + 2e-4)
    assert len(bad) == 0, (bad, err[bad])     # a log holds every ATTITUDE: exact, no wall clock
