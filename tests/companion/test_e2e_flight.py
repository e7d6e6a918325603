"""Every observer with backstepping and with SMC flies hold then helix against sim_vehicle
(lock-step, a subprocess) over UDP loopback, scored against the emulator's truth."""

import numpy as np
import pytest

from mavobs.controllers import CONTROLLERS
from mavobs.model import state as S
from mavobs.observers import OBSERVERS

pytestmark = pytest.mark.e2e

# stated bounds: tracking RMS (m) of the true position about the reference per phase and
# axis, estimation RMS of the observer against the truth over the mission. Paper 2's GA-tuned
# SMC gains have a soft altitude loop (alpha_z 0.6 1/s, K 0.43): it lags the helix's 0.14 m/s
# climb by about v / alpha_z, so its z bounds are wider.
TRACK_M = {("backstepping", "hold"): (0.05, 0.05, 0.05), ("backstepping", "helix"): (0.10, 0.10, 0.10),
           ("smc", "hold"): (0.08, 0.08, 0.40), ("smc", "helix"): (0.12, 0.12, 0.80)}
# observer faults while flying: none. (With the controller's own torque commands as inputs
# instead of SERVO_OUTPUT_RAW, SMC's chattering attitude setpoints make the autopilot's real
# torques differ enough for EKBF/EKF/UKF/iecon2006 to cross the 0.8 rad divergence limit.)
MAX_FAULTS = {"backstepping": 0, "smc": 0}
EST_POS_M = 0.05
EST_VEL_M_S = 0.35


@pytest.mark.parametrize("controller", ["backstepping", "smc"])
@pytest.mark.parametrize("observer", list(OBSERVERS))
def test_hold_and_helix(fly, observer, controller):
    if controller not in CONTROLLERS:
        pytest.skip(f"controller {controller} not built yet")
    f = fly(observer, controller, mission="hold@2+helix@5")
    assert f.result.exit_code == 0
    assert "landed and disarmed" in f.events and "parameters restored" in f.events
    st = f.session.loop.stats
    assert st.setpoints > 300
    assert st.control_faults <= MAX_FAULTS[controller], f.events
    tr = f.score.phase_track
    print(f"SCORE {observer}-{controller} hold {np.round(tr.get('hold'), 3)} helix "
          f"{np.round(tr.get('helix'), 3)} est pos {np.round(f.score.est_rms[S.POS], 3)} vel "
          f"{np.round(f.score.est_rms[S.VEL], 3)} faults {st.control_faults}")
    assert set(tr) == {"hold", "helix"}
    for phase in ("hold", "helix"):
        assert np.all(tr[phase] < TRACK_M[controller, phase]), (phase, tr[phase])
    est = f.score.est_rms
    assert np.max(est[S.POS]) < EST_POS_M, est
    assert np.max(est[S.VEL]) < EST_VEL_M_S, est


def test_guided_nogps_climbs_under_our_control_then_holds(fly):
    f = fly("hgo", "backstepping", mission="hold@3", nogps=True)
    assert f.result.exit_code == 0
    assert any("GUIDED_NOGPS: climbing" in e for e in f.events) and "landed and disarmed" in f.events
    tr = f.score.phase_track
    assert set(tr) == {"p2p", "hold"} and np.all(tr["hold"] < 0.05), tr
    # it did climb: the truth is near 2 m during the hold
    sel = f.score.controlled & np.isfinite(f.score.ref[:, 2])
    assert abs(np.median(f.score.truth[sel, 2][-100:]) - 2.0) < 0.1
