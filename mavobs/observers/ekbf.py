"""Extended Kalman-Bucy filter of paper 2 (ekbf-smc-ga, eq. 18-23).

Continuous-time filter (eq. 20), F the TRUE Jacobian of f at x^ (eq. 21; the printed F of
eq. 22 is incomplete, :func:`mavobs.model.dynamics.jac_x_into` is the full one):

    dx^/dt = f(x^, u) + K (y - H x^)
    dP/dt  = F P + P F' - K H P + Q,      K = P H' R^-1

H selects the measured states of the mask (eq. 22: H = I12 for the full mask).
Q = R = diag(1e-4 I7, 1e-3 I5) in paper 2's state order [x, dx, y, dy, z, dz, phi, dphi,
theta, dtheta, psi, dpsi] (paper 2, section 5), converted with
:func:`state.paper_matrix_to_mavobs`; P0 = diag(x0^2 + 1) (paper 2, section 5) unless
given; a lower bound ``p_floor`` on diag(P) ("P must not go to zero", section 3).

Integration over the real dt: equal sub-steps of at most ``max_substep_s``, each a Lie
splitting of the ODE into the prediction flow and the measurement flow, the latter solved
exactly (see :func:`mavobs.observers._kernels.ekbf_step`), y interpolated linearly between
the previous and the current sample (first-order hold); the scheme is first-order
consistent with eq. 20 and its stationary P tends to the Kalman-Bucy (CARE) solution as the
sub-step shrinks (tested). The whole step is one numba kernel.

Units: Q in (state unit)^2/s, R in (measurement unit)^2 s (spectral densities).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs.model import state as S
from mavobs.model.validate import ConfigError
from mavobs.observers import _kernels
from mavobs.observers._common import (ANGLE_IDX, in_range, mask_or_default, n_substeps,
                                      check_config, check_vehicle, substep_s)
from mavobs.observers.base import Estimate, ObserverInputError, check_step_args, check_x0

_PAPER2_DIAG = (1e-4,) * 7 + (1e-3,) * 5

#: accepted q_diag / r_diag entries (spectral densities; the shipped ones are 1e-4 .. 10: R^-1
#: and the Riccati rates stay within float range) and p_floor; the sub-step is
#: _common.MIN/MAX_SUBSTEP_S
NOISE_RANGE = (1e-12, 1e6)
P_FLOOR_RANGE = (1e-12, 1e3)


@dataclass(frozen=True)
class EKBFConfig:
    """q_diag, r_diag: 12 diagonal entries each, in ``order`` (a paper name of
    state.PAPER_ORDERS, or "mavobs"), each in NOISE_RANGE. p_floor: lower bound of diag(P)
    (P_FLOOR_RANGE). max_substep_s: 1e-5 .. 0.1 s (the floor bounds the Riccati sub-steps of
    a sample)."""

    q_diag: tuple[float, ...] = _PAPER2_DIAG
    r_diag: tuple[float, ...] = _PAPER2_DIAG
    order: str = "ekbf_smc"
    p_floor: float = 1e-6
    max_substep_s: float = 0.005
    source: str = ""

    def __post_init__(self):
        for key in ("q_diag", "r_diag"):
            v = np.asarray(getattr(self, key), dtype=float)
            if v.shape != (S.N_STATE,) or not np.all(v > 0):
                raise ConfigError(f"ekbf.{key}: need {S.N_STATE} values > 0")
            lo, hi = NOISE_RANGE
            if not np.all((v >= lo) & (v <= hi)):
                raise ConfigError(
                    f"ekbf.{key}: every value must be in {lo:g}..{hi:g} (R^-1 and the Riccati "
                    f"rates stay within float range), got {v.min():g}..{v.max():g}")
        if self.order != "mavobs" and self.order not in S.PAPER_ORDERS:
            raise ConfigError(
                f"ekbf.order: '{self.order}' is not one of mavobs, {', '.join(S.PAPER_ORDERS)}")
        in_range(self.p_floor, *P_FLOOR_RANGE, "ekbf.p_floor", "",
                 "a lower bound of diag(P), in the units of Q s")
        substep_s(self.max_substep_s, "ekbf.max_substep_s")

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(Q, R), each (12, 12) in mavobs order."""
        q = np.diag(np.asarray(self.q_diag, dtype=float))
        r = np.diag(np.asarray(self.r_diag, dtype=float))
        if self.order != "mavobs":
            q = S.paper_matrix_to_mavobs(q, self.order)
            r = S.paper_matrix_to_mavobs(r, self.order)
        return q, r


