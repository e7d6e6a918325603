"""The one angle wrap of the project: radians into [-pi, pi).

Three entry points, one formula: :func:`wrap_pi` for Python floats (controllers, trajectories,
the companion's per-frame checks), :data:`wrap_pi_kernel` (the same source as a lazy numba
kernel, :mod:`mavobs._jit`) for compiled kernels to call, and :func:`wrap_pi_array` for numpy
arrays. An angle already in range is returned unchanged (no rounding through ``a + pi - pi``).
"""

from __future__ import annotations

import math

import numpy as np

from mavobs import _jit

PI = math.pi
TWO_PI = 2.0 * math.pi


def wrap_pi(a: float) -> float:
    """``a`` (rad) wrapped into [-pi, pi); NaN stays NaN."""
    if -PI <= a < PI:
        return a
    return (a + PI) % TWO_PI - PI


#: :func:`wrap_pi` as a kernel, for numba-compiled callers (a global they reference)
wrap_pi_kernel = _jit.njit(cache=True)(wrap_pi)


def wrap_pi_array(a) -> np.ndarray:
    """Element-wise :func:`wrap_pi` of an array (any shape), as a new float array."""
    a = np.asarray(a, dtype=float)
    return np.where((a >= -PI) & (a < PI), a, (a + PI) % TWO_PI - PI)
