"""Readings: the numbers a paper's claim depends on that the paper does not print, declared
with their justification in the experiment's scenario file, before looking at the claims.

In ``configs/experiments/<paper>.toml`` each reading is a table ``[readings.NAME]``::

    [readings.hgo_eps]
    value = 0.04                    # the value the experiment uses
    range = [0.005, 0.1]            # its plausible range, swept by --envelope
    points = 9                      # grid points over the range (or: grid = [...])
    scale = "log"                   # "lin" (default) or "log" spacing
    unit = ""                       # printed after the value
    justification = "closed form: the z bias a1 eps d / a2 ... (paper 1, eq. (12))"

``NAME`` is a field of the experiment's scenario dataclass: the reading's ``value`` replaces
that field (so a reading is stated once), and ``--envelope`` runs the experiment again with the
field set to each grid value. A reading that is an integer field (a count) gets integer grid
values."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from mavobs import config

MAX_POINTS = 41


@dataclass(frozen=True)
class Reading:
    """One declared reading. ``grid``: the values ``--envelope`` runs (the range's ends and
    ``value`` among them)."""

    name: str
    value: float
    lo: float
    hi: float
    justification: str
    points: int = 7
    scale: str = "lin"
    unit: str = ""
    values: tuple[float, ...] = ()
    integer: bool = False

    def grid(self) -> list[float]:
        if self.values:
            pts = sorted(set(self.values) | {self.value})
        else:
            n = max(2, self.points)
            if self.scale == "log":
                a, b = math.log(self.lo), math.log(self.hi)
                pts = [math.exp(a + (b - a) * i / (n - 1)) for i in range(n)]
            else:
                pts = [self.lo + (self.hi - self.lo) * i / (n - 1) for i in range(n)]
            pts = sorted(set(float(f"{p:.6g}") for p in pts) | {self.value})
        if self.integer:
            pts = sorted(set(int(round(p)) for p in pts))
        return pts

    def text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        return f"{self.name} = {self.value:g}{u}"


def _reading(name: str, t: dict, where: str, field_type) -> Reading:
    if not isinstance(t, dict):
        raise config.ConfigError(f"{where}: expected a table")
    allowed = {"value", "range", "points", "grid", "scale", "unit", "justification"}
    unknown = sorted(set(t) - allowed)
    if unknown:
        raise config.ConfigError(f"{where}: unknown key '{unknown[0]}' (accepted: "
                                 f"{', '.join(sorted(allowed))})")
    for key in ("value", "range", "justification"):
        if key not in t:
            raise config.ConfigError(f"{where}: missing key '{key}'")
    value, rng, just = t["value"], t["range"], t["justification"]

    def num(v, what):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise config.ConfigError(f"{where}.{what}: must be a finite number, got {v!r}")
        return float(v)

    value = num(value, "value")
    if not isinstance(rng, list) or len(rng) != 2:
        raise config.ConfigError(f"{where}.range: must be [lo, hi], got {rng!r}")
    lo, hi = num(rng[0], "range"), num(rng[1], "range")
    if not lo <= value <= hi or lo >= hi:
        raise config.ConfigError(f"{where}: needs lo < hi and value in [lo, hi], got value "
                                 f"{value:g}, range [{lo:g}, {hi:g}]")
    if not isinstance(just, str) or len(just.strip()) < 20:
        raise config.ConfigError(f"{where}.justification: say why this value (the paper's "
                                 "text that constrains it, or the closed form it comes from)")
    points = t.get("points", 7)
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= MAX_POINTS:
        raise config.ConfigError(f"{where}.points: must be an integer in 2..{MAX_POINTS}")
    scale = t.get("scale", "lin")
    if scale not in ("lin", "log") or (scale == "log" and lo <= 0):
        raise config.ConfigError(f"{where}.scale: 'lin', or 'log' with a range above 0")
    grid = tuple(num(v, "grid") for v in t.get("grid", ()))
    if any(not lo <= v <= hi for v in grid) or len(grid) > MAX_POINTS:
        raise config.ConfigError(f"{where}.grid: at most {MAX_POINTS} values within the range")
    unit = t.get("unit", "")
    integer = field_type in (int, "int")
    return Reading(name, int(value) if integer else value, lo, hi, just.strip(), points,
                   scale, str(unit), grid, integer)


def load(cls, name: str, path: str | Path | None = None):
    """(scenario, {name: Reading}) from configs/experiments/<name>.toml or ``path``: the
    ``[readings.*]`` tables are read, and each reading's value set on the scenario field of
    the same name."""
    p = config.resolve("experiments", path if path is not None else name)
    data = dict(config.read_toml(p))
    raw = data.pop("readings", {}) or {}
    if not isinstance(raw, dict):
        raise config.ConfigError(f"{p}: readings must be tables [readings.NAME]")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    readings = {}
    for rname, t in raw.items():
        where = f"{p}: readings.{rname}"
        if rname not in fields:
            raise config.ConfigError(f"{where}: not a scenario key of {name} (readings name "
                                     f"one of: {', '.join(sorted(fields))})")
        if rname in data:
            raise config.ConfigError(f"{where}: {rname} is also given as a plain key; state "
                                     "it once, as the reading's value")
        readings[rname] = _reading(rname, t, where, fields[rname].type)
        data[rname] = readings[rname].value
    return config.build(cls, data, where=str(p)), readings


def apply(sc, readings: dict[str, Reading], overrides: dict | None):
    """The scenario with ``overrides`` ({reading name: value}) set; a name that is not a
    declared reading is a ConfigError."""
    if not overrides:
        return sc
    unknown = sorted(set(overrides) - set(readings))
    if unknown:
        raise config.ConfigError(f"unknown reading '{unknown[0]}' (declared: "
                                 f"{', '.join(sorted(readings)) or 'none'})")
    try:
        return dataclasses.replace(sc, **overrides)
    except (ValueError, TypeError) as exc:
        raise config.ConfigError(f"readings {overrides}: {exc}") from None


def values(readings: dict[str, Reading], sc, names=None) -> dict:
    """{name: the scenario's value} of the readings ``names`` (all when None): a row's
    ``reading`` field."""
    names = list(readings) if names is None else list(names)
    return {n: getattr(sc, n) for n in names}
