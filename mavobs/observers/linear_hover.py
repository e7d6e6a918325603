"""Paper 4's linear model (smfo2023 eq. 7-9): the quadrotor linearised at hover and its
zero-order-hold discretisation at Ts = 25 ms.

Equilibrium P_e = (phi, theta, psi, ddz) = (0, 0, 0, 0): state x_e = 0 (any position), input
u_e = hover_input (U1 = m g). ``A = df/dx`` and ``B = df/du`` at (x_e, u_e) from the same
analytic Jacobians as the EKBF (:mod:`mavobs.model.dynamics`), so

    dx/dt = A (x - x_e) + B (u - u_e)            (eq. 7-8, continuous)
    x(k+1) = Ak x(k) + Bk (u(k) - u_e)           (eq. 9, Ak, Bk = c2d(A, B, Ts))

The printed Ak entries (eq. 9 text and F22 of eq. 26) are: 0.025 = Ts (q <- dq), 30.66e-4 =
g Ts^2/2 (x <- theta, dx <- dtheta, and y, dy <- phi, dphi with a minus sign), 2.5e-5 ~
g Ts^3/6 = 2.55e-5 (x <- dtheta, y <- dphi), 0.2453 = g Ts (dx <- theta, -dy <- phi); the
tests check c2d against them. Matrices in mavobs order, (12, 12) and (12, 5).
"""

from __future__ import annotations

import numpy as np

from mavobs.model import dynamics, state as S
from mavobs.model.integrators import c2d

TS_PAPER4_S = 0.025


def hover_linear_model(vehicle) -> tuple[np.ndarray, np.ndarray]:
    """(A (12, 12), B (12, 5)) at hover with psi = 0 (continuous time)."""
    x_e = S.hover_state()
    u_e = dynamics.hover_input(vehicle)
    return (dynamics.jacobian_x(0.0, x_e, u_e, vehicle),
            dynamics.jacobian_u(0.0, x_e, u_e, vehicle))


def hover_model_discrete(vehicle, ts_s: float = TS_PAPER4_S) -> tuple[np.ndarray, np.ndarray]:
    """(Ak, Bk) of eq. 9: ZOH discretisation of :func:`hover_linear_model` at ``ts_s``."""
    a, b = hover_linear_model(vehicle)
    return c2d(a, b, ts_s)
