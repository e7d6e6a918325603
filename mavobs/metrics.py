"""Performance indices of the papers' experiments: RMS, MSE, FPM, SPM, BQR, settling time.

Pure numpy, no I/O. Every index works on uniformly sampled series (the closed-loop runner of
:mod:`mavobs.simulate` logs at a fixed rate), so "mean over the run" is the sample mean; a
non-uniform series should be resampled first. ``axis=0`` is time throughout: a (N,) series
gives a float, a (N, k) series gives (k,) per column.

Error convention (paper 4, eq. 36): ``e = estimate - truth``.

Paper 4 (smfo2023, Section 4 and Table 3) names MSE, FPM ("first probability moment") and SPM
("second probability moment") without printing formulas; it says only that "the SPM represents a
measure of the dispersion concerning its FPM". We use the standard definitions of the first raw
moment and the second central moment of the reconstruction error::

    MSE = (1/N) sum_k e_k^2
    FPM = (1/N) sum_k e_k                      (the bias of the reconstruction)
    SPM = (1/N) sum_k (e_k - FPM)^2            (dispersion about the FPM: the variance)

so that MSE = SPM + FPM^2 exactly. The paper's Table 3 does NOT satisfy that identity (e.g.
xi_1: MSE 2.669, FPM -0.132, SPM 5.052), so the paper must compute its moments on something
else (its Figures 15-17 show them as running curves). Its values fit the moments of the
reconstructed signal itself (SPM = A^2/2 for a sine of amplitude A = 3.2, A^2 for a square,
A^2/3 for a sawtooth), but the amplitudes are not printed; the smfo2023 experiment prints that
reading beside ours. Our numbers are comparable with each other, not with the paper's values. BQR (the paper's "Best Quality of Reconstruction") names
the observer whose MSE and SPM are both the smaller.
"""

from __future__ import annotations

import math

import numpy as np


def _err(estimate, truth=None) -> np.ndarray:
    e = np.asarray(estimate, dtype=float)
    if truth is not None:
        e = e - np.asarray(truth, dtype=float)
    if e.ndim == 0 or e.shape[0] == 0:
        raise ValueError("metrics need a non-empty series (time along axis 0)")
    return e


def rms(estimate, truth=None, axis: int = 0):
    """Root mean square of ``e = estimate - truth`` (or of ``estimate`` when truth is None):
    ``sqrt((1/N) sum_k e_k^2)`` along ``axis`` (time). Units of the series."""
    e = _err(estimate, truth)
    return np.sqrt(np.mean(e * e, axis=axis))


def mse(estimate, truth=None, axis: int = 0):
    """Mean square error ``(1/N) sum_k e_k^2``, e = estimate - truth. Units squared."""
    e = _err(estimate, truth)
    return np.mean(e * e, axis=axis)


def fpm(estimate, truth=None, axis: int = 0):
    """First probability moment of the error: its mean ``(1/N) sum_k e_k`` (signed bias)."""
    e = _err(estimate, truth)
    return np.mean(e, axis=axis)


def spm(estimate, truth=None, axis: int = 0):
    """Second probability moment of the error about its FPM (second central moment, the
    population variance): ``(1/N) sum_k (e_k - FPM)^2``. Units squared."""
    e = _err(estimate, truth)
    m = np.mean(e, axis=axis, keepdims=True)
    d = e - m
    return np.mean(d * d, axis=axis)


def bqr(indices: dict[str, tuple[float, float]]) -> str:
    """Best Quality of Reconstruction (paper 4, Table 3): ``indices`` maps an observer name to
    its (MSE, SPM). Returns the name whose MSE AND SPM are both strictly the smallest, or
    ``"none"`` when no observer wins on both (e.g. one has the smaller MSE, the other the
    smaller SPM)."""
    if not indices:
        raise ValueError("bqr needs at least one observer")
    names = list(indices)
    for n in names:
        m, s = indices[n]
        if all(m < indices[o][0] and s < indices[o][1] for o in names if o != n):
            return n
    return "none"


def settling_time(t, y, target: float, start: float | None = None, band: float = 0.02) -> float:
    """Settling time (s) of the series ``y`` (N,) sampled at ``t`` (N,) towards ``target``, in
    a ``band`` (2 % by default) of the step size ``|start - target|`` (start defaults to y[0]).

    It is measured from t[0] to the first sample after which every sample stays inside
    ``|y - target| <= band * |start - target|``: ``t[i+1] - t[0]`` with i the last sample outside
    the band (0.0 if none is outside). ``inf`` if the last sample is still outside (never settles
    within the record). A zero step size uses an absolute band of ``band``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size == 0:
        raise ValueError("settling_time needs t and y of the same shape (N,), N > 0")
    s = float(y[0]) if start is None else float(start)
    width = band * abs(s - target)
    if width == 0.0:
        width = band
    outside = np.flatnonzero(np.abs(y - target) > width)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == t.size - 1:
        return math.inf
    return float(t[last + 1] - t[0])


def convergence_time(t, err, threshold: float) -> float:
    """Time (s, from t[0]) after which the error norm stays at or below ``threshold``:
    ``err`` (N,) or (N, k) (the norm over the k columns is taken). ``inf`` if it never does."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(err, dtype=float)
    n = np.abs(e) if e.ndim == 1 else np.linalg.norm(e, axis=1)
    outside = np.flatnonzero(n > threshold)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == t.size - 1:
        return math.inf
    return float(t[last + 1] - t[0])
