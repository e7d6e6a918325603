"""``mavobs bench sweep``: throughput of ``mavobs sweep`` on its Dask engine with 1 and 2 local
worker processes, and the engine's own cost per case, measured side by side in one run.

Figures:

- ``case_10s_s``: wall seconds of one 10 s simulated case (``--reference-s``) run in this
  process, kernels warm: what a case of a real sweep costs;
- ``cases_per_s`` for 1 and 2 workers (both clusters started and warmed first, then their runs
  interleaved ``--repeat`` times, the best of each kept, so both meet the same load):
  ``--cases`` simulate cases of ``--case-s`` simulated
  seconds each (hgo / smo + backstepping, distinct seeds) through :func:`mavobs.sweep.runner.sweep`
  (submission, the worker, the row back, the CSV row written and flushed), timed from the first
  submission to the last row (each worker's kernels compiled or loaded before its first case);
  the goal is 2 workers >= GOAL_SPEEDUP x 1 worker;
- ``overhead_per_case_s``: ``--noop`` no-op cases (a row of the same shape, nothing run)
  through the same path on 1 worker, wall / count: the engine's cost per case, as a share of
  ``case_10s_s`` (goal < GOAL_OVERHEAD_PCT %); and ``latency_s``, one case submitted and its
  result awaited, one after the other (the round trip of a lone case).

- ``plain_processes_cases_per_s``: the same cases in 1 and 2 plain processes
  (multiprocessing, no engine, no file), interleaved with the engine's runs: the parallelism the
  machine gives at that moment, against which the engine's speed-up is read.

Everything runs on this machine, whose load (``/proc/loadavg`` before and after) is printed
with the figures: on a machine shared with other work 2 workers cannot reach 2 cores' worth.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

GOAL_SPEEDUP = 1.7
GOAL_OVERHEAD_PCT = 5.0


def add_arguments(p) -> None:
    p.add_argument("--cases", type=int, default=12, help="simulate cases per worker count (12)")
    p.add_argument("--case-s", type=float, default=2.0,
                   help="simulated seconds of each of those cases (2)")
    p.add_argument("--noop", type=int, default=200, help="no-op cases for the overhead (200)")
    p.add_argument("--reference-s", type=float, default=10.0,
                   help="simulated seconds of the case the overhead is compared with (10)")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2], metavar="N",
                   help="worker counts to measure (default 1 2)")
    p.add_argument("--repeat", type=int, default=2,
                   help="runs of each worker count, interleaved; the best is kept (2)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def _loadavg() -> str | None:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return None


def _spec(tmp: str, name: str, seeds, duration_s: float, observers) -> str:
    """A sweep file: ``seeds`` a count or a list (distinct cases for each repeat)."""
    p = os.path.join(tmp, f"{name}.toml")
    obs = ", ".join(f'"{o}"' for o in observers)
    Path(p).write_text(f"[sweep]\nkind = \"simulate\"\nduration_s = {duration_s!r}\n"
                       f"seeds = {seeds}\n[grid]\nobserver = [{obs}]\n")
    return p


def _run_fields(fields: dict) -> float:
    """One simulate case from its fields, in a plain process (the baseline)."""
    from mavobs import config
    from mavobs.sweep import simcase
    return simcase.run(config.build(simcase.SimCase, dict(fields), where="bench"))["wall_s"]


def run(args) -> int:
    from mavobs.bench import check_range
    from mavobs.sweep import results, runner, simcase, spec as specmod
    from mavobs.sweep.engine import Engine
    from mavobs import config

    check_range("--cases", args.cases, 2, 10_000)
    check_range("--case-s", args.case_s, 0.1, 600.0, "s")
    check_range("--noop", args.noop, 1, 100_000)
    check_range("--reference-s", args.reference_s, 0.1, 600.0, "s")
    check_range("--repeat", args.repeat, 1, 100)
    for w in args.workers:
        check_range("--workers", w, 1, 64)
    load0 = _loadavg()
    doc: dict = {"goal_speedup": GOAL_SPEEDUP, "goal_overhead_pct": GOAL_OVERHEAD_PCT,
                 "cases": args.cases, "case_s": args.case_s, "noop": args.noop, "workers": {}}
    observers = ("hgo", "smo")
    with tempfile.TemporaryDirectory(prefix="mavobs-bench-sweep-") as tmp:
        seeds = max(1, args.cases // len(observers))
        # each repeat its own cases (other seeds): nothing a scheduler may still hold
        sps = [specmod.load(_spec(tmp, f"cases{r}", list(range(r * seeds, (r + 1) * seeds)),
                                  args.case_s, observers)) for r in range(args.repeat)]
        sp = sps[0]
        noop = specmod.load(_spec(tmp, "noop", args.noop, 0.1, observers[:1]))
        # the reference case, in this process, kernels warm
        simcase.warm([{"observer": o} for o in observers])
        ref = config.build(simcase.SimCase, {"observer": observers[0],
                                             "duration_s": args.reference_s}, where="bench")
        t = time.perf_counter()
        simcase.run(ref)
        doc["case_10s_s"] = case_ref = time.perf_counter() - t
        engines, pools = {}, {}
        plain = {w: 0.0 for w in args.workers}
        ctx = multiprocessing.get_context("spawn")
        try:
            for w in args.workers:              # all started and warmed before any is timed
                eng = engines[w] = Engine(workers=w).start()
                eng.warm_up(simcase.warm, [{"observer": o} for o in observers])
                pools[w] = ctx.Pool(w, initializer=simcase.warm,
                                    initargs=([{"observer": o} for o in observers],))
                pools[w].map(_run_fields, [sp.cases[0].params] * w)   # every process up
            best: dict = {w: None for w in args.workers}
            for r in range(args.repeat):        # interleaved: each count meets the same load
                for w, eng in engines.items():
                    path = os.path.join(tmp, f"cases_{w}_{r}.csv")
                    s = runner.sweep(sps[r], path, eng, progress=False, warm_up=False)
                    rows = results.read_rows(path)
                    fig = {"cases_per_s": s.run / s.run_s, "run_s": s.run_s,
                           "case_wall_mean_s": sum(x["wall_s"] for x in rows) / len(rows)}
                    if best[w] is None or fig["cases_per_s"] > best[w]["cases_per_s"]:
                        best[w] = fig
                    # the machine's own parallelism at that moment: the same cases in w
                    # plain processes (multiprocessing), no engine, no file
                    pool = pools[w]
                    t = time.perf_counter()
                    pool.map(_run_fields, [c.params for c in sps[r].cases], chunksize=1)
                    rate = len(sps[r].cases) / (time.perf_counter() - t)
                    if rate > plain[w]:
                        plain[w] = rate
            if 1 in engines:
                eng = engines[1]
                n = runner.sweep(noop, os.path.join(tmp, "noop.csv"), eng, progress=False,
                                 fn=runner.run_noop, warm_up=False)
                best[1]["overhead_per_case_s"] = n.run_s / n.run
                lat = []
                for c in noop.cases[:20]:
                    t = time.perf_counter()
                    eng.submit(runner.run_noop, c, key=f"lat-{c.case_id}").result()
                    lat.append(time.perf_counter() - t)
                best[1]["latency_s"] = sorted(lat)[len(lat) // 2]
        finally:
            for eng in engines.values():
                eng.close()
            for pool in pools.values():
                pool.terminate()
                pool.join()
        for w, fig in best.items():
            fig["plain_processes_cases_per_s"] = plain[w]
        doc["workers"] = {str(w): fig for w, fig in best.items()}
    doc["loadavg"] = [load0, _loadavg()]
    one = doc["workers"].get("1")
    two = doc["workers"].get("2")
    if one and two:
        doc["speedup_2_over_1"] = two["cases_per_s"] / one["cases_per_s"]
        doc["plain_speedup_2_over_1"] = (two["plain_processes_cases_per_s"]
                                         / one["plain_processes_cases_per_s"])
        doc["speedup_met"] = doc["speedup_2_over_1"] >= GOAL_SPEEDUP
    if one:
        doc["overhead_pct_of_case"] = 100.0 * one["overhead_per_case_s"] / case_ref
        doc["overhead_met"] = doc["overhead_pct_of_case"] < GOAL_OVERHEAD_PCT
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(f"load (/proc/loadavg 1, 5, 15 min) before {load0 or 'n/a'}, after "
          f"{doc['loadavg'][1] or 'n/a'}; {os.cpu_count()} cores")
    print(f"one {args.reference_s:g} s simulated case in this process: {case_ref:.2f} s wall")
    print(f"{'workers':>8}  {'cases/s':>8}  {'run s':>7}  {'case wall s':>11}  "
          f"{'plain procs cases/s':>19}  ({len(sp.cases)} cases of {args.case_s:g} s)")
    for w, fig in doc["workers"].items():
        print(f"{w:>8}  {fig['cases_per_s']:8.3f}  {fig['run_s']:7.1f}  "
              f"{fig['case_wall_mean_s']:11.2f}  {fig['plain_processes_cases_per_s']:19.3f}")
    if "speedup_2_over_1" in doc:
        print(f"2 workers / 1 worker: {doc['speedup_2_over_1']:.2f}x (goal >= {GOAL_SPEEDUP}x: "
              f"{'met' if doc['speedup_met'] else 'NOT met'}); the same cases in 2 / 1 plain "
              f"processes, no engine, at the same time: {doc['plain_speedup_2_over_1']:.2f}x "
              f"(what this machine gives now)")
    if one:
        print(f"engine overhead per case (1 worker, {args.noop} no-op cases): "
              f"{1e3 * one['overhead_per_case_s']:.1f} ms = {doc['overhead_pct_of_case']:.2f} % "
              f"of the {args.reference_s:g} s case (goal < {GOAL_OVERHEAD_PCT:g} %: "
              f"{'met' if doc['overhead_met'] else 'NOT met'}); a lone case's round trip "
              f"{1e3 * one['latency_s']:.1f} ms")
    return 0
