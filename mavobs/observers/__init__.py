"""Observers of the four papers, one contract (:mod:`mavobs.observers.base`).

``make_observer(name, vehicle, mask=None, config=None)`` builds one by name:

=========  ==========================================================  ============
name       what                                                        default mask
=========  ==========================================================  ============
hgo        high-gain observer, paper 1 eq. 22-28                       pose
smo        sliding-mode observer, paper 1 eq. 29-33                    pose
ekbf       extended Kalman-Bucy filter, paper 2 eq. 18-23              full
ekf        discrete EKF (filterpy), for comparison with ekbf           full
ukf        unscented KF (filterpy), for comparison with ekbf           full
iecon2006  discrete high-gain observer, paper 3 eq. 10                 pose
smco       sliding-mode classical observer, paper 4 eq. 11-24          full
smfo       sliding-mode fractional observer, paper 4 eq. 32-40         full
=========  ==========================================================  ============

``config`` is None (the shipped configs/observers/<name>.toml), a config dataclass, a dict,
or a TOML name/path. ``vehicle`` is a VehicleParams or a vehicle name (configs/vehicles/).
:func:`make_observer` is this package's edge: a name or a path becomes a config there
(:mod:`mavobs.config`, imported when it is called); each observer class takes its config
dataclass and a VehicleParams and reads no file (``config=None``: the dataclass defaults).
"""

from __future__ import annotations

import importlib

from mavobs.model.validate import ConfigError
from mavobs.observers.base import Estimate, ObserverInputError

#: name -> (module, class)
_REGISTRY = {
    "hgo": ("mavobs.observers.hgo", "HGO"),
    "smo": ("mavobs.observers.smo", "SMO"),
    "ekbf": ("mavobs.observers.ekbf", "EKBF"),
    "ekf": ("mavobs.observers.ekf", "FilterpyEKF"),
    "ukf": ("mavobs.observers.ukf", "FilterpyUKF"),
    "iecon2006": ("mavobs.observers.iecon2006", "IECON2006Observer"),
    "smco": ("mavobs.observers.smco", "SMCO"),
    "smfo": ("mavobs.observers.smfo", "SMFO"),
}


#: names accepted by :func:`make_observer` (modules are imported on first use, so importing
#: this package stays cheap: filterpy and scipy load only for the observers that need them)
OBSERVERS: tuple[str, ...] = tuple(_REGISTRY)


def observer_class(name: str):
    if name not in OBSERVERS:
        raise ConfigError(f"unknown observer '{name}': choose one of {', '.join(OBSERVERS)}")
    mod, cls = _REGISTRY[name]
    return getattr(importlib.import_module(mod), cls)


def flight_config(name: str) -> str | None:
    """The shipped config a flight (``mavobs run`` / ``mavobs demo``) uses for observer
    ``name`` when none is given: ``configs/observers/<name>_flight.toml`` where one exists
    (the Kalman filters and paper 3's observer: their paper gains leave a large bias under an
    unmodelled force, see those files), else None (the paper's ``<name>.toml``)."""
    from mavobs.config import CONFIG_DIR

    observer_class(name)
    return f"{name}_flight" if (CONFIG_DIR / "observers" / f"{name}_flight.toml").is_file() else None


def make_observer(name: str, vehicle, mask=None, config=None):
    """Build observer ``name`` for ``vehicle`` with measurement ``mask`` ((12,) bool, a
    state.MASKS name, or None for the observer's default) and ``config``."""
    from pathlib import Path

    from mavobs import config as edge

    cls = observer_class(name)
    if isinstance(mask, str):
        from mavobs.model.state import MASKS
        if mask not in MASKS:
            raise ConfigError(f"unknown mask '{mask}': choose one of {', '.join(MASKS)}")
        mask = MASKS[mask]
    cfg = edge.load_observer_config(name, config)
    if isinstance(vehicle, (str, Path)):
        vehicle = edge.load_vehicle(vehicle)
    return cls(config=cfg, vehicle=vehicle, mask=mask)


__all__ = ["OBSERVERS", "make_observer", "flight_config", "observer_class", "Estimate", "ObserverInputError"]
