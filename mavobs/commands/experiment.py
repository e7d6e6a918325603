"""``mavobs experiment NAME [--plot DIR] [--seed N] [--json] [--quick] [--config F] [--gains F]``: reproduce a paper's
experiment in-process and print its claims table (one row per claim: the paper's claim, our
measured number, whether it holds). Exit 0 when the experiment ran, whatever the claims say;
non-zero only on errors (unknown name: one line, exit 2)."""

from __future__ import annotations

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
                   help="print the claims as a JSON list (experiment, claim, paper, measured, holds)")
    p.add_argument("--quick", action="store_true",
                   help="shortened runs (a smoke test; claims are then indicative only)")
    p.add_argument("--config", metavar="FILE",
                   help="a scenario TOML replacing configs/experiments/NAME.toml (single NAME only)")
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
    all_claims = []
    for n in names:
        mod = get(n)
        out = mod.run(seed=args.seed, quick=args.quick, config=args.config, gains=args.gains)
        all_claims.extend(out.claims)
        figures = mod.plot(out, plot_dir) if plot_dir is not None else []
        if not args.json:
            print(f"== {n}: {EXPERIMENTS[n]}")
            print(format_table(out.claims))
            for t in out.tables:
                print()
                print(t)
            for f in figures:
                print(f"figure: {f}")
            held = sum(c.holds for c in out.claims)
            print(f"{held}/{len(out.claims)} claims hold")
            print()
        elif figures:
            for f in figures:
                print(f"figure: {f}", file=sys.stderr)
    if args.json:
        print(to_json(all_claims))
    return 0
