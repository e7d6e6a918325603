"""The vectorised UKF against filterpy's UnscentedKalmanFilter run on the same model
(FilterpyReferenceUKF): equal to float rounding on seeded runs, angle wrap included."""

import dataclasses

import numpy as np
import pytest

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from mavobs.observers._common import wrap_angle
from mavobs.observers.base import ObserverInputError
from mavobs.observers.ukf import FilterpyReferenceUKF, FilterpyUKF
from obsplant import offset_start, simulate

P = load_vehicle("ekbf_smc")
X0 = S.hover_state((0.0, 0.0, 1.0))


def _pair(mask):
    return FilterpyUKF(vehicle=P, mask=mask), FilterpyReferenceUKF(vehicle=P, mask=mask)


def _assert_same(ea, eb):
    np.testing.assert_allclose(ea.x, eb.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ea.P, eb.P, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ea.innovation, eb.innovation, rtol=1e-9, atol=1e-12)


def test_registered_ukf_is_the_vectorised_one():
    assert type(make_observer("ukf", P)) is FilterpyUKF


@pytest.mark.parametrize("mask", [S.MASK_FULL, S.MASK_POSE], ids=["full", "pose"])
def test_matches_filterpy_on_a_seeded_run(mask):
    fast, ref = _pair(mask)
    xh = offset_start(X0)
    fast.reset(xh)
    ref.reset(xh)
    n = 0
    for _, dtk, x, u in simulate(P, X0, 3.0, jitter=0.3, seed=2):
        _assert_same(fast.step(x, u, dtk), ref.step(x, u, dtk))
        n += 1
    assert n > 100
    assert np.abs(fast.x - ref.x).max() < 1e-9 and not np.allclose(fast.x, xh)


def test_matches_filterpy_with_the_covariance_floor_active():
    cfg = dataclasses.replace(FilterpyUKF(vehicle=P).config, p_floor=1e-3)
    fast = FilterpyUKF(config=cfg, vehicle=P)
    ref = FilterpyReferenceUKF(config=cfg, vehicle=P)
    fast.reset(X0)
    ref.reset(X0)
    floored = 0
    for _, dtk, x, u in simulate(P, X0, 1.0, jitter=0.3, seed=4):
        ea, eb = fast.step(x, u, dtk), ref.step(x, u, dtk)
        _assert_same(ea, eb)
        floored += np.isclose(np.diag(eb.P), 1e-3, rtol=1e-12, atol=0).sum()
    assert floored > 0                           # the floor did bind on some steps


def test_matches_filterpy_across_the_yaw_wrap():
    # yaw starts just below pi and turns through it; the measured yaw is wrapped to [-pi, pi)
    x0 = X0.copy()
    x0[S.ATT.start + 2] = np.pi - 0.02
    x0[S.RATE.start + 2] = 0.5
    fast, ref = _pair(S.MASK_FULL)
    fast.reset(x0)
    ref.reset(x0)
    wrapped = 0
    for _, dtk, x, u in simulate(P, x0, 1.0, jitter=0.2, seed=5, excite=False):
        y = x.copy()
        y[S.ATT.start + 2] = wrap_angle(y[S.ATT.start + 2])
        wrapped += y[S.ATT.start + 2] < 0
        _assert_same(fast.step(y, u, dtk), ref.step(y, u, dtk))
    assert wrapped > 10


def test_divergence_leaves_state_unchanged():
    fast = FilterpyUKF(vehicle=P)
    fast.reset(X0, P0=np.eye(S.N_STATE))
    x_before, p_before = fast.x, fast.P
    u = np.array([1e308, 0.0, 0.0, 0.0, 0.0])   # finite, but the propagation overflows
    with pytest.raises(ObserverInputError, match="diverged"):
        fast.step(X0, u, 0.02)
    np.testing.assert_array_equal(fast.x, x_before)
    np.testing.assert_array_equal(fast.P, p_before)
