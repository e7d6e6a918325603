"""Paper 3's discrete observer (iecon2006 eq. 10, Theorem 1)."""

import numpy as np
import pytest

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from mavobs.observers.iecon2006 import IECON2006Config, error_matrix, gain_h
from obsplant import offset_start, run

P = load_vehicle("iecon2006")
X0 = S.hover_state((0.0, 0.0, 1.0))
TS = 1.0 / 14.0


def test_delta_theta_identities_of_the_proof():
    th = 5.0
    d = np.diag([1 / th] * 6 + [1 / th**2] * 6)
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)
    C = np.hstack([np.eye(6), np.zeros((6, 6))])
    np.testing.assert_allclose(d @ A @ np.linalg.inv(d), th * A)
    np.testing.assert_allclose(C @ np.linalg.inv(d), th * C)


def test_h_places_the_error_poles_of_paper3():
    cfg = IECON2006Config()
    h1, h2 = gain_h(cfg.theta, cfg.ts_s, cfg.poles1, cfg.poles2)
    abar = error_matrix(cfg.theta, cfg.ts_s, h1, h2)
    # the characteristic polynomial equals prod (l - p)^2 over the six poles
    want = np.poly(np.concatenate([cfg.poles1, cfg.poles2]))
    np.testing.assert_allclose(np.poly(abar), want, atol=1e-10)


def test_converges_at_the_placed_rate_on_nominal_plant():
    obs = make_observer("iecon2006", P)
    xh = offset_start(X0, pos=0.1, vel=0.08, att=0.15, rate=0.48)
    t, xs, es = run(obs, P, X0, xh, 5.0, dt=TS, excite=False)
    err = np.abs(es - xs).max(axis=1)
    # slowest pole 0.75 (double): |e_k| <~ c (k+1) 0.75^k
    k = np.arange(len(t)) + 1
    envelope = 40.0 * (k + 1) * 0.75**k * err[0]
    assert np.all(err[5:] <= envelope[5:] + 1e-6)
    assert err[-1] < 1e-4


def test_variable_dt_keeps_the_continuous_rate():
    # same elapsed time, jittered steps: comparable error decay
    obs = make_observer("iecon2006", P)
    xh = offset_start(X0, pos=0.1, vel=0.08, att=0.1, rate=0.3)
    t1, xs1, es1 = run(obs, P, X0, xh, 3.0, dt=TS, excite=True)
    t2, xs2, es2 = run(obs, P, X0, xh, 3.0, dt=TS, jitter=0.4, seed=5, excite=True)
    e1 = np.abs(es1 - xs1).max(axis=1)[t1 > 2.5].max()
    e2 = np.abs(es2 - xs2).max(axis=1)[t2 > 2.5].max()
    # under excitation the Euler model at Ts = 71 ms leaves an O(Ts) tracking error (~1e-2)
    assert e1 < 2e-2 and e2 < 2e-2
    assert e2 < 2.0 * e1


def test_theta_cancels_in_the_correction():
    a = make_observer("iecon2006", P, config={"theta": 5.0}).correction_gains(TS)
    b = make_observer("iecon2006", P, config={"theta": 2.0}).correction_gains(TS)
    np.testing.assert_allclose(a, b)
    gq, gdq = a
    assert gq[0] == pytest.approx(2 * (1 - 0.70)) and gdq[0] == pytest.approx(0.3**2 / TS)


def test_first_step_after_reset_corrects_like_eq10_at_k0():
    # eq. 10 at k = 0: x^(1) = x^(0) + Ts f(x^(0), u) - Delta^-1 H (C x^(0) - y(0)); the runner's
    # first call carries y(1), which for a vehicle at rest equals y(0). Oracle written out here:
    # gain 2 - 2p on q and (1 - p)^2 / Ts on dq (double pole p per channel, paper order).
    from mavobs.model.dynamics import f, hover_input
    from mavobs.observers.iecon2006 import DQ_ORDER, Q_ORDER

    obs = make_observer("iecon2006", P)
    xh0 = offset_start(X0, pos=0.1, vel=0.08, att=0.15, rate=0.48)
    u = hover_input(P)
    obs.reset(xh0)
    got = obs.step(X0.copy(), u, TS).x
    want = xh0 + TS * f(0.0, xh0, u, P)
    p = np.asarray(IECON2006Config().poles1)
    e = X0[list(Q_ORDER)] - xh0[list(Q_ORDER)]
    want[list(Q_ORDER)] += (2 - 2 * p) * e
    want[list(DQ_ORDER)] += (1 - p) ** 2 / TS * e
    np.testing.assert_allclose(got, want, atol=1e-12)
    # and not the uncorrected prediction (the old behaviour, which lost y(0))
    assert np.abs(got - (xh0 + TS * f(0.0, xh0, u, P))).max() > 0.05