def default_p0(x0: np.ndarray) -> np.ndarray:
    """Paper 2's P0 = diag(x0^2 + 1), (12, 12)."""
    return np.diag(np.asarray(x0, dtype=float) ** 2 + 1.0)


def check_p0(P0) -> np.ndarray:
    P0 = np.array(P0, dtype=float)
    if P0.shape != (S.N_STATE, S.N_STATE) or not np.all(np.isfinite(P0)):
        raise ObserverInputError(f"P0 must be a finite ({S.N_STATE}, {S.N_STATE}) matrix")
    if not np.allclose(P0, P0.T, atol=1e-12 * max(1.0, np.abs(P0).max())):
        raise ObserverInputError("P0 must be symmetric")
    try:
        np.linalg.cholesky(P0)
    except np.linalg.LinAlgError:
        raise ObserverInputError("P0 must be positive definite") from None
    return P0


class EKBF:
    """Extended Kalman-Bucy filter (paper 2 eq. 18-23). See module docstring.

    ``P`` (12, 12) covariance, mavobs order. Estimate.P is a copy."""

    name = "ekbf"
    config_cls = EKBFConfig
    default_mask = S.MASK_FULL

    def __init__(self, config: EKBFConfig | None = None, vehicle=None, mask=None):
        self.config = cfg = check_config(EKBFConfig, "ekbf", config)
        self.vehicle = check_vehicle(vehicle)
        self.mask = mask_or_default(mask, self.default_mask)
        self._pv = self.vehicle.vector()
        self.Q, r_full = cfg.matrices()
        self._meas = np.flatnonzero(self.mask).astype(np.int64)
        self.R = np.ascontiguousarray(r_full[np.ix_(self._meas, self._meas)])
        self._is_angle = np.zeros(S.N_STATE, dtype=np.bool_)
        self._is_angle[ANGLE_IDX] = True
        self._work = np.zeros((4, S.N_STATE, S.N_STATE))
        self._mwork = np.zeros((3, S.N_STATE, S.N_STATE))
        self.reset(np.zeros(S.N_STATE))

    def reset(self, x0, P0=None) -> None:
        """Start from ``x0`` (12,) with covariance ``P0`` (default diag(x0^2 + 1))."""
        x0 = check_x0(x0)
        self._P = default_p0(x0) if P0 is None else check_p0(P0)
        self._x = x0
        self._y_prev = None

    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        return self._P.copy()

    def step(self, y, u, dt) -> Estimate:
        """Integrate eq. 20 over ``dt`` s with ``y`` (12,) and ``u`` (5,) held."""
        y, u, dt = check_step_args(y, u, dt, self.mask)
        x = self._x.copy()
        P = self._P.copy()
        innov = np.zeros(S.N_STATE)
        ya = y if self._y_prev is None else self._y_prev
        ok = _kernels.ekbf_step(x, P, ya, y, u, self._pv, self._meas, self._is_angle, self.Q,
                                self.R, self.config.p_floor, dt,
                                n_substeps(dt, self.config.max_substep_s), innov,
                                self._work, self._mwork)
        if not ok or not np.all(np.isfinite(x)):
            raise ObserverInputError("ekbf: innovation covariance lost positive definiteness "
                                     "(diverged); state left unchanged, call reset()")
        self._x, self._P = x, P
        self._y_prev = y.copy()
        return Estimate(x=x.copy(), P=P.copy(), innovation=innov, disturbance=None)
