"""Paper 2's SMC (eq. 24-28) with Table 2 gains on its vehicle, true state: its experiment
(all rotational states at pi/4, target (2, 2, 2)), the reaching law ds = -K sw(s) the derived
signs give, and sign-switching vs boundary-layer configs."""

import math

import numpy as np
import pytest

from mavobs.controllers import load_controller_config, make_controller
from mavobs.controllers.smc import TABLE2_ALPHA, TABLE2_K
from mavobs.model import dynamics, state as S
from mavobs.trajectories import make_trajectory

from ctrl_sim import settling_time  # noqa: E402


def _paper2_start():
    x0 = np.zeros(12)
    x0[S.ATT] = math.pi / 4
    x0[S.RATE] = math.pi / 4
    return x0


@pytest.fixture(scope="module")
def run(request):
    ctrl = make_controller("smc", "ekbf_smc")
    from ctrl_sim import closed_loop

    return ctrl, closed_loop(ctrl, make_trajectory("hold:2,2,2"), _paper2_start(), 12.0, 0.002)


def test_shipped_gains_are_table2():
    cfg = load_controller_config("smc")
    assert cfg.alpha == TABLE2_ALPHA and cfg.k == TABLE2_K


def test_roll_and_pitch_settle_under_2s_and_yaw_as_its_gains_predict(run):
    """2 % band of the initial pi/4 error, on the error to the commanded attitude. Yaw
    (alpha 3.40, K 1.89) is predicted by the reaching time |s0| / K plus the sliding decay
    ln(|e_r| / band) / alpha; it is slower than 2 s: the claim does not hold for yaw."""
    ctrl, r = run
    band = 0.02 * math.pi / 4
    err = r["att"] - r["x"][:, S.ATT]
    ts = [settling_time(r["t"], err[:, j], band) for j in range(3)]
    assert ts[0] < 2.0 and ts[1] < 2.0
    a, k = ctrl.config.alpha[2], ctrl.config.k[2]
    s0 = abs(-math.pi / 4 - a * math.pi / 4)
    t_reach = s0 / k
    # on reaching, e obeys de = s - a e with s ramping: bound e_r by its start
    bound = t_reach + math.log((math.pi / 4) / band) / a
    assert t_reach < ts[2] < bound


def test_position_reaches_target(run):
    _, r = run
    np.testing.assert_allclose(r["x"][-1, S.POS], [2, 2, 2], atol=0.05)
    np.testing.assert_allclose(r["x"][-1, S.ATT], 0, atol=0.01)


def test_reaching_law_matches_derivation():
    """With the true state and unsaturated rotors, ds/dt = -K sat(s / width) on every attitude
    surface (the printed eq. 25-26 signs would give +K: divergence). Checked on the plant's own
    derivative at random states; the first sample after reset has a constant desired attitude
    (the command filter starts on its input) and Om = 0."""
    ctrl = make_controller("smc", "ekbf_smc")
    p = ctrl.vehicle
    rng = np.random.default_rng(3)
    ref = make_trajectory("hold:0,0,1").sample(0.0)
    alpha = np.array(ctrl.config.alpha[:3])
    k = np.array(ctrl.config.k[:3])
    w = np.array(ctrl.config.widths[:3])
    for _ in range(20):
        x = rng.normal(scale=0.05, size=12)
        ctrl.reset()
        cmd = ctrl.update(0.0, x, ref, 1e-3)
        s = ctrl.surfaces[:3]
        xd = dynamics.f(0.0, x, np.append(cmd.wrench, 0.0), p)
        ds = -xd[S.RATE] + alpha * (-x[S.RATE])   # dde + alpha de, desired rates 0
        np.testing.assert_allclose(ds, -k * np.clip(s / w, -1, 1), rtol=1e-6, atol=1e-9)
        assert np.all(s * ds <= 0)


def test_sign_switching_config_also_reaches_target(simulate):
    ctrl = make_controller("smc", "ekbf_smc", "smc_sign")
    assert ctrl.config.switching == "sign"
    r = simulate(ctrl, make_trajectory("hold:2,2,2"), _paper2_start(), 12.0, 0.002)
    np.testing.assert_allclose(r["x"][-1, S.POS], [2, 2, 2], atol=0.15)


def test_eq24_reading_has_slow_roll():
    cfg = load_controller_config("smc", "smc_eq24")
    assert cfg.alpha[0] == 0.60


def test_shipped_ga_tuned_gains_settle_all_attitudes_under_2s(simulate):
    """configs/controllers/smc_ga.toml is the output of `mavobs tune smc` (50 x 50, seed 0)."""
    ctrl = make_controller("smc", "ekbf_smc", "smc_ga")
    r = simulate(ctrl, make_trajectory("hold:2,2,2"), _paper2_start(), 8.0, 0.002)
    band = 0.02 * math.pi / 4
    err = r["att"] - r["x"][:, S.ATT]
    assert max(settling_time(r["t"], err[:, j], band) for j in range(3)) < 2.0
    np.testing.assert_allclose(r["x"][-1, [S.Y, S.Z]], [2, 2], atol=0.02)
    assert abs(r["x"][-1, S.X] - 2) < 0.15     # its x surface is slow (alpha_x 0.26)
