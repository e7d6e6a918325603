"""Helpers shared by the experiments: build the other packages' parts by name, reporting a
missing part as a reason (the claim is then reported as blocked) instead of crashing; load a
scenario config."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mavobs import config


class Missing(Exception):
    """A part (observer, controller, trajectory) this experiment needs is not available."""


def _registry(modname: str, fn: str):
    import importlib

    try:
        mod = importlib.import_module(modname)
    except Exception as exc:  # a half-written sibling module must not crash the table
        raise Missing(f"{modname} not importable ({type(exc).__name__}: {exc})") from None
    f = getattr(mod, fn, None)
    if f is None:
        raise Missing(f"{modname}.{fn} does not exist yet")
    return f


def observer(name: str, vehicle, mask=None, cfg=None):
    make = _registry("mavobs.observers", "make_observer")
    try:
        return make(name, vehicle, mask=mask, config=cfg)
    except (KeyError, ModuleNotFoundError, ImportError) as exc:
        raise Missing(f"observer '{name}' not available ({exc})") from None
    except config.ConfigError as exc:
        if "unknown observer" in str(exc):
            raise Missing(f"observer '{name}' not built yet") from None
        raise


def controller(name: str, vehicle, cfg=None):
    make = _registry("mavobs.controllers", "make_controller")
    try:
        return make(name, vehicle, config=cfg)
    except (KeyError, ModuleNotFoundError, ImportError) as exc:
        raise Missing(f"controller '{name}' not available ({exc})") from None
    except config.ConfigError as exc:
        if "unknown controller" in str(exc):
            raise Missing(f"controller '{name}' not built yet") from None
        raise


def trajectory(spec):
    make = _registry("mavobs.trajectories", "make_trajectory")
    try:
        return make(spec)
    except (KeyError, ModuleNotFoundError, ImportError) as exc:
        raise Missing(f"trajectory {spec!r} not available ({exc})") from None


def load_scenario(cls, name: str, path: str | Path | None = None):
    """The scenario dataclass ``cls`` from configs/experiments/<name>.toml, or ``path``."""
    return config.load(cls, "experiments", path if path is not None else name)


def fmt(v: float, unit: str = "", digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return f"{v}"
    return f"{v:.{digits}g} {unit}".rstrip()
