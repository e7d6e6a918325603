"""Discrete-time high-gain observer of paper 3 (iecon2006, eq. 10 and Theorem 1).

Euler-discretised model x(k+1) = x(k) + Ts (A x(k) + phi(x1, x2, u)), y = C x = q
(positions and Euler angles measured; velocities estimated), A the chain of integrators
[[0, I6], [0, 0]] and phi the accelerations (here f of :mod:`mavobs.model.dynamics`).
Observer, eq. 10:

    x^(k+1) = x^(k) + Ts (A x^(k) + phi(x^(k), u(k))) - Delta_Theta^-1 H (C x^(k) - y(k))

The printed Delta_Theta is garbled ("diag(Theta I, Theta I)" would not give the proof's
identities). The proof needs Delta A Delta^-1 = Theta A and C Delta^-1 = Theta C, which with
Delta = diag(d1 I6, d2 I6) forces d1/d2 = Theta and d1 = 1/Theta:

    Delta_Theta = diag(I6 / Theta, I6 / Theta^2)

(The other reading of the garbled text, Delta = diag(Theta I6, Theta^2 I6) with the proof's
"Delta A Delta^-1 = Theta^-1 A" and A-bar = I + Theta^-1 (Ts A - H C), gives the same observer:
H is placed for the poles of A-bar and Theta cancels in Delta^-1 H, see below.)
Then eps = Delta (x^ - x) obeys eps(k+1) = (I12 + Theta (Ts A - H C)) eps + Delta Ts dphi
(eq. 14-15). H (12 x 6) = [H1; H2] with diagonal H1, H2 splits this into six 2x2 blocks
[[1 - Theta h1, Theta Ts], [-Theta h2, 1]] with characteristic polynomial
l^2 - (2 - Theta h1) l + 1 - Theta h1 + Theta^2 Ts h2; poles (p1, p2) give

    h1 = (2 - p1 - p2) / Theta,      h2 = (1 - p1)(1 - p2) / (Theta^2 Ts)

and the correction Delta^-1 H applies 2 - p1 - p2 to q and (1 - p1)(1 - p2)/Ts to dq: Theta
scales H but cancels in the error poles, which are placed exactly (tested). Paper 3:
Theta = 5, poles sigma1 = (0.70, ..., 0.75), sigma2 = sigma1 ("twice"): channel j of the
paper's order q = [X, Y, Z, psi, theta, phi] gets the double pole sigma1_j.

Variable dt: the poles are those of one period Ts = 1/14 s; for a step of dt the observer
uses p^(dt/Ts) (the same continuous-time decay rate ln(p)/Ts) and recomputes h1, h2 for that
dt (closed form above, no matrix solve).

Time indexing: eq. 10 is a one-step PREDICTOR. ``step(y_k, u, dt)`` returns x^(k) computed
from x^(k-1), u and the previous measurement y(k-1); y_k is kept for the next step.
``innovation`` is y_k - C x^(k).

First step after reset. Eq. 10 at k = 0 corrects x^(1) with y(0). A runner (mavobs.simulate,
the companion) resets the observer with x^(0) and first calls ``step`` with y(1): y(0) never
reaches the observer. The first step therefore corrects with y(1) in place of y(0) (they
differ by the motion of one sample, O(Ts |dq|), against an initial estimation error of any
size; docs/design-notes.md).
Channels whose rate is measured as well (a mask beyond the paper's) get an extra first-order
correction (1 - p) on dq; channels with q unmeasured get only that, or none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs import _jit
from mavobs.model import state as S
from mavobs.model.validate import ConfigError
from mavobs.observers import _kernels
from mavobs.observers._common import (ANGLE_IDX, in_range, mask_or_default, check_config,
                                      check_vehicle)
from mavobs.observers.base import Estimate, check_step_args, check_x0

_SIGMA1 = (0.70, 0.71, 0.72, 0.73, 0.74, 0.75)
#: paper 3's configuration order q = [X, Y, Z, psi, theta, phi] in mavobs indices
Q_ORDER = S.ORDER_IECON2006[:6]
DQ_ORDER = S.ORDER_IECON2006[6:]


@dataclass(frozen=True)
class IECON2006Config:
    """theta: high-gain parameter Theta; ts_s: the design period Ts (s); poles1, poles2: the
    two poles of each channel in paper 3's order [X, Y, Z, psi, theta, phi], inside (0, 1).

    Ranges: theta 0.1..100 (the gains scale as theta and theta^2 / Ts: 100 with Ts = 1 ms is
    1e7 1/s^2 already); ts_s 1 ms .. 1 s (the 1 kHz telemetry ceiling to a 1 Hz stream; the
    gains are rescaled to the real dt, see correction_gains)."""

    theta: float = 5.0
    ts_s: float = 1.0 / 14.0
    poles1: tuple[float, ...] = _SIGMA1
    poles2: tuple[float, ...] = _SIGMA1
    source: str = ""

    def __post_init__(self):
        in_range(self.theta, 0.1, 100.0, "iecon2006.theta", "", "high-gain parameter Theta")
        in_range(self.ts_s, 1e-3, 1.0, "iecon2006.ts_s", "s", "design period Ts")
        for key in ("poles1", "poles2"):
            v = np.asarray(getattr(self, key), dtype=float)
            if v.shape != (6,) or not np.all((v > 0) & (v < 1)):
                raise ConfigError(f"iecon2006.{key}: need 6 poles in (0, 1)")


def gain_h(theta: float, ts: float, p1, p2) -> tuple[np.ndarray, np.ndarray]:
    """Paper 3's H = [H1; H2] diagonals (6,), (6,) placing the block poles (p1, p2) of
    I + Theta (Ts A - H C); paper order."""
    p1 = np.asarray(p1, dtype=float)
    p2 = np.asarray(p2, dtype=float)
    h1 = (2.0 - p1 - p2) / theta
    h2 = (1.0 - p1) * (1.0 - p2) / (theta**2 * ts)
    return h1, h2


def error_matrix(theta: float, ts: float, h1, h2) -> np.ndarray:
    """A-bar = I12 + Theta (Ts A - H C) of eq. 14 (12 x 12, paper order [q; dq])."""
    n = 6
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    H = np.vstack([np.diag(h1), np.diag(h2)])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    return np.eye(2 * n) + theta * (ts * A - H @ C)


class IECON2006Observer:
    """Discrete high-gain observer (paper 3 eq. 10). See module docstring."""

    name = "iecon2006"
    config_cls = IECON2006Config
    default_mask = S.MASK_POSE

    def __init__(self, config: IECON2006Config | None = None, vehicle=None, mask=None):
        self.config = cfg = check_config(IECON2006Config, "iecon2006", config)
        self.vehicle = check_vehicle(vehicle)
        self.mask = mask_or_default(mask, self.default_mask)
        self._pv = self.vehicle.vector()
        self._p1 = np.asarray(cfg.poles1, dtype=float)
        self._p2 = np.asarray(cfg.poles2, dtype=float)
        #: H1, H2 diagonals at the design period Ts (paper order)
        self.h1, self.h2 = gain_h(cfg.theta, cfg.ts_s, self._p1, self._p2)
        self._qidx = np.ascontiguousarray(Q_ORDER, dtype=np.int64)
        self._dqidx = np.ascontiguousarray(DQ_ORDER, dtype=np.int64)
        self._is_angle = np.zeros(S.N_STATE, dtype=np.bool_)
        self._is_angle[ANGLE_IDX] = True
        self._work = np.zeros((2, S.N_STATE))
        # built in mavobs._jit's interpreted mode: the same kernels run by CPython (no numba)
        interp = _jit.mode() == _jit.INTERPRETED
        self._kstep = _jit.resolve(_kernels.iecon_observer_step) if interp else None
        self._kinnov = _jit.resolve(_kernels.innovation_into) if interp else None
        self.reset(np.zeros(S.N_STATE))

    def reset(self, x0, P0=None) -> None:
        """Start from ``x0`` (12,) at the time of the next step's previous sample (the first
        step corrects with its own measurement, see the module docstring)."""
        self._x = check_x0(x0)
        self._y_prev = None

    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    def correction_gains(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Delta^-1 H for a step of ``dt``: gains (6,) on q and (6,) on dq (paper order)."""
        r = dt / self.config.ts_s
        p1, p2 = self._p1**r, self._p2**r
        th = self.config.theta
        h1, h2 = gain_h(th, dt, p1, p2)
        return th * h1, th**2 * h2

    def step(self, y, u, dt) -> Estimate:
        y, u, dt = check_step_args(y, u, dt, self.mask)
        x = self._x.copy()
        # the first step after reset corrects with y_k standing in for y(k-1) (module docstring)
        y_prev = y if self._y_prev is None else self._y_prev
        (self._kstep or _kernels.iecon_observer_step)(
            x, y_prev, True, u, self._pv, self._p1, self._p2,
            self.config.ts_s, self._qidx, self._dqidx, self.mask, self._is_angle, dt,
            self._work)
        self._x = x
        self._y_prev = y.copy()
        innov = np.empty(S.N_STATE)
        (self._kinnov or _kernels.innovation_into)(y, x, self.mask, self._is_angle, innov)
        return Estimate(x=x.copy(), P=None, innovation=innov, disturbance=None)
