"""The one angle wrap: Python, kernel (compiled and interpreted) and array forms agree, map
into [-pi, pi), keep an angle already in range bit for bit, and keep NaN."""

from __future__ import annotations

import math

import numpy as np

from mavobs import _jit
from mavobs.model.angles import wrap_pi, wrap_pi_array, wrap_pi_kernel


def test_forms_agree_and_range():
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.uniform(-50, 50, 500), [-math.pi, math.pi, 0.0, 3 * math.pi,
                                                    -3 * math.pi, 1e-300, -1e-300]])
    arr = wrap_pi_array(a)
    assert np.all((arr >= -math.pi) & (arr < math.pi))
    assert np.allclose(np.sin(arr), np.sin(a), atol=1e-12) and np.allclose(np.cos(arr), np.cos(a), atol=1e-12)
    py = np.array([wrap_pi(float(v)) for v in a])
    comp = np.array([_jit.compiled(wrap_pi_kernel)(float(v)) for v in a])
    with _jit.interpreted():
        interp = np.array([_jit.resolve(wrap_pi_kernel)(float(v)) for v in a])
    assert np.array_equal(py, arr) and np.array_equal(comp, arr) and np.array_equal(interp, arr)
    assert wrap_pi(math.pi) == -math.pi and wrap_pi(0.1) == 0.1 and wrap_pi(-1e-300) == -1e-300


def test_nan_stays_nan():
    assert math.isnan(wrap_pi(float("nan")))
    assert np.isnan(wrap_pi_array([np.nan, 1.0])[0])
