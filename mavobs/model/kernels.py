"""numba-compiled versions of the model kernels (``cache=True`` keeps start-up short after the
first run). Import these where per-step Python overhead matters (the emulator's physics loop,
observers' inner loops); the uncompiled originals in :mod:`mavobs.model.dynamics` are the
reference and the tests compare the two. Lazy (:mod:`mavobs._jit`): numba is imported when a
kernel is first needed compiled; interpreted they are the same Python functions.
"""

from __future__ import annotations

from mavobs import _jit
from mavobs.model import dynamics as _d

deriv_into = _jit.njit(cache=True, fastmath=False)(_d.deriv_into)
jac_x_into = _jit.njit(cache=True, fastmath=False)(_d.jac_x_into)
jac_u_into = _jit.njit(cache=True, fastmath=False)(_d.jac_u_into)


@_jit.njit(cache=True)
def rk4_into(x, u, pv, dist, dt, k1, k2, k3, k4, tmp, out):
    """One RK4 step of the model with inputs and disturbance held over ``dt``; all arrays
    preallocated (12,), result in ``out`` (may alias ``x``)."""
    deriv_into(x, u, pv, dist, k1)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    deriv_into(tmp, u, pv, dist, k2)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    deriv_into(tmp, u, pv, dist, k3)
    for i in range(12):
        tmp[i] = x[i] + dt * k3[i]
    deriv_into(tmp, u, pv, dist, k4)
    for i in range(12):
        out[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return out
