"""The quadrotor model of the papers: ``xdot = f(t, x, u, p, dist)`` and its Jacobians.

Translation (paper 1 eq. 2-6, paper 2 eq. 10), world NWU, z up::

    m a = R(phi, theta, psi) e3 U1 - Kdt v - 1/2 rho A C v|v| + F_ext - m g e3

with R e3 = [c phi s theta c psi + s phi s psi, c phi s theta s psi - s phi c psi, c phi c theta]
(paper 1 eq. 5; the digest notes eq. 15's sign typo in the y row, fixed here).

Rotation (paper 1 eq. 11/13 with Kaf friction of eq. 9; paper 2 eq. 6), in Euler-angle rates,
the papers' small-angle model in which body rates and Euler rates coincide in the dynamics::

    Ix ddphi   = (Iy - Iz) dtheta dpsi + Jr dtheta Om + tau_x - Kaf_x dphi + tau_ext_x
    Iy ddtheta = (Iz - Ix) dphi dpsi   - Jr dphi Om   + tau_y - Kaf_y dtheta + tau_ext_y
    Iz ddpsi   = (Ix - Iy) dphi dtheta                + tau_z - Kaf_z dpsi + tau_ext_z

The kernels below are scalar code on flat arrays so that numba can compile them
(:mod:`mavobs.model.kernels`); the same Python source is used uncompiled here.

Shapes: ``x`` (12,) in :mod:`mavobs.model.state` order; ``u`` (5,) = [thrust_n, tau_x_nm,
tau_y_nm, tau_z_nm, omega_r_rad_s]; ``dist`` (6,) = [force_n (world NWU, 3), torque_nm (body, 3)]
or None.
"""

from __future__ import annotations

import math

import numpy as np

from mavobs.model.params import VehicleParams
from mavobs.model.state import N_INPUT, N_STATE

_ZERO6 = np.zeros(6)


def deriv_into(x, u, pv, dist, out):
    """Write f(x, u) into ``out`` (12,). Scalar code, numba-compatible; see module docstring."""
    m = pv[0]
    ix = pv[2]
    iy = pv[3]
    iz = pv[4]
    jr = pv[5]
    g = pv[8]
    vx = x[3]
    vy = x[4]
    vz = x[5]
    phi = x[6]
    th = x[7]
    psi = x[8]
    p = x[9]
    q = x[10]
    r = x[11]
    u1 = u[0]
    om = u[4]
    cph = math.cos(phi)
    sph = math.sin(phi)
    cth = math.cos(th)
    sth = math.sin(th)
    cps = math.cos(psi)
    sps = math.sin(psi)
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = ((cph * sth * cps + sph * sps) * u1 - pv[9] * vx - pv[15] * vx * abs(vx) + dist[0]) / m
    out[4] = ((cph * sth * sps - sph * cps) * u1 - pv[10] * vy - pv[16] * vy * abs(vy) + dist[1]) / m
    out[5] = (cph * cth * u1 - pv[11] * vz - pv[17] * vz * abs(vz) + dist[2]) / m - g
    out[6] = p
    out[7] = q
    out[8] = r
    out[9] = ((iy - iz) * q * r + jr * q * om + u[1] - pv[12] * p + dist[3]) / ix
    out[10] = ((iz - ix) * p * r - jr * p * om + u[2] - pv[13] * q + dist[4]) / iy
    out[11] = ((ix - iy) * p * q + u[3] - pv[14] * r + dist[5]) / iz
    return out


