"""Envelopes and seed intervals of the experiments' claims, run on the sweep engine
(:mod:`mavobs.sweep.engine`: an embedded Dask cluster or a running scheduler) or in-process.

The envelope of a reading: the experiment is run again with the reading set to each point of
its grid (the others at their declared values, from seed 0 over the same seeds as the rows'
95 % intervals), and for every row the grid points where it holds and fails are joined into
ranges ("holds for alpha in [1.001, 1.05]; fails for
alpha in [0.8, 1]"). Rows are matched across runs by their ``key``.

Seed intervals: :func:`pmap` maps a picklable function over seeds (or any items) on the
engine, and :func:`ci95` gives the 95 % interval of the mean (Student's t), the one the sweep
report uses."""

from __future__ import annotations

from mavobs.experiments.readings import Reading

#: a claim that holds on at most this fraction of a reading's grid holds "only in a narrow
#: envelope"
NARROW_FRACTION = 0.25


def pmap(fn, items, engine=None) -> list:
    """[fn(item) for item in items], on ``engine``'s workers when given (in order)."""
    items = list(items)
    if engine is None or len(items) < 2:
        return [fn(it) for it in items]
    futures = engine.map(fn, items)
    return engine.client.gather(futures)


def ci95(values) -> list[float] | None:
    """[lo, hi] of the 95 % interval of the mean of the finite ``values`` (None below 2)."""
    from mavobs.sweep.report import interval

    iv = interval(values)
    if iv["n"] < 2:
        return None
    return [iv["lo"], iv["hi"]]


def _run_point(task: tuple) -> dict:
    """One grid point: ``task`` = (experiment, {reading: value}, run kwargs); returns
    {key: holds} of every row, or {"__error__": message}."""
    from mavobs.experiments import get

    name, overrides, kwargs = task
    try:
        out = get(name).run(overrides=overrides, **kwargs)
    except Exception as exc:  # a grid point the experiment refuses (e.g. out of a range)
        return {"__error__": f"{type(exc).__name__}: {exc}"}
    return {c.key: bool(c.holds) for c in out.claims}


def _ranges(grid: list, flags: list[bool | None], want: bool) -> list[list]:
    """Contiguous runs of grid points whose flag is ``want``, as [first, last] pairs."""
    out, start, prev = [], None, None
    for v, f in zip(grid, flags):
        if f is want:
            if start is None:
                start = v
            prev = v
        elif start is not None:
            out.append([start, prev])
            start = None
    if start is not None:
        out.append([start, prev])
    return out


def _span(name: str, pairs: list[list], unit: str) -> str:
    u = f" {unit}" if unit else ""
    parts = [f"{a:g}{u}" if a == b else f"[{a:g}, {b:g}]{u}" for a, b in pairs]
    return f"{name} in " + " and ".join(parts)


def describe(r: Reading, grid: list, flags: list[bool | None]) -> tuple[str, dict]:
    """(text, ranges) of one row over one reading's grid."""
    held = _ranges(grid, flags, True)
    failed = _ranges(grid, flags, False)
    ranges = {"grid": list(grid), "holds": held, "fails": failed,
              "missing": [v for v, f in zip(grid, flags) if f is None]}
    n_ok = sum(f is True for f in flags)
    if not failed and not held:
        text = f"did not run over {_span(r.name, [[grid[0], grid[-1]]], r.unit)}"
    elif not failed:
        text = f"holds over the whole {_span(r.name, [[grid[0], grid[-1]]], r.unit)}"
    elif not held:
        text = f"fails over the whole {_span(r.name, [[grid[0], grid[-1]]], r.unit)}"
    else:
        text = f"holds for {_span(r.name, held, r.unit)}; fails for {_span(r.name, failed, r.unit)}"
        if n_ok <= NARROW_FRACTION * len(grid):
            text += " (a narrow envelope)"
    if ranges["missing"]:
        text += f" ({len(ranges['missing'])} grid points did not run)"
    return text, ranges


def compute(name: str, readings: dict[str, Reading], engine=None, quick: bool = False,
            config=None, gains=None, seeds: int | None = None) -> tuple[dict[str, dict], list[str]]:
    """({key: envelope}, notes) of experiment ``name`` over each of its ``readings``.

    One run per grid point and reading (the other readings at their values, seed 0, and
    ``seeds`` seeds for the rows under noise: None is the experiment's own ``ci_seeds``, as
    in the run the envelope describes, so a row's envelope at its reading is its verdict); a
    point that fails to run is reported in ``notes`` and left out of the ranges."""
    tasks, index = [], []
    base = {"seed": 0, "quick": quick, "config": config, "gains": gains, "seeds": seeds}
    for r in readings.values():
        for v in r.grid():
            tasks.append((name, {r.name: v}, base))
            index.append((r.name, v))
    results = pmap(_run_point, tasks, engine)
    notes = []
    per_reading: dict[str, dict] = {}
    for (rname, v), res in zip(index, results):
        if "__error__" in res:
            notes.append(f"{name}: {rname} = {v:g} did not run ({res['__error__']})")
            res = {}
        per_reading.setdefault(rname, {})[v] = res
    keys = []
    for points in per_reading.values():
        for res in points.values():
            keys.extend(k for k in res if k not in keys)
    envelopes: dict[str, dict] = {}
    for key in keys:
        texts, ranges = [], {}
        for rname, points in per_reading.items():
            grid = sorted(points)
            flags = [points[v].get(key) for v in grid]
            text, rng = describe(readings[rname], grid, flags)
            texts.append(text)
            ranges[rname] = rng
        envelopes[key] = {"text": "; ".join(texts), "ranges": ranges}
    return envelopes, notes
