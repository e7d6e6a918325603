"""Riemann-Liouville fractional integration of order alpha, discretised by Grunwald-Letnikov
(GL) with a finite memory (paper 4, smfo2023 eq. 35 and 40).

Scheme. I^alpha = I^1 D^(1-alpha): integrate once (explicit Euler) the GL fractional
DERIVATIVE of order beta = 1 - alpha of the integrand g,

    x_n = x_{n-1} + h^alpha sum_{k=0}^{L-1} c_k g_{n-1-k},   c_k = (-1)^k binom(beta, k)
    (c_0 = 1, c_k = c_{k-1} (1 - (beta + 1)/k)),

g_{n-1} the newest sample. Without truncation (L >= n) this IS the GL integral of order
alpha, x_n = x_0 + h^alpha sum_m w_{n-1-m} g_m with w_k = sum_{j<=k} c_j =
(-1)^k binom(-alpha, k) = Gamma(k + alpha)/(Gamma(alpha) Gamma(k + 1)): first-order accurate
in h for smooth g (left-point samples). For alpha = 1 (beta = 0): c = (1, 0, 0, ...), so
x_n = x_{n-1} + h g_{n-1}, forward Euler, bit for bit (SMFO(alpha=1) == SMCO).

Why the derivative is truncated, not the integral: the integral's weights w_k ~ k^(alpha-1)
do not fade (for alpha = 1 they are all 1), so cutting them forgets the initial part of the
integral; the derivative's weights c_k ~ k^(-1-beta) are summable (short-memory principle,
Podlubny 1999, sec. 7.3).

Truncation error. Keeping L samples drops sum_{k>=L} c_k g_{n-1-k}. For 0 < alpha < 1 every
c_k (k >= 1) is negative and sum_k c_k = 0, so sum_{k>=L} |c_k| = w_{L-1}; per step

    |dropped| <= h^alpha * sup|g| * w_{L-1},   w_{L-1} = Gamma(L-1+alpha)/(Gamma(alpha) Gamma(L))
                                                      ~ L^(alpha-1) / Gamma(alpha)

(:func:`truncation_bound`), and over n steps at most n times that: the memory must cover the
time over which g is far from zero. With g -> 0 in steady state (an observer that converged)
the accumulated error stays bounded. alpha = 1 has no truncation error at any L.

Variable h: the weights assume equal spacing; a step of length h_n uses h_n^alpha with the
same c_k (exact for uniform steps and for alpha = 1; an O(jitter) approximation otherwise).

Memory: a ring buffer (L, n) written in place and a numba dot over it
(:func:`mavobs.observers._kernels.ring_weighted_sum`); the history is never copied.
"""

from __future__ import annotations

import math

import numpy as np

from mavobs import _jit
from mavobs.observers import _kernels

#: called from Python every step: the numba dispatcher itself (always compiled)
ring_weighted_sum = _jit.compiled(_kernels.ring_weighted_sum)


def gl_derivative_weights(beta: float, n: int) -> np.ndarray:
    """c_k = (-1)^k binom(beta, k), k = 0..n-1 (GL weights of the derivative of order beta)."""
    c = np.empty(n)
    c[0] = 1.0
    for k in range(1, n):
        c[k] = c[k - 1] * (1.0 - (beta + 1.0) / k)
    return c


def gl_integral_weights(alpha: float, n: int) -> np.ndarray:
    """w_k = (-1)^k binom(-alpha, k) = Gamma(k + alpha)/(Gamma(alpha) k!), k = 0..n-1."""
    return np.cumsum(gl_derivative_weights(1.0 - alpha, n))


def truncation_bound(alpha: float, memory: int, h: float, g_max: float = 1.0) -> float:
    """Upper bound of the per-step truncation error h^alpha sup|g| w_{L-1} (0 for alpha = 1)."""
    if alpha == 1.0:
        return 0.0
    w = math.exp(math.lgamma(memory - 1 + alpha) - math.lgamma(alpha) - math.lgamma(memory))
    return h**alpha * g_max * w


class GLIntegral:
    """Streaming fractional integral of order ``alpha`` in (0, 1] of an (n,)-vector signal
    with ``memory`` samples kept. ``increment(g, h)`` pushes the newest sample g (n,) and
    returns the increment x_n - x_{n-1} (n,)."""

    def __init__(self, alpha: float, memory: int, n: int):
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        if memory < 1:
            raise ValueError(f"memory must be >= 1 sample, got {memory}")
        self.alpha = float(alpha)
        self.memory = int(memory)
        self.weights = gl_derivative_weights(1.0 - self.alpha, self.memory)
        self._buf = np.zeros((self.memory, n))
        self._out = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        self._head = -1
        self._count = 0

    def increment(self, g: np.ndarray, h: float) -> np.ndarray:
        self._head = (self._head + 1) % self.memory
        self._buf[self._head] = g
        if self._count < self.memory:
            self._count += 1
        ring_weighted_sum(self._buf, self._head, self._count, self.weights, self._out)
        if self.alpha == 1.0:
            return h * self._out
        return h**self.alpha * self._out
