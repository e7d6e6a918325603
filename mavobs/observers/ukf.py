"""Unscented Kalman filter (filterpy's UnscentedKalmanFilter, Merwe scaled sigma points)
beside the EKBF, for comparison: same model (RK4 of f), Q, R, P0 and discretisation as
:mod:`mavobs.observers.ekf` (Q_d = Q dt, R_d = R / dt by default). Angle residuals wrapped.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from mavobs.model import state as S
from mavobs.observers._common import ANGLE_IDX, wrap_angle
from mavobs.observers.base import Estimate, ObserverInputError, check_step_args, check_x0
from mavobs.observers.ekbf import check_p0, default_p0
from mavobs.observers.ekf import FilterpyEKF


class FilterpyUKF(FilterpyEKF):
    """UKF (filterpy) on the papers' model. See module docstring."""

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
