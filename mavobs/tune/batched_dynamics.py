"""The plant of :mod:`mavobs.model.dynamics`, vectorised over a population. Internally the
population is stored column-wise, ``XT`` (12, N) and ``UT`` (5, N), so that every state is one
contiguous row and blocks (positions, velocities, ...) are updated in one numpy operation;
``deriv_batch`` / ``rk4_batch`` take the row-wise (N, 12) layout. Same equations term by term
as ``dynamics.deriv_into`` (tests compare them row by row); used by the GA, which simulates
every candidate of a generation in one numpy pass per step.
"""

from __future__ import annotations

import numpy as np


def deriv_t(XT: np.ndarray, UT: np.ndarray, pv: np.ndarray,
            distT: np.ndarray | None = None) -> np.ndarray:
    """dX/dt (12, N) for states XT (12, N), inputs UT (5, N), optional distT (6, N) or (6, 1)."""
    m, ix, iy, iz, jr, g = pv[0], pv[2], pv[3], pv[4], pv[5], pv[8]
    c = np.cos(XT[6:9])
    s = np.sin(XT[6:9])
    cph, cth, cps = c
    sph, sth, sps = s
    um = UT[0] * (1.0 / m)
    om = UT[4]
    cs = cph * sth
    v = XT[3:6]
    p, q, r = XT[9], XT[10], XT[11]
    out = np.empty_like(XT)
    out[0:3] = v
    out[3] = (cs * cps + sph * sps) * um
    out[4] = (cs * sps - sph * cps) * um
    out[5] = cph * cth * um - g
    out[3:6] -= (pv[9:12, None] + pv[15:18, None] * np.abs(v)) * (1.0 / m) * v
    out[6:9] = XT[9:12]
    out[9] = ((iy - iz) * q * r + jr * q * om + UT[1] - pv[12] * p) / ix
    out[10] = ((iz - ix) * p * r - jr * p * om + UT[2] - pv[13] * q) / iy
    out[11] = ((ix - iy) * p * q + UT[3] - pv[14] * r) / iz
    if distT is not None:
        out[3:6] += distT[0:3] * (1.0 / m)
        out[9:12] += distT[3:6] / pv[2:5, None]
    return out


def rk4_t(XT: np.ndarray, UT: np.ndarray, pv: np.ndarray, dt: float,
          distT: np.ndarray | None = None) -> np.ndarray:
    """One RK4 step (12, N) of every column with its input held over ``dt`` seconds."""
    k1 = deriv_t(XT, UT, pv, distT)
    k2 = deriv_t(XT + (0.5 * dt) * k1, UT, pv, distT)
    k3 = deriv_t(XT + (0.5 * dt) * k2, UT, pv, distT)
    k4 = deriv_t(XT + dt * k3, UT, pv, distT)
    return XT + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def deriv_batch(X: np.ndarray, U: np.ndarray, pv: np.ndarray,
                dist: np.ndarray | None = None) -> np.ndarray:
    """dX/dt (N, 12) for states X (N, 12), inputs U (N, 5), optional dist (N, 6) or (6,)."""
    d = None if dist is None else np.broadcast_to(dist, (X.shape[0], 6)).T
    return deriv_t(np.ascontiguousarray(X.T), np.ascontiguousarray(U.T), pv, d).T


def rk4_batch(X: np.ndarray, U: np.ndarray, pv: np.ndarray, dt: float,
              dist: np.ndarray | None = None) -> np.ndarray:
    """One RK4 step (N, 12) of every row with its input held over ``dt`` seconds."""
    d = None if dist is None else np.broadcast_to(dist, (X.shape[0], 6)).T
    return rk4_t(np.ascontiguousarray(X.T), np.ascontiguousarray(U.T), pv, dt, d).T
