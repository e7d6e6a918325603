"""Discrete extended Kalman filter (filterpy's ExtendedKalmanFilter) beside the EKBF, for
comparison: the same model, true Jacobian, Q, R and P0 as :mod:`mavobs.observers.ekbf`.

Per step of dt (predict then update, filterpy):

    x^- = RK4 of f over dt (sub-steps <= max_substep_s), F_d = I + F dt + F^2 dt^2 / 2
    P^- = F_d P F_d' + Q_d,  update with z = H y, R_d

With ``continuous_equivalent`` (default) Q_d = Q dt and R_d = R / dt, the discretisation of
the EKBF's spectral densities, so the two filters estimate the same thing; set it false to
use q_diag, r_diag as per-sample covariances. Innovation residuals of the angles are wrapped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from mavobs import _jit
from mavobs.model import kernels as _mk
from mavobs.model import state as S
from mavobs.observers._common import (ANGLE_IDX, in_range, mask_or_default, n_substeps,
                                      check_config, check_vehicle, wrap_angle)
from mavobs.observers.base import Estimate, ObserverInputError, check_step_args, check_x0
from mavobs.observers.ekbf import EKBFConfig, check_p0, default_p0

# called from Python every step: the numba dispatchers themselves (always compiled)
jac_x_into = _jit.compiled(_mk.jac_x_into)
rk4_into = _jit.compiled(_mk.rk4_into)


@dataclass(frozen=True)
class DiscreteKFConfig(EKBFConfig):
    """EKBF's Q, R (same fields, same paper order) plus how they are discretised; UKF sigma
    point parameters (Merwe scaled: alpha, beta, kappa; ignored by the EKF)."""

    continuous_equivalent: bool = True
    sigma_alpha: float = 0.1
    sigma_beta: float = 2.0
    sigma_kappa: float = 0.0

    def __post_init__(self):
        # the sub-steps only propagate the model (the covariance step is discrete, once per
        # sample), so the floor is 0.1 ms, not the EKBF's 10 us (docs/design-notes.md)
        in_range(self.max_substep_s, 1e-4, 0.1, "max_substep_s", "s",
                 "model propagation sub-step; the floor bounds the work per sample")
        super().__post_init__()
        # Merwe scaled sigma points: lambda = alpha^2 (n + kappa) - n, weights need n + lambda
        # = alpha^2 (n + kappa) > 0; alpha 1e-4..1 (1e-3 is the usual smallest), beta 0..10
        # (2 is optimal for Gaussians)
        n = S.N_STATE
        in_range(self.sigma_alpha, 1e-4, 1.0, "sigma_alpha", "", "Merwe sigma point spread")
        in_range(self.sigma_beta, 0.0, 10.0, "sigma_beta", "", "Merwe prior weight, 2 for Gaussians")
        in_range(self.sigma_kappa, -n + 1.0, 100.0, "sigma_kappa", "",
                 f"Merwe secondary scaling, > -{n} so that the weights exist")


class ModelPropagator:
    """RK4 of the vehicle model with u held, in sub-steps (compiled kernels.rk4_into)."""

    def __init__(self, vehicle, max_substep_s: float):
        self._pv = vehicle.vector()
        self._h_max = max_substep_s
        self._z6 = np.zeros(6)
        self._k = [np.zeros(S.N_STATE) for _ in range(5)]

    def __call__(self, x, u, dt):
        n = n_substeps(dt, self._h_max)
        h = dt / n
        x = np.array(x, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        for _ in range(n):
            rk4_into(x, u, self._pv, self._z6, h, *self._k, x)
        return x

    def jacobian(self, x, u):
        out = np.empty((S.N_STATE, S.N_STATE))
        jac_x_into(np.ascontiguousarray(x, dtype=float), u, self._pv, out)
        return out


def _residual_fn(meas):
    ang = np.isin(meas, ANGLE_IDX)

    def residual(a, b):
        r = np.subtract(a, b)
        r[ang] = wrap_angle(r[ang])
        return r
    return residual


class _EKF(ExtendedKalmanFilter):
    def predict_x(self, u=0):
        self.x = self._propagate(self.x, u, self._dt)


class FilterpyEKF:
    """Discrete EKF (filterpy) on the papers' model. See module docstring."""

    name = "ekf"
    config_cls = DiscreteKFConfig
    default_mask = S.MASK_FULL

    def __init__(self, config: DiscreteKFConfig | None = None, vehicle=None, mask=None):
        self.config = cfg = check_config(DiscreteKFConfig, self.name, config)
        self.vehicle = check_vehicle(vehicle)
        self.mask = mask_or_default(mask, self.default_mask)
        self.Q, r_full = cfg.matrices()
        self._meas = np.flatnonzero(self.mask)
        self.R = r_full[np.ix_(self._meas, self._meas)]
        self._H = np.eye(S.N_STATE)[self._meas]
        self._prop = ModelPropagator(self.vehicle, cfg.max_substep_s)
        self._residual = _residual_fn(self._meas)
        self.reset(np.zeros(S.N_STATE))

    def _discrete_qr(self, dt):
        if self.config.continuous_equivalent:
            return self.Q * dt, self.R / dt
        return self.Q, self.R

    def reset(self, x0, P0=None) -> None:
        x0 = check_x0(x0)
        f = _EKF(dim_x=S.N_STATE, dim_z=len(self._meas))
        f._propagate = self._prop
        f.x = x0
        f.P = default_p0(x0) if P0 is None else check_p0(P0)
        self._f = f

    @property
    def x(self) -> np.ndarray:
        return np.array(self._f.x, dtype=float)

    @property
    def P(self) -> np.ndarray:
        return np.array(self._f.P, dtype=float)

    def step(self, y, u, dt) -> Estimate:
        y, u, dt = check_step_args(y, u, dt, self.mask)
        f = self._f
        saved = (f.x.copy(), f.P.copy())
        qd, rd = self._discrete_qr(dt)
        try:
            F = self._prop.jacobian(f.x, u)
            f.F = np.eye(S.N_STATE) + F * dt + (F @ F) * (0.5 * dt * dt)
            f.Q = qd
            f._dt = dt
            f.predict(u=u)
            prior = np.array(f.x, dtype=float)
            H = self._H
            f.update(y[self._meas], HJacobian=lambda x: H, Hx=lambda x: x[self._meas], R=rd,
                     residual=self._residual)
            x = self._floor_and_check()
        except (FloatingPointError, np.linalg.LinAlgError):
            f.x, f.P = saved
            raise ObserverInputError(f"{self.name}: filter diverged; state left unchanged, "
                                     "call reset()") from None
        return self._estimate(x, y, prior)

    def _floor_and_check(self) -> np.ndarray:
        """After an update: paper 2's lower bound on diag(P), then the state (12,), raising
        FloatingPointError when x or P is no longer finite (the caller restores and reports)."""
        f = self._f
        d = np.diag(f.P)
        if np.any(d < self.config.p_floor):
            f.P = f.P + np.diag(np.maximum(self.config.p_floor - d, 0.0))
        x = np.array(f.x, dtype=float)
        if not np.all(np.isfinite(x)) or not np.all(np.isfinite(f.P)):
            raise FloatingPointError
        return x

    def _estimate(self, x: np.ndarray, y: np.ndarray, prior: np.ndarray) -> Estimate:
        """The contract's Estimate: innovation y - x_prior on the measured channels (angles wrapped)."""
        innov = np.zeros(S.N_STATE)
        innov[self._meas] = self._residual(y[self._meas], prior[self._meas])
        return Estimate(x=x, P=np.array(self._f.P, dtype=float), innovation=innov, disturbance=None)
