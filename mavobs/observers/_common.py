"""Helpers shared by the observers: vehicle and config checks, measured-index arrays,
per-channel gain vectors, angle wrapping of innovations. No I/O: a config or vehicle named by
a string is loaded at the edge (:func:`mavobs.observers.make_observer`,
:mod:`mavobs.config`) and passed in built."""

from __future__ import annotations

import numpy as np

from mavobs.model import state as S
from mavobs.model.angles import wrap_pi_array
from mavobs.model.params import VehicleParams
from mavobs.model.validate import ConfigError, as_array
from mavobs.observers.base import check_mask

#: attitude indices whose innovation is wrapped to (-pi, pi]
ANGLE_IDX = np.arange(S.ATT.start, S.ATT.stop)


def check_vehicle(vehicle) -> VehicleParams:
    """``vehicle`` if it is a :class:`VehicleParams`, else a one-line :class:`ConfigError`."""
    if isinstance(vehicle, VehicleParams):
        return vehicle
    raise ConfigError(f"vehicle must be a VehicleParams, got {vehicle!r} (make_observer takes a "
                      f"vehicle name or TOML path too: mavobs.config.load_vehicle)")


def check_config(cls, name: str, cfg):
    """``cfg`` if it is a ``cls``; None: ``cls()``, the dataclass defaults (make_observer's None
    is the shipped configs/observers/<name>.toml instead); anything else a one-line
    :class:`ConfigError` (make_observer builds one from a dict or a TOML name)."""
    if cfg is None:
        return cls()
    if isinstance(cfg, cls):
        return cfg
    raise ConfigError(f"{name}: config must be a {cls.__name__}, got a {type(cfg).__name__} "
                      f"(make_observer takes a dict or a TOML name too: "
                      f"mavobs.config.load_observer_config)")


def mask_or_default(mask, default) -> np.ndarray:
    return check_mask(default if mask is None else mask)


def wrap_angle(a):
    """Wrap radians into [-pi, pi) (:func:`mavobs.model.angles.wrap_pi_array`)."""
    return wrap_pi_array(a)


def innovation(y: np.ndarray, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(12,) y - x on measured channels (angle entries wrapped), 0 elsewhere."""
    e = np.zeros(S.N_STATE)
    e[mask] = y[mask] - x[mask]
    e[ANGLE_IDX] = np.where(mask[ANGLE_IDX], wrap_angle(e[ANGLE_IDX]), 0.0)
    return e


def channel_vector(values, where: str) -> np.ndarray:
    """Six per-channel values in state.CHANNELS order (phi, theta, psi, x, y, z) from a scalar
    or a 6-sequence, all > 0."""
    a = as_array(values, len(S.CHANNELS), where)
    if not np.all(a > 0):
        raise ConfigError(f"{where}: every value must be > 0, got {a.tolist()}")
    return a


def positive(value: float, where: str) -> float:
    if not value > 0:
        raise ConfigError(f"{where}: must be > 0, got {value}")
    return float(value)


#: Sub-step bounds (s) shared by every observer that integrates over the real dt. The floor
#: bounds the work per second of telemetry (1e5 sub-steps a second: a 10 ms sample is at most
#: 1000); the ceiling keeps the integration first-order accurate against the fastest dynamics
#: modelled (paper 4's Ts = 25 ms is the coarsest shipped step; 0.1 s is 4 of those). ekf and
#: ukf have a floor of their own, 1e-4 s. docs/design-notes.md has the measured costs.
MIN_SUBSTEP_S = 1e-5
MAX_SUBSTEP_S = 0.1


def in_range(value: float, lo: float, hi: float, where: str, unit: str = "", why: str = "") -> float:
    """``value`` if ``lo <= value <= hi``, else a one-line :class:`ConfigError` naming the key,
    the accepted range and (``why``) what the range protects."""
    v = float(value)
    if not lo <= v <= hi:
        u = f" {unit}" if unit else ""
        w = f" ({why})" if why else ""
        raise ConfigError(f"{where}: must be in {lo:g}..{hi:g}{u}{w}, got {value:g}")
    return v


def substep_s(value: float, where: str) -> float:
    """A sub-step bound in MIN_SUBSTEP_S..MAX_SUBSTEP_S seconds."""
    return in_range(value, MIN_SUBSTEP_S, MAX_SUBSTEP_S, where, "s",
                    "the floor bounds the work per sample, the ceiling the integration error")


def n_substeps(dt: float, h_max: float) -> int:
    """Number of equal sub-steps so that each is <= h_max."""
    return max(1, int(np.ceil(dt / h_max - 1e-9)))
