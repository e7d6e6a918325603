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


#: Ranges shared by the experiments' scenario keys (configs/experiments/*.toml). The plant's
#: RK4 step: 10 us .. 10 ms (the shipped 1 ms resolves the motor lag and the fastest observer
#: poles; 1e-9 s was a run of 1e10 steps, a hang; 10 s a ValueError traceback). Observer and
#: control periods: one physics step .. 1 s, whole multiples of it. A run is at most 600 s and
#: at most MAX_PHYSICS_STEPS plant steps: each observer sample records a row of 72 float64
#: (576 bytes), so 600 000 rows are 346 MB (duration_s = 1e9 was a MemoryError traceback).
PHYSICS_DT_RANGE_S = (1e-5, 0.01)
SAMPLE_DT_MAX_S = 1.0
DURATION_RANGE_S = (0.1, 600.0)
MAX_PHYSICS_STEPS = 600_000


def _num(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) else repr(v)


def check_ranges(sc, ranges: dict) -> None:
    """Each scenario field named in ``ranges`` (name -> (lo, hi, unit)) within [lo, hi]: a
    scalar, or every entry of a tuple; ConfigError (one line naming the key and the range)."""
    for key, (lo, hi, unit) in ranges.items():
        value = getattr(sc, key)
        values = value if isinstance(value, (tuple, list)) else (value,)
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                u = f" {unit}" if unit else ""
                raise config.ConfigError(f"{key}: must be in {lo:g}..{hi:g}{u}, got "
                                         f"{_num(value) if len(values) == 1 else list(value)}")


def check_timing(sc, physics_dt_s: float, sample_dts: dict, durations: dict,
                 physics_key: str = "physics_dt_s") -> None:
    """The plant step in PHYSICS_DT_RANGE_S, each sample period (name -> value) a whole
    multiple of it up to SAMPLE_DT_MAX_S, each duration (name -> value) in DURATION_RANGE_S
    and at most MAX_PHYSICS_STEPS plant steps; ConfigError naming the key and the range."""
    lo, hi = PHYSICS_DT_RANGE_S
    if not lo <= physics_dt_s <= hi:
        raise config.ConfigError(f"{physics_key}: the plant step must be in {lo:g}..{hi:g} s, "
                                 f"got {physics_dt_s:g}")
    for key, dt in sample_dts.items():
        k = round(dt / physics_dt_s)
        if not (physics_dt_s <= dt * (1 + 1e-9) and dt <= SAMPLE_DT_MAX_S
                and abs(k * physics_dt_s - dt) <= 1e-9 * max(1.0, dt)):
            raise config.ConfigError(
                f"{key}: must be a whole multiple of {physics_key} ({physics_dt_s:g} s) in "
                f"{physics_dt_s:g}..{SAMPLE_DT_MAX_S:g} s, got {dt:g}")
    dlo, dhi = DURATION_RANGE_S
    for key, d in durations.items():
        if not dlo <= d <= dhi:
            raise config.ConfigError(f"{key}: must be in {dlo:g}..{dhi:g} s, got {d:g}")
        if d / physics_dt_s > MAX_PHYSICS_STEPS:
            raise config.ConfigError(
                f"{key}: {d:g} s at {physics_key} {physics_dt_s:g} s is {d / physics_dt_s:.3g} "
                f"plant steps, above {MAX_PHYSICS_STEPS} (576 bytes recorded per sample, and "
                f"minutes of CPU): shorten it or raise {physics_key}")


def check_names(observers=(), controllers=(), allowed_observers=None) -> None:
    """Observer and controller names a scenario file gives are known (ConfigError naming the
    key and the choices): an unknown one in a user's --config was a table of 'blocked' claims
    and exit 0. ``allowed_observers``: the ones this experiment can use."""
    from mavobs.controllers import CONTROLLERS
    from mavobs.observers import OBSERVERS

    choices = tuple(allowed_observers or OBSERVERS)
    for key, name in observers:
        if name not in choices:
            raise config.ConfigError(f"{key}: unknown observer '{name}' for this experiment: "
                                     f"choose one of {', '.join(choices)}")
    for key, name in controllers:
        if name not in CONTROLLERS:
            raise config.ConfigError(f"{key}: unknown controller '{name}': choose one of "
                                     f"{', '.join(CONTROLLERS)}")


def load_scenario(cls, name: str, path: str | Path | None = None):
    """The scenario dataclass ``cls`` from configs/experiments/<name>.toml, or ``path``."""
    return config.load(cls, "experiments", path if path is not None else name)


def fmt(v: float, unit: str = "", digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return f"{v}"
    return f"{v:.{digits}g} {unit}".rstrip()
