"""Sliding-mode classical observer of paper 4 (smfo2023, eq. 11-24) for disturbance
reconstruction, on the linear hover model of :mod:`mavobs.observers.linear_hover`.

All states measured (C = I12, eq. 31), so T = I, F11, F12, F21 are empty and F22 = F = A
(eq. 25). Observer, eq. 19, with e_y = x^ - y (paper's sign, eq. 22):

    dx^/dt = A x^ + B (u - u_e) - Gl e_y + Gnl v
    v = -rho ||D2|| Q2 e_y / ||Q2 e_y||   (0 when Q2 e_y = 0)                  (eq. 17/22)
    Gl = A - F22s  (eq. 20),  Gnl = ||D2|| I12 = I12  (eq. 21, 29)
    tau d(xi_e)/dt + xi_e = v                                                  (eq. 24)

Derivation of the signs (the printed Gl of eq. 28 is 1 - F22s on the diagonal: the paper put
the DISCRETE Ak, whose diagonal is 1, where the continuous F belongs; with A it is A - F22s):
the error e = x^ - x of a plant dx = A x + B du + D xi obeys de = F22s e + v - D xi. With
Q2 F22s + F22s' Q2 = -I (Q2 diagonal, Q2_ii = 1/(2|s_i|): exactly the printed
0.25, 0.1667, ..., 0.1, with 0.455 a typo for 0.0455), V = e' Q2 e gives

    dV/dt = -|e|^2 - 2 rho ||Q2 e|| - 2 e' Q2 D xi <= -|e|^2 - 2 ||Q2 e|| (rho - ||D xi||) < 0

for rho > ||D xi||: the sliding surface e = 0 is reached in finite time and on it the
equivalent injection v_eq = D xi, so xi_e (Estimate.disturbance, (12,) in state-derivative
units, mavobs order) reconstructs D xi. ``input_matrix`` (= B, (12, 5)) maps it back to the
input channels by least squares.

Discretisation: forward Euler on the measurement times (the paper simulates a discrete
model at Ts = 25 ms), long steps split into equal sub-steps of at most ``max_substep_s``,
the measurement interpolated linearly between samples (first-order hold), e_y taken at the
same instant as x^. The filter (eq. 24) is integrated exactly per sub-step. In discrete time
the unit-vector injection chatters with amplitude about rho h. With the paper's tau = 0.02 s
< Ts the filter hardly averages v: the reconstruction is good on a uniform 25 ms stream but
noisy when dt jitters; a longer tau averages it (docs/design-notes.md).
Disturbance estimate in discrete time (``reconstruction``). Eq. 24 filters v because on the
sliding surface (e = 0, de/dt = 0) the error equation de = F22s e + v - D xi gives v = D xi.
Stepped by forward Euler at h = 25 ms the error never reaches e = 0: it chatters in a band of
size rho h, and the error recursion e(k+1) = (I + h F22s) e(k) + h (v(k) - w(k)), w the plant's
per-step increment not in the model (= D xi), averaged over the chattering with e bounded,
gives mean(v) = mean(w) - F22s mean(e): the filtered v alone is biased, and the chattering is
not centred on e = 0.
"error_equation" (default) filters the whole equivalent injection v + F22s e (the error
equation with its de/dt, zero on average, left to the filter), unbiased for the Euler
recursion and equal to the paper's v in the continuous-time limit (e -> 0); "v" is the
paper's eq. 24 literally (docs/design-notes.md has the measured gains of both).
The same formula is used for the SMFO, whose fractional update has no such exact balance.

F22s and Q2 are given in paper 4's order [phi, dphi, theta, dtheta, psi, dpsi, x, dx, y, dy,
z, dz]; Q2 defaults to the Lyapunov solution (scipy), or the printed values if given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from mavobs.model import dynamics, state as S
from mavobs.model.validate import ConfigError
from mavobs.observers import _kernels
from mavobs.observers._common import (ANGLE_IDX, in_range, mask_or_default,
                                      check_config, check_vehicle, wrap_angle)
from mavobs.observers.base import (Estimate, ObserverInputError, check_step_args, check_x0)
from mavobs.observers.linear_hover import hover_linear_model

_F22S = (-2.0, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0, -9.0, -10.0, -11.0, -3.0, -5.0)

#: accepted F22s eigenvalues (1/s) and Euler sub-step (s): the sub-step floor is 0.1 ms (each
#: sub-step is one kernel call, and for the SMFO one pass over its memory; the smfo2023
#: experiment's finest check is 1 ms)
F22S_RANGE = (-1e3, -1e-3)
SUBSTEP_RANGE_S = (1e-4, 0.1)


@dataclass(frozen=True)
class SMCOConfig:
    """f22s_diag: stable design eigenvalues (1/s), paper 4 order (eq. 27); q2_diag: Lyapunov
    matrix (empty = solve it); rho: injection magnitude (state-derivative units, > ||D xi||);
    d2_norm: ||D2|| (Gnl = d2_norm I12); tau_s: disturbance filter time constant."""

    f22s_diag: tuple[float, ...] = _F22S
    q2_diag: tuple[float, ...] = ()
    rho: float = 2.5
    d2_norm: float = 1.0
    tau_s: float = 0.02
    max_substep_s: float = 0.025
    reconstruction: str = "error_equation"
    source: str = ""

    def __post_init__(self):
        if self.reconstruction not in ("error_equation", "v"):
            raise ConfigError(f"reconstruction '{self.reconstruction}': choose "
                                      "'error_equation' (v + F22s e) or 'v' (eq. 24 literally)")
        f = np.asarray(self.f22s_diag, dtype=float)
        if f.shape != (12,) or not np.all(f < 0):
            raise ConfigError("f22s_diag: need 12 negative (stable) eigenvalues")
        lo, hi = F22S_RANGE
        if not np.all((f >= lo) & (f <= hi)):
            raise ConfigError(
                f"f22s_diag: every eigenvalue must be in {lo:g}..{hi:g} 1/s (Q2 = 1/(2|s|) "
                f"stays finite), got {f.min():g}..{f.max():g}")
        q = np.asarray(self.q2_diag, dtype=float)
        if q.size and (q.shape != (12,) or not np.all(q > 0)):
            raise ConfigError("q2_diag: need 12 positive values, or [] to derive it")
        in_range(self.rho, 1e-6, 1e3, "rho", "state-derivative units",
                 "injection magnitude, > ||D xi||; its chattering is about rho h")
        in_range(self.d2_norm, 1e-6, 1e3, "d2_norm", "", "||D2||, Gnl = d2_norm I12")
        in_range(self.tau_s, 1e-3, 100.0, "tau_s", "s", "disturbance filter time constant")
        in_range(self.max_substep_s, *SUBSTEP_RANGE_S, "max_substep_s", "s",
                 "forward Euler sub-step: the floor bounds the work per sample (one kernel "
                 "call each)")
        fmax = float(np.max(np.abs(f)))
        if fmax * self.max_substep_s >= 2.0:
            raise ConfigError(
                f"max_substep_s: {self.max_substep_s:g} s times the fastest F22s eigenvalue "
                f"{fmax:g} 1/s is {fmax * self.max_substep_s:g}: forward Euler needs < 2 "
                f"(|1 + h s| < 1)")


def lyapunov_q2(f22s_diag) -> np.ndarray:
    """Q2 solving F22s' Q2 + Q2 F22s = -I (paper 4 eq. 17: 'a symmetric positive definite
    Lyapunov matrix for F22s'), (12, 12) in the order of ``f22s_diag``."""
    f = np.diag(np.asarray(f22s_diag, dtype=float))
    return solve_continuous_lyapunov(f.T, -np.eye(len(f)))


