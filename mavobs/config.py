"""The edge where configs are read: validated, frozen configuration loaded from TOML
(``tomllib``); unknown keys are errors.

Every config file under ``configs/`` maps onto a frozen dataclass of the core. :func:`build`
checks each key against the dataclass fields, coerces numbers and sequences, and raises
:class:`ConfigError` with one line naming the file, the key and what is accepted.

The core (``mavobs.model``, ``.observers``, ``.controllers``, ``.trajectories``) reads no
file: it takes these dataclasses as arguments. Loading one by name or path happens here:
:func:`load_vehicle`, :func:`load_observer_config`, :func:`load_controller_config`,
:func:`load_mission` (the registries ``make_observer``, ``make_controller`` and
``make_trajectory`` call them for a name).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from importlib.resources import files
from pathlib import Path
from typing import Any, TypeVar

from mavobs.errors import UserError
from mavobs.model.params import VehicleParams
# the core's error type and vector check, re-exported (``mavobs.config.ConfigError`` is the
# name every caller catches)
from mavobs.model.validate import ConfigError, as_array  # noqa: F401

#: The shipped configs (package data: mavobs/configs/<kind>/<name>.toml), found the same way from
#: a source checkout, an editable install or a wheel. The package is installed unzipped, so this
#: is a real folder (numba's kernel cache needs one too).
CONFIG_DIR = Path(str(files("mavobs") / "configs"))

#: the kinds of shipped config, each a folder of CONFIG_DIR
KINDS = ("vehicles", "observers", "controllers", "missions", "experiments", "sweeps")

T = TypeVar("T")


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file is a :class:`ConfigError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file, expected TOML") from None


def available(kind: str) -> list[str]:
    """Names of the config files shipped in ``configs/<kind>/`` (without ``.toml``)."""
    return sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.toml"))


def resolve(kind: str, name_or_path: str | Path) -> Path:
    """A shipped config by name (``ekbf_smc``) or a path to a TOML file.

    Raises :class:`ConfigError` naming the accepted names when neither exists; something that
    looks like a path (a directory separator or a file extension) that does not exist is "no
    such file", a directory "is a directory".
    """
    s = str(name_or_path)
    p = Path(s)
    singular = kind[:-1] if kind.endswith("s") else kind
    if p.is_file():
        return p
    looks_like_path = s.endswith(".toml") or "/" in s or "\\" in s or bool(p.suffix)
    cand = CONFIG_DIR / kind / f"{s}.toml"
    if not looks_like_path and cand.is_file():
        return cand
    if p.is_dir():
        raise ConfigError(f"{singular} file {s}: is a directory, expected a TOML file")
    if looks_like_path:
        raise ConfigError(f"{singular} file {s}: no such file")
    names = ", ".join(available(kind)) or "(none)"
    raise ConfigError(f"unknown {singular} '{s}': choose one of {names}, or give a .toml file")


#: seeds numpy's generators accept (np.random.default_rng, SeedSequence: 0 .. 2**32 - 1 as
#: the CLIs document it)
SEED_MAX = 2**32 - 1


def check_seed(seed: int, flag: str = "--seed") -> int:
    """``seed`` if it is an integer 0 .. 2**32 - 1, else a :class:`UserError` (one line)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise UserError(f"{flag} {seed}: choose an integer 0..{SEED_MAX} (2**32 - 1)")
    return seed


def _coerce(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return v
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is typing.Union or str(origin) == "types.UnionType":
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: bad value {value!r}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {value!r}")
        return build(tp, value, where)
    if tp is typing.Any:
        return value
    return value


def build(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Build the frozen dataclass ``cls`` from ``data``; unknown or missing keys are errors."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key '{unknown[0]}' (accepted: {', '.join(sorted(fields))})"
        )
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _coerce(data[name], hints[name], f"{where}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{where}: missing key '{name}'")
    try:
        obj = cls(**kwargs)
    except (ValueError, TypeError) as exc:
        # the dataclass's own check names the key and the range; prefix the file (or table)
        # unless the message already starts with it
        msg = str(exc)
        if isinstance(exc, ConfigError) and msg.startswith(where):
            raise
        raise ConfigError(f"{where}: {msg}") from None
    return obj


def load(cls: type[T], kind: str, name_or_path: str | Path, section: str | None = None) -> T:
    """Resolve ``name_or_path`` in ``configs/<kind>/``, read it and build ``cls`` from it
    (from the table ``section`` when given)."""
    path = resolve(kind, name_or_path)
    data = read_toml(path)
    if section is not None:
        if section not in data:
            raise ConfigError(f"{path}: no [{section}] table")
        data = data[section]
    return build(cls, data, where=str(path))


def load_vehicle(name_or_path: str | Path) -> VehicleParams:
    """A vehicle by shipped name (``ekbf_smc``) or TOML path; errors name the accepted names."""
    return load(VehicleParams, "vehicles", name_or_path)


def load_mission(name_or_path: str | Path):
    """A :class:`mavobs.trajectories.waypoints.Mission` by shipped name
    (``configs/missions/NAME.toml``) or TOML path."""
    from mavobs.trajectories.waypoints import Mission

    return load(Mission, "missions", name_or_path)


def load_observer_config(name: str, config=None):
    """The frozen config of observer ``name`` (:data:`mavobs.observers.OBSERVERS`): ``config``
    None -> the shipped ``configs/observers/<name>.toml``; an instance of the observer's
    ``config_cls`` as is; a dict -> built and validated; a str/Path -> that shipped name or
    TOML file. Anything else is left to the observer's own one-line check."""
    from mavobs.observers import observer_class

    cls = observer_class(name).config_cls
    if config is None:
        return load(cls, "observers", name)
    if isinstance(config, dict):
        return build(cls, config, where=f"{name} config")
    if isinstance(config, (str, Path)):
        return load(cls, "observers", config)
    return config


def load_controller_config(name: str, gains=None):
    """The frozen config of controller ``name`` (:data:`mavobs.controllers.CONTROLLERS`): from
    ``gains`` (a config instance as is, a TOML path or a name in configs/controllers/), or the
    shipped ``configs/controllers/<name>.toml``; a gains file for another controller (its
    ``controller`` key) is refused."""
    from mavobs.controllers import _check_name

    _, cfg_cls = _check_name(name)
    if gains is None:
        gains = name
    if dataclasses.is_dataclass(gains) and not isinstance(gains, type):
        if not isinstance(gains, cfg_cls):
            raise ConfigError(f"controller '{name}' needs a {cfg_cls.__name__}, got "
                              f"{type(gains).__name__}")
        return gains
    path = resolve("controllers", gains)
    data = read_toml(path)
    other = data.get("controller", name)
    if other != name:
        raise ConfigError(f"{path}: gains file is for controller '{other}', not '{name}'")
    return build(cfg_cls, data, where=str(path))
