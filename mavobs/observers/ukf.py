"""Unscented Kalman filter beside the EKBF, for comparison: same model (RK4 of f), Q, R, P0 and
discretisation as :mod:`mavobs.observers.ekf` (Q_d = Q dt, R_d = R / dt by default). Angle
residuals wrapped.

The maths is filterpy's UnscentedKalmanFilter with Merwe scaled sigma points (filterpy's own
weights), step for step: sigma points of (x, P) -> RK4 of each -> unscented transform (mean
Wm . X, covariance with wrapped residuals, + Q_d) -> sigma points redrawn from (x^-, P^-) ->
measurement transform (+ R_d), cross covariance, K = P_xz S^-1, x += K r, P -= K S K'.
What differs is only how it is computed: the whole step is one compiled kernel (numba, like
the other observers' inner loops in :mod:`mavobs.observers._kernels`), each sum over sigma
points one matrix product (filterpy loops over them in Python; docs/design-notes.md).
:class:`FilterpyReferenceUKF` runs filterpy itself on the same model; a test holds the two
equal to float rounding on seeded runs.
"""

from __future__ import annotations

import numba
import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from mavobs.model import state as S
from mavobs.model.angles import wrap_pi_kernel as _wrap
from mavobs.model.kernels import rk4_into
from mavobs.observers._common import ANGLE_IDX, n_substeps, wrap_angle
from mavobs.observers.base import Estimate, ObserverInputError, check_step_args, check_x0
from mavobs.observers.ekbf import check_p0, default_p0
from mavobs.observers.ekf import FilterpyEKF


@numba.njit(cache=True)
def _propagate_rows(X, u, pv, dist, h, n_sub, k1, k2, k3, k4, tmp):
    """Each row of X (n, 12) advanced in place by ``n_sub`` RK4 steps of ``h`` (u held)."""
    for i in range(X.shape[0]):
        row = X[i]
        for _ in range(n_sub):
            rk4_into(row, u, pv, dist, h, k1, k2, k3, k4, tmp, row)


@numba.njit(cache=True)
def _wrap_cols(D, lo, hi):
    """D[:, lo:hi] wrapped into [-pi, pi) in place (mavobs.model.angles)."""
    for i in range(D.shape[0]):
        for j in range(lo, hi):
            D[i, j] = _wrap(D[i, j])


@numba.njit(cache=True)
def _sigmas_into(x, P, scale, X):
    """Merwe sigma points into X (2n+1, n): x, x + U[k], x - U[k], U'U = scale P (U = L')."""
    n = x.shape[0]
    L = np.linalg.cholesky(scale * P)
    for j in range(n):
        X[0, j] = x[j]
    for k in range(n):
        for j in range(n):
            X[k + 1, j] = x[j] + L[j, k]
            X[n + k + 1, j] = x[j] - L[j, k]


@numba.njit(cache=True)
def _weighted_cov(A, B, W):
    """sum_i W[i] outer(A[i], B[i])."""
    Aw = A.copy()
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            Aw[i, j] *= W[i]
    return np.ascontiguousarray(Aw.T) @ B


@numba.njit(cache=True)
def _ukf_step(x, P, u, pv, dist, h, n_sub, Wm, Wc, scale, qd, rd, meas, ang_lo, ang_hi,
              ang_z, z, p_floor, k1, k2, k3, k4, tmp):
    """One predict + update (filterpy's UnscentedKalmanFilter order), then FilterpyEKF's
    floor on diag(P); returns (posterior mean, posterior covariance, innovation (12,) of z
    against the prior, all finite). See the module docstring."""
    n = x.shape[0]
    m = meas.shape[0]
    X = np.empty((2 * n + 1, n))
    _sigmas_into(x, P, scale, X)
    _propagate_rows(X, u, pv, dist, h, n_sub, k1, k2, k3, k4, tmp)
    xm = Wm @ X
    D = X - xm
    _wrap_cols(D, ang_lo, ang_hi)
    Pm = _weighted_cov(D, D, Wc) + qd
    # update: sigma points redrawn from (x^-, P^-), as filterpy does
    _sigmas_into(xm, Pm, scale, X)
    Z = np.empty((2 * n + 1, m))
    for i in range(2 * n + 1):
        for j in range(m):
            Z[i, j] = X[i, meas[j]]
    zp = Wm @ Z
    Dz = Z - zp
    r = z - zp
    for j in ang_z:
        r[j] = _wrap(r[j])
        for i in range(2 * n + 1):
            Dz[i, j] = _wrap(Dz[i, j])
    Sz = _weighted_cov(Dz, Dz, Wc) + rd
    Dx = X - xm
    _wrap_cols(Dx, ang_lo, ang_hi)
    K = _weighted_cov(Dx, Dz, Wc) @ np.linalg.inv(Sz)
    xp = xm + K @ r
    Pp = Pm - K @ (Sz @ np.ascontiguousarray(K.T))
    for i in range(n):                  # FilterpyEKF._floor_and_check: P + diag(floor - d)
        d = Pp[i, i]
        if d < p_floor:
            Pp[i, i] = d + (p_floor - d)
    innov = np.zeros(n)                 # FilterpyEKF._estimate: residual of z at the prior
    for j in range(m):
        innov[meas[j]] = z[j] - xm[meas[j]]
    for j in ang_z:
        innov[meas[j]] = _wrap(innov[meas[j]])
    ok = np.all(np.isfinite(xp)) and np.all(np.isfinite(Pp))
    return xp, Pp, innov, ok