class SMCO:
    """Sliding-mode classical observer (paper 4 eq. 11-24). See module docstring."""

    name = "smco"
    config_cls = SMCOConfig
    default_mask = S.MASK_FULL

    def __init__(self, config: SMCOConfig | None = None, vehicle=None, mask=None):
        self.config = cfg = check_config(self.config_cls, self.name, config)
        self.vehicle = check_vehicle(vehicle)
        self.mask = mask_or_default(mask, self.default_mask)
        if not self.mask.all():
            raise ConfigError(
                f"{self.name} needs every state measured (paper 4: C = I12), got mask "
                f"{''.join('1' if m else '0' for m in self.mask)}")
        self.A, self.input_matrix = hover_linear_model(self.vehicle)
        self.u_e = dynamics.hover_input(self.vehicle)
        order = "smfo2023"
        self.F22s = S.paper_matrix_to_mavobs(np.diag(cfg.f22s_diag), order)
        q2 = np.diag(cfg.q2_diag) if len(cfg.q2_diag) else lyapunov_q2(cfg.f22s_diag)
        self.Q2 = S.paper_matrix_to_mavobs(q2, order)
        self.Gl = self.A - self.F22s                        # eq. 20 with T = I
        self._F22s_diag = np.diag(self.F22s).copy()
        self.Gnl = cfg.d2_norm * np.eye(S.N_STATE)          # eq. 21 / 29
        self._Ac = np.ascontiguousarray(self.A)
        self._Glc = np.ascontiguousarray(self.Gl)
        self._Q2c = np.ascontiguousarray(self.Q2)
        self._Bc = np.ascontiguousarray(self.input_matrix)
        self._is_angle = np.zeros(S.N_STATE, dtype=np.bool_)
        self._is_angle[ANGLE_IDX] = True
        self._work = np.zeros((5, S.N_STATE))
        self.reset(np.zeros(S.N_STATE))

    def reset(self, x0, P0=None) -> None:
        """Start from ``x0`` (12,); the disturbance estimate starts at 0."""
        self._x = check_x0(x0)
        self._xi = np.zeros(S.N_STATE)
        self._xc = np.zeros(S.N_STATE)      # filtered F22s e ("error_equation" reconstruction)
        self._y_prev = None
        self._reset_memory()

    def _reset_memory(self) -> None:
        # SMCO: a one-sample "memory" with weight 1 and alpha = 1 is forward Euler
        self._alpha = 1.0
        self._buf = np.zeros((1, S.N_STATE))
        self._weights = np.ones(1)
        self._ring = np.array([-1, 0], dtype=np.int64)

    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    def step(self, y, u, dt) -> Estimate:
        y, u, dt = check_step_args(y, u, dt, self.mask)
        ya = y if self._y_prev is None else self._y_prev
        du = u - self.u_e
        n = max(1, math.ceil(dt / self.config.max_substep_s - 1e-9))
        h = dt / n
        a_f = 1.0 - math.exp(-h / self.config.tau_s)        # exact ZOH of eq. 24
        x, xi = self._x.copy(), self._xi.copy()
        L = self._buf.shape[0]
        head0, count0 = int(self._ring[0]), int(self._ring[1])
        if n == 1:                                          # the rows this step overwrites
            slot = (head0 + 1) % L
            saved = self._buf[slot].copy()
        else:
            slot = [(head0 + 1 + k) % L for k in range(min(n, L))]
            saved = self._buf[slot]
        cfg = self.config
        xc = self._xc.copy()
        if cfg.reconstruction == "v":
            _kernels.sliding_observer_step(
                x, xi, ya, y, du, self._Ac, self._Bc, self._Glc, self._Q2c, self._is_angle,
                cfg.rho, cfg.d2_norm, a_f, h, n, self._buf, self._weights, self._ring,
                self._alpha, self._work)
        else:
            # one kernel call per sub-step (same arithmetic: the kernel interpolates y from ya
            # at the sub-step start), filtering F22s e at that instant beside v (eq. 24 linear)
            dy = y - ya
            dy[ANGLE_IDX] = wrap_angle(dy[ANGLE_IDX])
            for sub in range(n):
                ys = ya + (sub / n) * dy
                e = x - ys
                e[ANGLE_IDX] = wrap_angle(e[ANGLE_IDX])
                xc += a_f * (self._F22s_diag * e - xc)
                _kernels.sliding_observer_step(
                    x, xi, ys, ys, du, self._Ac, self._Bc, self._Glc, self._Q2c,
                    self._is_angle, cfg.rho, cfg.d2_norm, a_f, h, 1, self._buf, self._weights,
                    self._ring, self._alpha, self._work)
        if not (math.isfinite(x.sum()) and math.isfinite(xi.sum()) and math.isfinite(xc.sum())):
            self._ring[0], self._ring[1] = head0, count0
            self._buf[slot] = saved
            raise ObserverInputError(f"{self.name}: estimate diverged; state left unchanged")
        innov = y - self._x
        innov[ANGLE_IDX] = wrap_angle(innov[ANGLE_IDX])
        self._x, self._xi, self._xc, self._y_prev = x, xi, xc, y.copy()
        return Estimate(x=x.copy(), P=None, innovation=innov, disturbance=self.disturbance)

    @property
    def disturbance(self) -> np.ndarray:
        """(12,) current disturbance estimate: filtered v (+ filtered F22s e, see docstring)."""
        if self.config.reconstruction == "v":
            return self._xi.copy()
        return self._xi + self._xc
