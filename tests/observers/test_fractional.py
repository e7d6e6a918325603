"""Grunwald-Letnikov Riemann-Liouville integral against closed forms."""

import math

import numpy as np
import pytest

from mavobs.observers.fractional import (GLIntegral, gl_integral_weights, truncation_bound)


def _integrate(alpha, beta, h, t_end, memory=None):
    n = int(round(t_end / h))
    gl = GLIntegral(alpha, memory or n + 1, 1)
    x = 0.0
    for k in range(n):
        x += gl.increment(np.array([(k * h) ** beta]), h)[0]
    return x


@pytest.mark.parametrize("alpha", [0.3, 0.6, 0.9, 1.0])
@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_matches_closed_form_and_is_first_order(alpha, beta):
    t = 1.0
    exact = math.gamma(beta + 1) / math.gamma(beta + alpha + 1) * t ** (beta + alpha)
    e1 = abs(_integrate(alpha, beta, 2e-3, t) - exact)
    e2 = abs(_integrate(alpha, beta, 1e-3, t) - exact)
    assert e2 <= 3e-3 * exact
    if e1 > 1e-12:                       # beta = 0 with alpha = 1 is exact
        assert e1 / e2 == pytest.approx(2.0, rel=0.15)   # first order in h


def test_integral_weights_are_gamma_ratios():
    alpha = 0.7
    w = gl_integral_weights(alpha, 50)
    k = np.arange(50)
    want = np.exp([math.lgamma(i + alpha) - math.lgamma(alpha) - math.lgamma(i + 1) for i in k])
    np.testing.assert_allclose(w, want, rtol=1e-10)


@pytest.mark.parametrize("alpha", [0.5, 0.9])
def test_truncation_error_within_documented_bound(alpha):
    # g = 1 for 0.2 s then 0 (a converged observer): the truncated sum's error per step is
    # bounded by h^alpha sup|g| w_{L-1}
    h, n, L = 1e-3, 1500, 100
    full = GLIntegral(alpha, n + 1, 1)
    short = GLIntegral(alpha, L, 1)
    xf = xs = 0.0
    worst = 0.0
    bound = truncation_bound(alpha, L, h, 1.0)
    for k in range(n):
        g = np.array([1.0 if k < 200 else 0.0])
        df, ds = full.increment(g, h)[0], short.increment(g, h)[0]
        worst = max(worst, abs(df - ds))
        xf, xs = xf + df, xs + ds
    assert worst <= bound * (1 + 1e-9)
    assert abs(xf - xs) <= n * bound
    assert truncation_bound(1.0, L, h) == 0.0


def test_memory_ring_is_not_reallocated():
    gl = GLIntegral(0.8, 10, 3)
    buf = gl._buf
    for _ in range(25):
        gl.increment(np.ones(3), 0.01)
    assert gl._buf is buf and gl._buf.shape == (10, 3)