class _Belief:
    """The filter's mean and covariance (what FilterpyEKF's helpers read as ``self._f``)."""

    __slots__ = ("x", "P")

    def __init__(self, x, P):
        self.x = x
        self.P = P


class FilterpyUKF(FilterpyEKF):
    """UKF (filterpy's maths, compiled) on the papers' model. See module docstring."""

    name = "ukf"

    def reset(self, x0, P0=None) -> None:
        x0 = check_x0(x0)
        cfg = self.config
        n = S.N_STATE
        pts = MerweScaledSigmaPoints(n, alpha=cfg.sigma_alpha, beta=cfg.sigma_beta,
                                     kappa=cfg.sigma_kappa)
        self._Wm, self._Wc = pts.Wm.copy(), pts.Wc.copy()
        self._scale = cfg.sigma_alpha**2 * (n + cfg.sigma_kappa)    # lambda + n, as filterpy
        self._ang_z = np.flatnonzero(np.isin(self._meas, ANGLE_IDX))
        self._pv = self.vehicle.vector()
        self._dist = np.zeros(6)
        self._k = [np.zeros(n) for _ in range(5)]
        self._f = _Belief(np.array(x0, dtype=float),
                          default_p0(x0) if P0 is None else check_p0(P0))

    def step(self, y, u, dt) -> Estimate:
        y, u, dt = check_step_args(y, u, dt, self.mask)
        f = self._f
        qd, rd = self._discrete_qr(dt)
        try:
            n_sub = n_substeps(dt, self.config.max_substep_s)
            x, P, innov, ok = _ukf_step(
                f.x, f.P, np.ascontiguousarray(u, dtype=float), self._pv, self._dist,
                dt / n_sub, n_sub, self._Wm, self._Wc, self._scale, qd, rd, self._meas,
                S.ATT.start, S.ATT.stop, self._ang_z, y[self._meas], self.config.p_floor,
                *self._k)
            if not ok:
                raise FloatingPointError
        except (FloatingPointError, np.linalg.LinAlgError):
            raise ObserverInputError(f"{self.name}: filter diverged (sigma points); state "
                                     "left unchanged, call reset()") from None
        f.x, f.P = x, P
        return Estimate(x=x.copy(), P=P.copy(), innovation=innov, disturbance=None)


class FilterpyReferenceUKF(FilterpyEKF):
    """The same filter run by filterpy's UnscentedKalmanFilter itself (Python loops over the
    sigma points, ~1 ms a step): the reference :class:`FilterpyUKF` is tested against, and
    the baseline ``mavobs bench observers`` times it beside. Not registered as an observer."""

    name = "ukf"

    def reset(self, x0, P0=None) -> None:
        x0 = check_x0(x0)
        cfg = self.config
        pts = MerweScaledSigmaPoints(S.N_STATE, alpha=cfg.sigma_alpha, beta=cfg.sigma_beta,
                                     kappa=cfg.sigma_kappa)
        meas = self._meas
        prop = self._prop

        def fx(x, dt, u):
            return prop(x, u, dt)

        def hx(x):
            return x[meas]

        def residual_x(a, b):
            r = np.subtract(a, b)
            r[ANGLE_IDX] = wrap_angle(r[ANGLE_IDX])
            return r

        f = UnscentedKalmanFilter(dim_x=S.N_STATE, dim_z=len(meas), dt=0.02, hx=hx, fx=fx,
                                  points=pts, residual_x=residual_x,
                                  residual_z=self._residual)
        f.x = x0
        f.P = default_p0(x0) if P0 is None else check_p0(P0)
        self._f = f

    def step(self, y, u, dt) -> Estimate:
        y, u, dt = check_step_args(y, u, dt, self.mask)
        f = self._f
        saved = (f.x.copy(), f.P.copy())
        qd, rd = self._discrete_qr(dt)
        try:
            f.Q = qd
            f.predict(dt=dt, u=u)
            prior = np.array(f.x, dtype=float)
            f.update(y[self._meas], R=rd)
            x = self._floor_and_check()
        except (FloatingPointError, np.linalg.LinAlgError):
            f.x, f.P = saved
            raise ObserverInputError(f"{self.name}: filter diverged (sigma points); state "
                                     "left unchanged, call reset()") from None
        return self._estimate(x, y, prior)
