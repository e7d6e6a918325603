"""The sweep file and its cases. A sweep file (TOML, every key checked: unknown ones are errors)::

    [sweep]
    kind = "simulate"        # or "flight": sim-vehicle + `mavobs run` processes, lock-step
    duration_s = 10          # each case's duration (a [base]/[grid] duration_s wins)
    seeds = 3                # noise seeds per point: 3 -> seeds 0, 1, 2; or a list [0, 7, 11]
    [base]                   # fields every case shares (SimCase / FlightCase fields)
    vehicle = "ekbf_smc"
    [grid]                   # the product of these lists
    observer = ["hgo", "smo"]
    controller = ["backstepping", "smc"]
    observer_gains.eps = [0.01, 0.02]    # a gain of the observer's config, axis "observer_gains.eps"
    [random]                 # and/or: `samples` draws, each a point (with every grid point)
    samples = 8
    seed = 1                 # the draws' own seed
    gust_n = {uniform = [0, 6]}          # uniform, loguniform [lo, hi]; normal [mean, sd]; choice [..]

Cases are grid point x random draw x seed, in that order (the draws made once, from the
``[random]`` seed, in the order of the file: the same file gives the same cases). With draws,
each row names its draw (column ``draw``, its index) before the drawn values. Each case's
``case_id`` is the first 16 hex digits of the SHA-256 of its kind and all its fields (defaults
filled in, seed included) as canonical JSON: the same case has the same id wherever and
whenever it runs, and a change of any field is a new case.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mavobs import config
from mavobs.config import ConfigError

KINDS = ("simulate", "flight")
#: the distributions of a [random] axis: name -> number of parameters
DISTRIBUTIONS = {"uniform": 2, "loguniform": 2, "normal": 2, "choice": None}
#: bounds on the size of a sweep (a typo of 1e9 seeds must not fill the disk)
MAX_CASES = 1_000_000
MAX_SEEDS = 100_000
#: the fields a sweep file may name, per table
SWEEP_KEYS = ("kind", "duration_s", "seeds", "name")
#: fields a case has that are not swept: set by the sweep itself
_RESERVED = ("seed",)
#: the column of a draw's index (0 .. samples - 1) when the sweep has [random] axes
DRAW = "draw"


def case_class(kind: str):
    if kind == "simulate":
        from mavobs.sweep.simcase import SimCase
        return SimCase
    from mavobs.sweep.flightcase import FlightCase
    return FlightCase


@dataclass(frozen=True)
class Case:
    """One case: its id, the values of the axes (column name -> value), its seed, its kind,
    and every field of its SimCase / FlightCase (``params``, JSON-able)."""

    case_id: str
    kind: str
    axes: dict
    seed: int
    params: dict


@dataclass(frozen=True)
class Spec:
    path: str
    kind: str
    name: str
    axes: tuple[str, ...]          # the columns between case_id and seed: the grid axes,
                                   # then (with draws) "draw" and the drawn axes
    grid_axes: tuple[str, ...]
    cases: tuple[Case, ...]


def _jsonable(v):
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def case_id(kind: str, params: dict) -> str:
    """The stable id of a case: SHA-256 of canonical JSON of its kind and full fields."""
    doc = json.dumps({"kind": kind, **_jsonable(params)}, sort_keys=True,
                     separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


def _flatten(table: dict, where: str, fields: dict) -> dict[str, Any]:
    """{axis name: value} from a [grid]/[random]/[base] table: a gains table (a dict-typed
    field) becomes one axis per gain ("observer_gains.eps")."""
    out = {}
    for k, v in table.items():
        if k not in fields or k in _RESERVED:
            accepted = ", ".join(sorted(f for f in fields if f not in _RESERVED))
            why = (" (the sweep gives each case its seed: [sweep] seeds)" if k in _RESERVED
                   else "")
            raise ConfigError(f"{where}: unknown key '{k}'{why} (accepted: {accepted})")
        if fields[k] is dict:
            if not isinstance(v, dict):
                raise ConfigError(f"{where}.{k}: expected a table of config fields, e.g. "
                                  f"{k}.NAME = ...")
            for g, gv in v.items():
                out[f"{k}.{g}"] = gv
        else:
            out[k] = v
    return out


def _field_types(cls) -> dict:
    import typing
    hints = typing.get_type_hints(cls)
    return {f.name: (dict if hints[f.name] is dict else hints[f.name])
            for f in dataclasses.fields(cls)}


def _unflatten(flat: dict) -> dict:
    out: dict = {}
    for k, v in flat.items():
        head, dot, tail = k.partition(".")
        if dot:
            out.setdefault(head, {})[tail] = v
        else:
            out[k] = v
    return out


def _draw(rng: np.random.Generator, dist: dict, where: str):
    if not isinstance(dist, dict) or len(dist) != 1:
        raise ConfigError(f"{where}: expected one distribution, e.g. {{uniform = [0, 6]}} "
                          f"(choose from {', '.join(DISTRIBUTIONS)})")
    (name, args), = dist.items()
    if name not in DISTRIBUTIONS:
        raise ConfigError(f"{where}: unknown distribution '{name}' (choose from "
                          f"{', '.join(DISTRIBUTIONS)})")
    if not isinstance(args, list) or not args:
        raise ConfigError(f"{where}.{name}: expected a list")
    if name == "choice":
        return args[int(rng.integers(len(args)))]
    if len(args) != 2 or not all(isinstance(a, (int, float)) and not isinstance(a, bool)
                                 and math.isfinite(a) for a in args):
        raise ConfigError(f"{where}.{name}: expected two finite numbers, got {args!r}")
    a, b = float(args[0]), float(args[1])
    if name == "uniform":
        if not a <= b:
            raise ConfigError(f"{where}.uniform: need lo <= hi, got {args!r}")
        return float(rng.uniform(a, b))
    if name == "loguniform":
        if not 0 < a <= b:
            raise ConfigError(f"{where}.loguniform: need 0 < lo <= hi, got {args!r}")
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))
    if b < 0:
        raise ConfigError(f"{where}.normal: the standard deviation must be >= 0, got {b:g}")
    return float(rng.normal(a, b))


def _seeds(value, where: str) -> list[int]:
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected a count or a list of seeds, got {value!r}")
    if isinstance(value, int):
        if not 1 <= value <= MAX_SEEDS:
            raise ConfigError(f"{where}: choose 1..{MAX_SEEDS} seeds, got {value}")
        return list(range(value))
    if isinstance(value, list) and value:
        seeds = []
        for i, s in enumerate(value):
            if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= config.SEED_MAX:
                raise ConfigError(f"{where}[{i}]: a seed is an integer 0..{config.SEED_MAX}, "
                                  f"got {s!r}")
            seeds.append(s)
        if len(set(seeds)) != len(seeds):
            raise ConfigError(f"{where}: a seed is listed twice")
        return seeds
    raise ConfigError(f"{where}: expected a count (3) or a list of seeds ([0, 7]), got {value!r}")


def _display(v):
    """An axis value as a row holds it: numbers and strings as they are, lists as JSON."""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(_jsonable(v))
    return v


def load(path: str | Path) -> Spec:
    """Read and check a sweep file, expand its cases (each checked: a bad value of any case
    is one line naming the table and the key)."""
    data = config.read_toml(path)
    where = str(path)
    for table in data:
        if table not in ("sweep", "base", "grid", "random"):
            raise ConfigError(f"{where}: unknown table [{table}] (accepted: sweep, base, grid, "
                              "random)")
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        raise ConfigError(f"{where}: no [sweep] table")
    for k in sw:
        if k not in SWEEP_KEYS:
            raise ConfigError(f"{where} [sweep]: unknown key '{k}' (accepted: "
                              f"{', '.join(SWEEP_KEYS)})")
    kind = sw.get("kind", "simulate")
    if kind not in KINDS:
        raise ConfigError(f"{where} [sweep].kind: choose {' or '.join(KINDS)}, got {kind!r}")
    name = sw.get("name", Path(path).stem)
    if not isinstance(name, str):
        raise ConfigError(f"{where} [sweep].name: expected a string")
    seeds = _seeds(sw.get("seeds", 1), f"{where} [sweep].seeds")
    cls = case_class(kind)
    fields = _field_types(cls)
    base: dict = {}
    if "duration_s" in sw:
        base["duration_s"] = sw["duration_s"]
    base.update(_flatten(_table(data, "base", where), f"{where} [base]", fields))
    grid = _flatten(_table(data, "grid", where), f"{where} [grid]", fields)
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise ConfigError(f"{where} [grid].{k}: expected a non-empty list of values")
    rnd = dict(_table(data, "random", where))
    samples = rnd.pop("samples", None)
    rseed = rnd.pop("seed", 0)
    raxes = _flatten(rnd, f"{where} [random]", fields)
    if raxes and samples is None:
        raise ConfigError(f"{where} [random]: give samples = N (the number of draws)")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or not 1 <= samples <= MAX_CASES):
        raise ConfigError(f"{where} [random].samples: an integer 1..{MAX_CASES}, got {samples!r}")
    if isinstance(rseed, bool) or not isinstance(rseed, int) or not 0 <= rseed <= config.SEED_MAX:
        raise ConfigError(f"{where} [random].seed: an integer 0..{config.SEED_MAX}, got {rseed!r}")
    both = sorted(set(grid) & set(raxes))
    if both:
        raise ConfigError(f"{where}: '{both[0]}' is both a [grid] and a [random] axis")
    n_points = math.prod(len(v) for v in grid.values()) * (samples or 1) * len(seeds)
    if n_points > MAX_CASES:
        raise ConfigError(f"{where}: {n_points} cases, above {MAX_CASES}: fewer values or seeds")
    rng = np.random.default_rng(rseed)
    draws = [{k: _draw(rng, d, f"{where} [random].{k}") for k, d in raxes.items()}
             for _ in range(samples or 1)] if raxes else [{}]
    grid_axes = tuple(grid)
    # with draws, a "draw" column (the draw's index) between the grid axes and the drawn ones:
    # the report pools draws and seeds per grid point
    axes = grid_axes + ((DRAW,) + tuple(raxes) if raxes else ())
    cases = []
    seen: dict[str, Any] = {}
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid_axes, values))
        for i_draw, draw in enumerate(draws):
            for seed in seeds:
                flat = {**base, **point, **draw, DRAW: i_draw}
                params = _unflatten({k: v for k, v in flat.items() if k != DRAW})
                params["seed"] = seed
                obj = config.build(cls, params, where=_where(where, point, draw, seed))
                full = _jsonable(dataclasses.asdict(obj))
                cid = case_id(kind, full)
                if cid in seen:
                    raise ConfigError(f"{where}: two cases are the same case ({cid}: "
                                      f"{_label(point, draw, seed)}): a [grid] list repeats "
                                      "a value")
                seen[cid] = True
                cases.append(Case(cid, kind, {a: _display(flat[a]) for a in axes}, seed, full))
    return Spec(str(path), kind, name, axes, grid_axes, tuple(cases))


def _table(data: dict, name: str, where: str) -> dict:
    t = data.get(name, {})
    if not isinstance(t, dict):
        raise ConfigError(f"{where}: [{name}] must be a table")
    return t


def _label(point: dict, draw: dict, seed: int) -> str:
    parts = [f"{k}={v}" for k, v in {**point, **draw}.items()] + [f"seed={seed}"]
    return ", ".join(parts)


def _where(where: str, point: dict, draw: dict, seed: int) -> str:
    return f"{where} (case {_label(point, draw, seed)})"


def instance(case: Case):
    """The SimCase / FlightCase of ``case`` (on a worker: built from its JSON fields)."""
    return config.build(case_class(case.kind), dict(case.params), where=f"case {case.case_id}")
