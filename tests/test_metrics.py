"""mavobs.metrics against hand-computed cases."""

import math

import numpy as np
import pytest

from mavobs import metrics


def test_rms_mse_hand_computed():
    est = np.array([1.0, 2.0, 3.0, 4.0])
    truth = np.array([0.0, 0.0, 1.0, 1.0])
    # e = [1, 2, 2, 3]: sum e^2 = 18, N = 4
    assert metrics.mse(est, truth) == pytest.approx(4.5)
    assert metrics.rms(est, truth) == pytest.approx(math.sqrt(4.5))
    assert metrics.rms(np.array([3.0, -4.0])) == pytest.approx(math.sqrt(12.5))


def test_fpm_spm_hand_computed_and_identity():
    e = np.array([-1.0, 1.0, 2.0, 2.0])
    # mean = 1; deviations [-2, 0, 1, 1] -> sum sq = 6 -> SPM = 1.5; MSE = (1+1+4+4)/4 = 2.5
    assert metrics.fpm(e) == pytest.approx(1.0)
    assert metrics.spm(e) == pytest.approx(1.5)
    assert metrics.mse(e) == pytest.approx(metrics.spm(e) + metrics.fpm(e) ** 2)
    # sign convention: estimate - truth
    assert metrics.fpm(np.zeros(3), np.ones(3)) == pytest.approx(-1.0)


def test_columnwise():
    e = np.array([[1.0, 0.0], [3.0, 2.0]])
    np.testing.assert_allclose(metrics.rms(e), [math.sqrt(5.0), math.sqrt(2.0)])
    np.testing.assert_allclose(metrics.fpm(e), [2.0, 1.0])
    np.testing.assert_allclose(metrics.spm(e), [1.0, 1.0])


def test_bqr():
    assert metrics.bqr({"smco": (2.0, 5.0), "smfo": (1.9, 4.9)}) == "smfo"
    assert metrics.bqr({"smco": (1.0, 3.0), "smfo": (1.9, 4.9)}) == "smco"
    assert metrics.bqr({"smco": (1.0, 5.0), "smfo": (1.9, 4.9)}) == "none"
    assert metrics.bqr({"smco": (1.0, 5.0), "smfo": (1.0, 5.0)}) == "none"


def test_settling_time_first_order_step():
    # y = e^{-t}: |y| <= 0.02 from t = ln 50 = 3.912 s on
    t = np.arange(0.0, 10.0, 0.001)
    y = np.exp(-t)
    ts = metrics.settling_time(t, y, target=0.0)
    assert ts == pytest.approx(math.log(50.0), abs=2e-3)
    # from pi/4 towards 0, a scaled copy settles at the same time (band is relative)
    assert metrics.settling_time(t, math.pi / 4 * y, 0.0) == pytest.approx(ts, abs=2e-3)


def test_settling_time_edge_cases():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert metrics.settling_time(t, np.array([1.0, 0.5, 0.0, 0.0]), 0.0) == pytest.approx(2.0)
    assert metrics.settling_time(t, np.array([1.0, 0.5, 0.0, 0.5]), 0.0) == math.inf
    # overshoot outside the band then back: the last excursion counts
    assert metrics.settling_time(t, np.array([1.0, 0.0, -0.1, 0.0]), 0.0) == pytest.approx(3.0)
    # already settled at the target: zero step uses an absolute band
    assert metrics.settling_time(t, np.zeros(4), 0.0) == 0.0
    with pytest.raises(ValueError):
        metrics.settling_time(t, np.zeros(3), 0.0)


def test_convergence_time():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    e = np.array([[1.0, 1.0], [0.5, 0.0], [0.1, 0.0], [0.0, 0.0]])
    assert metrics.convergence_time(t, e, 0.2) == pytest.approx(2.0)
    assert metrics.convergence_time(t, e[:, 0], 2.0) == 0.0
