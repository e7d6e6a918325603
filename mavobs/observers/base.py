"""The one observer contract. Every observer in this package follows it; a conformance test
(tests/observers/test_conformance.py) runs each through it.

An observer is built whole from a frozen config and the vehicle (no attribute-setting after
construction), ``Cls(config, vehicle, mask=None)``: ``config`` an instance of the class's
``config_cls`` (None: its defaults), ``vehicle`` a VehicleParams; it reads no file (names and
TOML paths become configs at the edge, :func:`mavobs.observers.make_observer`). Then::

    obs.reset(x0, P0=None)          # x0 (12,) mavobs state order, model frame (state.py)
    est = obs.step(y, u, dt)        # y (12,) measurement, u (5,) input, dt > 0 seconds
    est.x, est.P, est.innovation, est.disturbance

``y`` is always a full 12-vector in mavobs order; only the entries where ``obs.mask`` is True
are read (unmeasured entries may hold anything, NaN included). ``u`` is
[thrust_n, tau_x_nm, tau_y_nm, tau_z_nm, omega_r_rad_s]. ``dt`` is the real, variable time
since the previous measurement (seconds, from the autopilot's clock, never the wall clock).

Bad input (wrong shape, NaN/inf in a measured channel or in u, dt <= 0 or non-finite) raises
:class:`ObserverInputError` with one clear line; the observer's state is left unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.errors import UserError
from mavobs.model.state import MASK_POSE, N_INPUT, N_STATE


class ObserverInputError(UserError, ValueError):
    """A measurement, input or dt handed to an observer is unusable (one clear line)."""


@dataclass(frozen=True)
class Estimate:
    """What one observer step returns.

    x           (12,) estimated state, mavobs order, model frame, SI
    P           (12, 12) covariance, or None for deterministic observers
    innovation  (12,) y - h(x_prior) on measured channels, 0 elsewhere
    disturbance (k,) disturbance estimate where the observer has one (smco/smfo: (12,)
                equivalent injection filtered, paper 4 eq. 24), else None
    """

    x: np.ndarray
    P: np.ndarray | None
    innovation: np.ndarray
    disturbance: np.ndarray | None = None


def check_mask(mask) -> np.ndarray:
    m = np.asarray(MASK_POSE if mask is None else mask, dtype=bool)
    if m.shape != (N_STATE,):
        raise ObserverInputError(f"measurement mask must have {N_STATE} entries, got {m.shape}")
    if not m.any():
        raise ObserverInputError("measurement mask selects no channel")
    return m


def check_step_args(y, u, dt, mask) -> tuple[np.ndarray, np.ndarray, float]:
    """Validate one step's arguments; returns (y, u, dt) as float arrays / float."""
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    if y.shape != (N_STATE,):
        raise ObserverInputError(f"measurement y must have shape ({N_STATE},), got {y.shape}")
    if u.shape != (N_INPUT,):
        raise ObserverInputError(f"input u must have shape ({N_INPUT},), got {u.shape}")
    if not np.all(np.isfinite(y[mask])):
        raise ObserverInputError("measurement has NaN or inf in a measured channel")
    if not np.all(np.isfinite(u)):
        raise ObserverInputError("input u has NaN or inf")
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ObserverInputError(f"dt must be a number, got {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0):
        raise ObserverInputError(f"dt must be finite and > 0 seconds, got {dt}")
    return y, u, dt


def check_x0(x0) -> np.ndarray:
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (N_STATE,) or not np.all(np.isfinite(x0)):
        raise ObserverInputError(f"x0 must be a finite ({N_STATE},) vector")
    return x0.copy()
