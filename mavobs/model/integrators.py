"""Fixed-step integrators and discretisation (no clock: ``dt`` is always passed in, seconds).

``rk4_step`` and ``euler_step`` take ``fun(t, x, *args) -> xdot`` on 1-D arrays;
``c2d`` is the zero-order-hold discretisation used by paper 4's linear model (eq. 9).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def euler_step(fun, t: float, x: np.ndarray, dt: float, *args) -> np.ndarray:
    """x(t + dt) by forward Euler (paper 3's discretisation, x(k+1) = x(k) + Ts f)."""
    return x + dt * fun(t, x, *args)


def rk4_step(fun, t: float, x: np.ndarray, dt: float, *args) -> np.ndarray:
    """x(t + dt) by the classical fourth-order Runge-Kutta method."""
    k1 = fun(t, x, *args)
    k2 = fun(t + 0.5 * dt, x + 0.5 * dt * k1, *args)
    k3 = fun(t + 0.5 * dt, x + 0.5 * dt * k2, *args)
    k4 = fun(t + dt, x + dt * k3, *args)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def c2d(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: (Ad, Bd) with Ad = e^{A dt}, Bd = int_0^dt e^{A s} ds B."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]
