"""Paper 2's EKBF (ekbf-smc-ga eq. 18-23) against Kalman-Bucy theory."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from mavobs.model import dynamics, state as S
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from mavobs.observers.ekbf import EKBFConfig
from obsplant import offset_start, run

P = load_vehicle("ekbf_smc")
X0 = S.hover_state((0.0, 0.0, 1.0))


def test_q_r_are_paper2_in_its_own_order():
    q, r = EKBFConfig().matrices()
    # paper order [x dx y dy z dz phi | dphi theta dtheta psi dpsi]: 1e-4 for the first 7
    for name, val in [("x", 1e-4), ("vx", 1e-4), ("z", 1e-4), ("vz", 1e-4), ("phi", 1e-4),
                      ("dphi", 1e-3), ("theta", 1e-3), ("psi", 1e-3), ("dpsi", 1e-3)]:
        i = S.STATE_NAMES.index(name)
        assert q[i, i] == val and r[i, i] == val


def test_p0_default_is_diag_x0_squared_plus_one():
    obs = make_observer("ekbf", P)
    x0 = np.arange(12) * 0.1
    obs.reset(x0)
    np.testing.assert_allclose(obs.P, np.diag(x0**2 + 1))


@pytest.mark.parametrize("mask", ["full", "pose"])
def test_riccati_converges_to_kalman_bucy_steady_state(mask):
    # At hover with y = x^ = hover the filter sees the linear plant A = df/dx(hover): its
    # Riccati solution must tend to the CARE solution of (A, H, Q, R).
    h = 1e-3
    obs = make_observer("ekbf", P, mask=mask, config={"max_substep_s": h})
    x0 = S.hover_state()
    obs.reset(x0)
    u = dynamics.hover_input(P)
    for _ in range(1500):
        est = obs.step(x0, u, 0.02)
    A = dynamics.jacobian_x(0.0, x0, u, P)
    H = np.eye(12)[S.MASKS[mask]]
    p_care = solve_continuous_are(A.T, H.T, obs.Q, obs.R)
    # first-order splitting: relative error O(h); 1 % at h = 1 ms
    assert np.abs(est.P - p_care).max() <= 0.01 * np.abs(p_care).max()
    # and it is stationary
    p_next = obs.step(x0, u, 0.02).P
    assert np.abs(p_next - est.P).max() <= 1e-6 * np.abs(p_care).max()


def test_covariance_floor_holds():
    obs = make_observer("ekbf", P, config={"p_floor": 1e-3})
    obs.reset(X0)
    u = dynamics.hover_input(P)
    for _ in range(200):
        est = obs.step(X0, u, 0.02)
    assert np.diag(est.P).min() >= 1e-3 - 1e-15
    assert np.all(np.linalg.eigvalsh(est.P) > 0)


@pytest.mark.parametrize("mask", ["full", "pose"])
def test_converges_from_offset_start_on_nominal_plant(mask):
    obs = make_observer("ekbf", P, mask=mask)
    xh = offset_start(X0)
    t, xs, es = run(obs, P, X0, xh, 4.0, jitter=0.3, seed=2)
    err = np.abs(es - xs).max(axis=1)
    assert err[t > 3.0].max() < 0.02 * np.abs(xh - X0).max()


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_filterpy_comparators_converge_like_the_ekbf(name):
    xh = offset_start(X0)
    errs = {}
    for n in (name, "ekbf"):
        obs = make_observer(n, P)
        t, xs, es = run(obs, P, X0, xh, 3.0, jitter=0.3, seed=2)
        errs[n] = np.abs(es - xs).max(axis=1)[t > 2.0].max()
    assert errs[name] < 0.02 * np.abs(xh - X0).max()
    # (the EKBF, with its first-order-hold measurement, ends about 1e-5 here; the discrete
    # filters use the end-of-interval sample and end near 1e-3)
