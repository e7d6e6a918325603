"""Common machinery of the continuous-time output-injection observers of paper 1
(ireaco2013 eq. 22 / 29): a copy of the model plus a correction on the measured outputs,

    dx^/dt = f(x^, u) + Lambda(e),   e = y - x^ on measured channels (angles wrapped),

integrated over the real dt in RK4 sub-steps, u held (zero-order hold) and y interpolated
linearly between the previous and the current sample (first-order hold, see
:func:`_kernels.injection_observer_step`; the first step after reset holds y). Per
second-order channel (q, dq) of :data:`state.CHANNELS`:

* q measured (the papers' case):   Lambda_q = k1 phi(e_q),  Lambda_dq = k2 phi(e_q)
  (paper 1 eq. 27-28 for HGO, eq. 31-33 for SMO);
* dq measured as well (e.g. the "full" mask): an extra first-order term k1 phi(e_dq) on dq;
* only dq measured: Lambda_dq = k1 phi(e_dq); neither measured: open-loop model copy.

phi is the identity (HGO), sign (SMO) or sat(e / boundary layer) (SMO with boundary layer).
"""

from __future__ import annotations

import numpy as np

from mavobs import _jit
from mavobs.model import state as S
from mavobs.observers import _kernels
from mavobs.observers._common import ANGLE_IDX, n_substeps
from mavobs.observers.base import Estimate, check_step_args, check_x0


class InjectionObserver:
    """Base class; subclasses set the gains in ``__init__`` via :meth:`_setup`."""

    name = "injection"
    default_mask = S.MASK_POSE

    def _setup(self, vehicle, mask, k1, k2, mode: int, boundary, h_max: float):
        self.vehicle = vehicle
        self.mask = mask
        self._pv = vehicle.vector()
        self._mode = int(mode)
        self._h_max = float(h_max)
        src1 = -np.ones(S.N_STATE, dtype=np.int64)
        src2 = -np.ones(S.N_STATE, dtype=np.int64)
        g1 = np.zeros(S.N_STATE)
        g2 = np.zeros(S.N_STATE)
        bl = np.ones(S.N_STATE)
        for c, (q, dq) in enumerate(S.CHANNELS):
            bl[q] = boundary[c]
            bl[dq] = boundary[c]
            if mask[q]:
                src1[q], g1[q] = q, k1[c]
                src1[dq], g1[dq] = q, k2[c]
                if mask[dq]:
                    src2[dq], g2[dq] = dq, k1[c]
            elif mask[dq]:
                src1[dq], g1[dq] = dq, k1[c]
        self._src1, self._src2, self._g1, self._g2, self._bl = src1, src2, g1, g2, bl
        self._is_angle = np.zeros(S.N_STATE, dtype=np.bool_)
        self._is_angle[ANGLE_IDX] = True
        self._work = np.zeros((7, S.N_STATE))
        self._x = np.zeros(S.N_STATE)
        # built in mavobs._jit's interpreted mode: the same kernel run by CPython (no numba)
        self._kstep = (_jit.resolve(_kernels.injection_observer_step)
                       if _jit.mode() == _jit.INTERPRETED else None)

    @property
    def gains(self) -> dict:
        """The injection gains actually used: {state name: [(source state name, gain), ...]}."""
        out = {}
        for i in range(S.N_STATE):
            terms = [(S.STATE_NAMES[s], float(g)) for s, g in
                     ((self._src1[i], self._g1[i]), (self._src2[i], self._g2[i])) if s >= 0]
            if terms:
                out[S.STATE_NAMES[i]] = terms
        return out

    def reset(self, x0, P0=None) -> None:
        """Start from ``x0`` (12,), mavobs order; ``P0`` is ignored (deterministic observer)."""
        self._x = check_x0(x0)
        self._y_prev = None

    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    def step(self, y, u, dt) -> Estimate:
        """Advance over ``dt`` s with measurement ``y`` (12,) and input ``u`` (5,) held."""
        y, u, dt = check_step_args(y, u, dt, self.mask)
        innov = np.empty(S.N_STATE)
        x = self._x.copy()
        ya = y if self._y_prev is None else self._y_prev
        (self._kstep or _kernels.injection_observer_step)(
            x, ya, y, u, self._pv, self.mask, self._is_angle, self._src1, self._g1, self._src2,
            self._g2, self._mode, self._bl, dt, n_substeps(dt, self._h_max), self._work, innov)
        self._x = x
        self._y_prev = y.copy()
        return Estimate(x=x.copy(), P=None, innovation=innov, disturbance=None)
