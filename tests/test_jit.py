"""mavobs._jit: one Python source per kernel, run compiled by numba or interpreted by CPython."""

import numpy as np

from mavobs import _jit
from mavobs.model import dynamics, kernels
from mavobs.observers import _kernels


def test_interpreted_kernels_are_the_python_functions_and_match_compiled():
    rng = np.random.default_rng(3)
    x = rng.normal(size=12)
    u = rng.normal(size=5)
    pv = np.abs(rng.normal(size=18)) + 0.1
    dist = rng.normal(size=6)
    k = [np.empty(12) for _ in range(5)]
    with _jit.interpreted():
        rk4 = _jit.resolve(kernels.rk4_into)
        a = rk4(x, u, pv, dist, 0.01, *k, np.empty(12))
        # its callee is the model's Python function (no numba dispatcher in the call tree)
        assert rk4.__globals__["deriv_into"].__code__ is dynamics.deriv_into.__code__
    b = _jit.resolve(kernels.rk4_into)(x, u, pv, dist, 0.01, *k, np.empty(12))
    assert type(b) is np.ndarray
    np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)


def test_list_kernels_write_their_outputs_back_and_return_the_same():
    y = np.array([0.5, 0, 0, 0, 0, 0, 3.0, -3.0, 0.1, 0, 0, 0])
    x = np.zeros(12)
    mask = np.ones(12, dtype=bool)
    ang = np.zeros(12, dtype=bool)
    ang[6:9] = True
    outs = []
    for interp in (True, False):
        out = np.full(12, np.nan)
        with _jit.interpreted(interp):
            _jit.resolve(_kernels.innovation_into)(y, x, mask, ang, out)
        outs.append(out)
    np.testing.assert_array_equal(outs[0], outs[1])
    assert np.isfinite(outs[0]).all()


def test_a_lazy_kernel_called_by_a_plain_numba_function_compiles():
    import numba

    @numba.njit
    def caller(x, u, pv, dist, out):
        kernels.deriv_into(x, u, pv, dist, out)   # a LazyKernel or its dispatcher: both type
        return out[0]

    x = np.arange(12.0)
    assert caller(x, np.ones(5), np.ones(18), np.zeros(6), np.empty(12)) == x[3]


def test_mode_is_compiled_by_default_and_restored():
    assert _jit.mode() == _jit.COMPILED
    with _jit.interpreted():
        assert _jit.mode() == _jit.INTERPRETED
    assert _jit.mode() == _jit.COMPILED
