"""Unscented Kalman filter beside the EKBF, for comparison: same model (RK4 of f), Q, R, P0 and
discretisation as :mod:`mavobs.observers.ekf` (Q_d = Q dt, R_d = R / dt by default). Angle
residuals wrapped.

The maths is filterpy's UnscentedKalmanFilter with Merwe scaled sigma points (filterpy's own
weights), step for step: sigma points of (x, P) -> RK4 of each -> unscented transform (mean
Wm . X, covariance with wrapped residuals, + Q_d) -> sigma points redrawn from (x^-, P^-) ->
measurement transform (+ R_d), cross covariance, K = P_xz S^-1, x += K r, P -= K S K'.
What differs is only how it is computed: the 25 sigma points propagate in one compiled loop
and each sum over sigma points is one matrix product (filterpy loops in Python: ~1.1 ms a
step, too slow for 250 Hz). :class:`FilterpyReferenceUKF` runs filterpy itself on the same
model; a test holds the two equal to float rounding on a seeded run.
"""

from __future__ import annotations

import numba
import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from mavobs.model import state as S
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


class _Belief:
    """The filter's mean and covariance (what FilterpyEKF's helpers read as ``self._f``)."""

    __slots__ = ("x", "P")

    def __init__(self, x, P):
        self.x = x
        self.P = P


class FilterpyUKF(FilterpyEKF):
    """UKF (filterpy's maths, vectorised) on the papers' model. See module docstring."""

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

    def _sigmas(self, x, P) -> np.ndarray:
        """Merwe sigma points (2n+1, n): x, x + U[k], x - U[k] with U'U = (lambda + n) P."""
        U = np.linalg.cholesky(self._scale * P).T       # upper factor, as scipy's cholesky
        return np.concatenate((x[None, :], x + U, x - U))

    def step(self, y, u, dt) -> Estimate:
        y, u, dt = check_step_args(y, u, dt, self.mask)
        f = self._f
        saved = (f.x.copy(), f.P.copy())
        qd, rd = self._discrete_qr(dt)
        Wm, Wc, ang, ang_z, meas = self._Wm, self._Wc, S.ATT, self._ang_z, self._meas
        try:
            # predict: propagate the sigma points, unscented transform (+ Q_d)
            X = self._sigmas(f.x, f.P)
            n_sub = n_substeps(dt, self.config.max_substep_s)
            _propagate_rows(X, np.ascontiguousarray(u, dtype=float), self._pv, self._dist,
                            dt / n_sub, n_sub, *self._k)
            xm = Wm @ X
            D = X - xm
            D[:, ang] = wrap_angle(D[:, ang])
            Pm = (D.T * Wc) @ D + qd
            prior = xm.copy()
            # update: sigma points redrawn from (x^-, P^-), as filterpy does
            X = self._sigmas(xm, Pm)
            Z = X[:, meas]
            zp = Wm @ Z
            Dz = Z - zp
            Dz[:, ang_z] = wrap_angle(Dz[:, ang_z])
            Sz = (Dz.T * Wc) @ Dz + rd
            Dx = X - xm
            Dx[:, ang] = wrap_angle(Dx[:, ang])
            K = ((Dx.T * Wc) @ Dz) @ np.linalg.inv(Sz)
            r = self._residual(y[meas], zp)
            f.x = xm + K @ r
            f.P = Pm - K @ (Sz @ K.T)
            x = self._floor_and_check()
        except (FloatingPointError, np.linalg.LinAlgError):
            f.x, f.P = saved
            raise ObserverInputError(f"{self.name}: filter diverged (sigma points); state "
                                     "left unchanged, call reset()") from None
        return self._estimate(x, y, prior)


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
