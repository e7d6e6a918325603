"""``mavobs sweep``: a grid / Monte Carlo campaign of closed-loop cases on a Dask engine, one
row per case in RESULTS (CSV or Parquet); ``--report`` summarises a RESULTS file (see
:mod:`mavobs.sweep`, docs/sweep.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from mavobs.errors import UserError

DESCRIPTION = """\
Run every case of a sweep file (a grid and/or random draws of scenario fields, times noise
seeds), each a closed-loop flight, on a Dask distributed engine: an embedded cluster of
--workers processes on this machine (default: one per core), or a running one (--scheduler).
Rows are written to RESULTS as the cases finish; --resume skips the cases it already holds.

examples:
  mavobs configs show sweeps/observers_vs_controllers
  mavobs sweep sweeps/observers_vs_controllers --out results.csv
  mavobs sweep my_sweep.toml --out results.parquet --scheduler tcp://10.0.0.5:8786
  mavobs sweep my_sweep.toml --out results.csv --resume       # after Ctrl-C or a lost node
  mavobs sweep --report results.csv --figures figs/
"""


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="grid / Monte Carlo campaign of cases on Dask; --report",
                       description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", nargs="?", metavar="SPEC.toml",
                   help="sweep file: a path, or a shipped name (configs/sweeps/)")
    p.add_argument("--out", metavar="RESULTS", help="RESULTS.csv or RESULTS.parquet to write")
    p.add_argument("--resume", action="store_true",
                   help="RESULTS exists: run only the cases it does not hold")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="embedded cluster of N worker processes on this machine (default: one "
                   "per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="run on this Dask scheduler's workers instead (dask scheduler / dask "
                   "worker, dask-jobqueue...)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout at the end (the counts, wall time, "
                   "rate; with --report the table); everything else goes to stderr")
    p.add_argument("--report", metavar="RESULTS",
                   help="summarise RESULTS: mean and 95 %% interval per metric and grid point, "
                   "and figures")
    p.add_argument("--by", metavar="AXIS,AXIS",
                   help="with --report: group by these axes (default: the grid axes; random "
                   "draws and seeds are pooled)")
    p.add_argument("--figures", metavar="DIR",
                   help="with --report: where the figures go (default RESULTS_figures/)")
    p.set_defaults(func=run)


def _resolve_spec(name: str) -> Path:
    """A sweep file's path, or a shipped one by name (``observers_vs_controllers``, or as
    ``mavobs configs`` names it, ``sweeps/observers_vs_controllers``)."""
    from mavobs import config
    shipped = name.removeprefix("sweeps/").removesuffix(".toml")
    if not Path(name).exists() and name.startswith("sweeps/") and "/" not in shipped:
        return config.resolve("sweeps", shipped)
    return config.resolve("sweeps", name)


def run(args: argparse.Namespace) -> int:
    out = sys.stderr if args.json else sys.stdout
    if args.report:
        if args.spec or args.out or args.resume:
            raise UserError("--report RESULTS takes no sweep file, --out or --resume")
        return _report(args, out)
    if args.figures or args.by:
        raise UserError("--figures and --by go with --report")
    if not args.spec:
        raise UserError("give a sweep file (mavobs sweep SPEC.toml --out RESULTS), or --report "
                        "RESULTS")
    if not args.out:
        raise UserError("--out RESULTS.csv|RESULTS.parquet: where the rows go")
    from mavobs.sweep import results, runner, spec as specmod
    from mavobs.sweep.engine import Engine

    path = _resolve_spec(args.spec)
    results.check_path(args.out)
    if not args.resume and (Path(args.out).exists() or results.journal_of(Path(args.out)).exists()):
        raise UserError(f"{args.out}: exists; --resume completes it, or choose another --out "
                        "(nothing was overwritten)")
    engine = Engine(workers=args.workers, scheduler=args.scheduler)   # checks the options
    sp = specmod.load(path)
    runner.check_cases(sp)
    where = args.scheduler or f"{engine.workers} local worker process(es)"
    print(f"mavobs sweep: {sp.name}: {len(sp.cases)} {sp.kind} cases "
          f"({' x '.join(a for a in sp.axes if a != 'draw') or 'one point'}) on {where} -> {args.out}", file=out, flush=True)
    s = runner.sweep(sp, args.out, engine, resume=args.resume,
                     progress=False if args.no_progress else None)
    rate = f", {s.run / s.run_s:.2f} cases/s" if s.run and s.run_s > 0 else ""
    print(f"mavobs sweep: {s.run} run ({s.ok} ok, {s.fault} with faults, {s.error} errors), "
          f"{s.skipped} already in {args.out}, {s.wall_s:.1f} s{rate}", file=out, flush=True)
    if s.lost:
        print(f"mavobs sweep: {len(s.lost)} case(s) lost with their workers (no row): "
              f"--resume runs them", file=out, flush=True)
    if s.interrupted:
        left = s.total - s.skipped - s.run
        print(f"mavobs sweep: interrupted: {left} case(s) not run; {args.out} is complete up to "
              f"here: `mavobs sweep {args.spec} --out {args.out} --resume` runs the rest",
              file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(s.doc(), allow_nan=False, default=str), flush=True)
    return s.exit_code


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    return v


def _report(args, out) -> int:
    from mavobs.sweep import report

    by = [a.strip() for a in args.by.split(",") if a.strip()] if args.by else None
    rows, summary = report.report(args.report, by)
    print(report.table(summary), file=out, flush=True)
    fig_dir = args.figures or str(Path(args.report).with_suffix("")) + "_figures"
    paths = report.figures(rows, summary, fig_dir)
    for p in paths:
        print(f"wrote {p}", file=out, flush=True)
    if args.json:
        doc = {"command": "sweep --report", "exit_code": 0, "results": args.report,
               "figures": paths, **_jsonable(summary)}
        print(json.dumps(doc, allow_nan=False), flush=True)
    return 0