def jac_x_into(x, u, pv, out):
    """Write df/dx (12, 12) at (x, u) into ``out``; analytic (paper 2's printed F, eq. 22, is
    incomplete: this is the full Jacobian, including drag and the gyroscopic terms)."""
    m = pv[0]
    ix = pv[2]
    iy = pv[3]
    iz = pv[4]
    jr = pv[5]
    phi = x[6]
    th = x[7]
    psi = x[8]
    p = x[9]
    q = x[10]
    r = x[11]
    u1 = u[0]
    om = u[4]
    cph = math.cos(phi)
    sph = math.sin(phi)
    cth = math.cos(th)
    sth = math.sin(th)
    cps = math.cos(psi)
    sps = math.sin(psi)
    for i in range(12):
        for j in range(12):
            out[i, j] = 0.0
    out[0, 3] = 1.0
    out[1, 4] = 1.0
    out[2, 5] = 1.0
    # drag: d/dv of -(kdt v + k v|v|)/m = -(kdt + 2 k |v|)/m
    out[3, 3] = -(pv[9] + 2.0 * pv[15] * abs(x[3])) / m
    out[4, 4] = -(pv[10] + 2.0 * pv[16] * abs(x[4])) / m
    out[5, 5] = -(pv[11] + 2.0 * pv[17] * abs(x[5])) / m
    a = u1 / m
    out[3, 6] = a * (-sph * sth * cps + cph * sps)
    out[3, 7] = a * (cph * cth * cps)
    out[3, 8] = a * (-cph * sth * sps + sph * cps)
    out[4, 6] = a * (-sph * sth * sps - cph * cps)
    out[4, 7] = a * (cph * cth * sps)
    out[4, 8] = a * (cph * sth * cps + sph * sps)
    out[5, 6] = a * (-sph * cth)
    out[5, 7] = a * (-cph * sth)
    out[6, 9] = 1.0
    out[7, 10] = 1.0
    out[8, 11] = 1.0
    out[9, 9] = -pv[12] / ix
    out[9, 10] = ((iy - iz) * r + jr * om) / ix
    out[9, 11] = (iy - iz) * q / ix
    out[10, 9] = ((iz - ix) * r - jr * om) / iy
    out[10, 10] = -pv[13] / iy
    out[10, 11] = (iz - ix) * p / iy
    out[11, 9] = (ix - iy) * q / iz
    out[11, 10] = (ix - iy) * p / iz
    out[11, 11] = -pv[14] / iz
    return out


def jac_u_into(x, u, pv, out):
    """Write df/du (12, 5) at (x, u) into ``out``."""
    m = pv[0]
    ix = pv[2]
    iy = pv[3]
    iz = pv[4]
    jr = pv[5]
    phi = x[6]
    th = x[7]
    psi = x[8]
    cph = math.cos(phi)
    sph = math.sin(phi)
    cth = math.cos(th)
    sth = math.sin(th)
    cps = math.cos(psi)
    sps = math.sin(psi)
    for i in range(12):
        for j in range(5):
            out[i, j] = 0.0
    out[3, 0] = (cph * sth * cps + sph * sps) / m
    out[4, 0] = (cph * sth * sps - sph * cps) / m
    out[5, 0] = cph * cth / m
    out[9, 1] = 1.0 / ix
    out[10, 2] = 1.0 / iy
    out[11, 3] = 1.0 / iz
    out[9, 4] = jr * x[10] / ix
    out[10, 4] = -jr * x[9] / iy
    return out


# --- the public, allocating API --------------------------------------------------------------
def _pv(p) -> np.ndarray:
    return p._vector if isinstance(p, VehicleParams) else np.asarray(p, dtype=float)


def f(t: float, x: np.ndarray, u: np.ndarray, p, dist: np.ndarray | None = None) -> np.ndarray:
    """State derivative (12,) of the papers' model. ``t`` is unused (time-invariant model) but
    kept so the signature is python-control's ``f(t, x, u, params)``. ``p`` is a
    :class:`VehicleParams` or its :meth:`~VehicleParams.vector`."""
    out = np.empty(N_STATE)
    return deriv_into(x, u, _pv(p), _ZERO6 if dist is None else dist, out)


def jacobian_x(t: float, x: np.ndarray, u: np.ndarray, p) -> np.ndarray:
    """df/dx, shape (12, 12)."""
    return jac_x_into(x, u, _pv(p), np.empty((N_STATE, N_STATE)))


def jacobian_u(t: float, x: np.ndarray, u: np.ndarray, p) -> np.ndarray:
    """df/du, shape (12, 5)."""
    return jac_u_into(x, u, _pv(p), np.empty((N_STATE, N_INPUT)))


def hover_input(p: VehicleParams) -> np.ndarray:
    """The input (5,) that holds the vehicle at rest: U1 = m g, no torque, Om = 0."""
    u = np.zeros(N_INPUT)
    u[0] = p.hover_thrust_n
    return u
