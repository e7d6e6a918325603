"""``mavobs experiment NAME [--plot DIR] [--seed N] [--json] [--quick] [--config F] [--gains F]
[--seeds N] [--envelope] [--workers N | --scheduler ADDR]``: reproduce a paper's experiment
in-process and print its claims table (one row per claim of the paper, in its words: the
paper's number, ours, whether it holds, the readings it depends on, its envelope and 95 %
interval), then the rows beyond the paper (not counted). Exit 0 when the experiment ran,
whatever the claims say; non-zero only on errors (unknown name: one line, exit 2)."""

from __future__ import annotations

import contextlib
import inspect
import json
import sys
from pathlib import Path

from mavobs.config import check_seed
from mavobs.errors import UserError
from mavobs.experiments import EXPERIMENTS, get
from mavobs.experiments.claims import format_table, to_json

NAMES = (*EXPERIMENTS, "all")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "experiment",
        help="reproduce a paper's experiment and print its claims table",
        description="Reproduce a paper's experiment on the in-process plant and print one row "
        "per claim: the paper's claim, our measured number, whether it holds. "
        "Experiments: " + "; ".join(f"{k}: {v}" for k, v in EXPERIMENTS.items()) + "; all.",
    )
    p.add_argument("name", metavar="NAME", help="one of " + ", ".join(NAMES))
    p.add_argument("--plot", metavar="DIR", help="write PNG figures like the paper's into DIR")
    p.add_argument("--seed", type=int, default=0, help="seed of the measurement noise (default 0; ireaco2013 and smfo2023 are "
                   "noise-free as in their papers)")
    p.add_argument("--json", action="store_true",
                   help="print the claims as a JSON list, one object per row (experiment, key, claim, "
                   "quote, where, paper, measured, holds, reading, envelope, ci95, condition, why, "
                   "beyond)")
    p.add_argument("--markdown", action="store_true",
                   help="print the claims as a Markdown document (every row with its quote, "
                   "readings, envelope and why; as in docs/papers.md)")
    p.add_argument("--quick", action="store_true",
                   help="shortened runs (a smoke test; claims are then indicative only)")
    p.add_argument("--config", metavar="FILE",
                   help="a scenario TOML replacing configs/experiments/NAME.toml (single NAME only)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="seeds of the claims under noise, for their 95 %% interval (default: "
                   "each experiment's ci_seeds, 30; --quick: 3)")
    p.add_argument("--envelope", action="store_true",
                   help="run each declared reading over its range and print where each claim "
                   "holds (many runs: on --workers processes or a --scheduler)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes of the embedded Dask cluster for --envelope and the seeds "
                   "(default: one per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="a running Dask scheduler instead of the embedded cluster")
    p.add_argument("--gains", metavar="FILE",
                   help="controller gains TOML (e.g. written by `mavobs tune smc`) replacing the "
                   "experiment's shipped controller config (single NAME only)")
    p.set_defaults(func=run)


def run(args) -> int:
    name = args.name
    if name not in NAMES:
        raise UserError(f"unknown experiment '{name}': choose one of {', '.join(NAMES)}")
    check_seed(args.seed)
    names = list(EXPERIMENTS) if name == "all" else [name]
    if args.config and len(names) > 1:
        raise UserError("--config applies to a single experiment, not 'all'")
    if args.gains and len(names) > 1:
        raise UserError("--gains applies to a single experiment, not 'all'")
    plot_dir = None
    if args.plot:
        plot_dir = Path(args.plot)
        if plot_dir.exists() and not plot_dir.is_dir():
            raise UserError(f"--plot {args.plot}: is a file; --plot names a directory for the "
                            "figures")
        try:
            plot_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--plot {args.plot}: cannot create directory ({exc.strerror})") from None
    if args.json and args.markdown:
        raise UserError("--json and --markdown: choose one")
    if args.seeds is not None and not 1 <= args.seeds <= MAX_SEEDS:
        raise UserError(f"--seeds {args.seeds}: choose 1..{MAX_SEEDS}")
    parallel = args.envelope or args.workers is not None or args.scheduler is not None
    all_claims = []
    with _engine(args) if parallel else contextlib.nullcontext() as engine:
        for n in names:
            all_claims.extend(_one(n, args, plot_dir, engine))
    if args.json:
        print(to_json(all_claims))
    elif args.markdown:
        from mavobs.experiments.markdown import render

        print(render(json.loads(to_json(all_claims)), EXPERIMENTS), end="")
    return 0


MAX_SEEDS = 1000


@contextlib.contextmanager
def _engine(args):
    from mavobs.sweep.engine import Engine

    with Engine(workers=args.workers, scheduler=args.scheduler) as engine:
        if args.scheduler:
            engine.check_workers()
            engine.wait_for_workers(1)
        yield engine


def _call(fn, **kw):
    """``fn(**kw)`` with only the keywords ``fn`` takes."""
    params = inspect.signature(fn).parameters
    return fn(**{k: v for k, v in kw.items() if k in params})


def _one(n: str, args, plot_dir, engine) -> list:
    mod = get(n)
    kw = dict(seed=args.seed, quick=args.quick, config=args.config, gains=args.gains,
              seeds=args.seeds, engine=engine)
    out = _call(mod.run, **kw)
    notes = []
    if args.envelope:
        from mavobs.experiments import envelope

        readings = mod.readings(args.config) if hasattr(mod, "readings") else {}
        if readings:
            env, notes = envelope.compute(n, readings, engine, quick=args.quick,
                                          config=args.config, gains=args.gains, seeds=args.seeds)
            out.with_envelopes(env)
        else:
            notes = [f"{n}: no readings declared"]
    figures = mod.plot(out, plot_dir) if plot_dir is not None else []
    if args.json or args.markdown:
        for line in [*notes, *(f"figure: {f}" for f in figures)]:
            print(line, file=sys.stderr)
        return out.claims
    print(f"== {n}: {EXPERIMENTS[n]}")
    print(format_table(out.paper_claims()))
    if out.extra_rows():
        print()
        print(f"-- {n}: beyond the paper (extensions and diagnostics, not counted)")
        print(format_table(out.extra_rows()))
    for t in out.tables:
        print()
        print(t)
    for line in notes:
        print(f"note: {line}")
    for f in figures:
        print(f"figure: {f}")
    print(out.summary())
    print()
    return out.claims
