"""The plant of :mod:`mavobs.model.dynamics`, vectorised over a population: ``X`` (N, 12)
states, ``U`` (N, 5) inputs, one vehicle ``pv`` (:meth:`VehicleParams.vector`). Same equations
term by term as ``dynamics.deriv_into`` (tests compare them row by row); used by the GA, which
simulates every candidate of a generation in one numpy pass per step.
"""

from __future__ import annotations

import numpy as np


def deriv_batch(X: np.ndarray, U: np.ndarray, pv: np.ndarray,
                dist: np.ndarray | None = None) -> np.ndarray:
    """dX/dt (N, 12) for states X (N, 12), inputs U (N, 5), optional dist (N, 6) or (6,)."""
    m, ix, iy, iz, jr, g = pv[0], pv[2], pv[3], pv[4], pv[5], pv[8]
    vx, vy, vz = X[:, 3], X[:, 4], X[:, 5]
    p, q, r = X[:, 9], X[:, 10], X[:, 11]
    cph, sph = np.cos(X[:, 6]), np.sin(X[:, 6])
    cth, sth = np.cos(X[:, 7]), np.sin(X[:, 7])
    cps, sps = np.cos(X[:, 8]), np.sin(X[:, 8])
    um = U[:, 0] / m
    om = U[:, 4]
    cs = cph * sth
    out = np.empty_like(X)
    out[:, 0:3] = X[:, 3:6]
    out[:, 3] = (cs * cps + sph * sps) * um - (pv[9] + pv[15] * np.abs(vx)) / m * vx
    out[:, 4] = (cs * sps - sph * cps) * um - (pv[10] + pv[16] * np.abs(vy)) / m * vy
    out[:, 5] = cph * cth * um - (pv[11] + pv[17] * np.abs(vz)) / m * vz - g
    out[:, 6:9] = X[:, 9:12]
    out[:, 9] = ((iy - iz) * q * r + jr * q * om + U[:, 1] - pv[12] * p) / ix
    out[:, 10] = ((iz - ix) * p * r - jr * p * om + U[:, 2] - pv[13] * q) / iy
    out[:, 11] = ((ix - iy) * p * q + U[:, 3] - pv[14] * r) / iz
    if dist is not None:
        d = np.broadcast_to(dist, (X.shape[0], 6))
        out[:, 3:6] += d[:, 0:3] / m
        out[:, 9] += d[:, 3] / ix
        out[:, 10] += d[:, 4] / iy
        out[:, 11] += d[:, 5] / iz
    return out


def rk4_batch(X: np.ndarray, U: np.ndarray, pv: np.ndarray, dt: float,
              dist: np.ndarray | None = None) -> np.ndarray:
    """One RK4 step of every row with its input held over ``dt`` seconds."""
    k1 = deriv_batch(X, U, pv, dist)
    k2 = deriv_batch(X + 0.5 * dt * k1, U, pv, dist)
    k3 = deriv_batch(X + 0.5 * dt * k2, U, pv, dist)
    k4 = deriv_batch(X + dt * k3, U, pv, dist)
    return X + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
