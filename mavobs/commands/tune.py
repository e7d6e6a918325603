"""``mavobs tune smc``: GA tuning of paper 2's 12 SMC parameters on its experiment (see
:mod:`mavobs.tune`); writes a gains file that ``make_controller("smc", vehicle, FILE)``, and so
``mavobs experiment`` and the companion's ``--gains``, accept."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mavobs.config import ConfigError, check_seed

TUNABLE = ("smc",)

#: bounds of the search's size and of each simulated run (a 1e9 s --duration ran unbounded):
#: paper 2's run is 6 s at 5 ms; at the bounds one run is at most 1.2 M steps
MAX_GENERATIONS = 10_000
MAX_POPULATION = 10_000
MAX_WORKERS = 256
MAX_DURATION_S = 120.0
DT_RANGE_S = (1e-4, 0.05)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tune", help="GA-tune controller gains (paper 2's SMC) and write a gains file",
        description="Genetic algorithm (PyGAD) over the 12 SMC parameters (alpha, K per channel) "
        "minimising paper 2's J = sum(x'Rx + u'Qu) over simulated runs of its experiment "
        "(rotational states at pi/4 to the target (2, 2, 2)), the whole population simulated "
        "at once in numpy; with --workers N or --scheduler each generation is split over the "
        "workers of the sweeps' Dask engine (the same result as one process).")
    p.add_argument("controller", metavar="CONTROLLER", help="controller to tune: smc")
    p.add_argument("--generations", type=int, default=50, help="GA generations (default 50)")
    p.add_argument("--population", type=int, default=50, help="solutions per generation (50)")
    p.add_argument("--seed", type=int, default=0, help="random seed 0..2**32-1 (default 0)")
    p.add_argument("--workers", type=int, default=1,
                   help="worker processes of an embedded Dask cluster evaluating each generation "
                   "(default 1: everything in this process)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="evaluate each generation on this Dask scheduler's workers (dask "
                   "scheduler / dask worker; see docs/sweep.md)")
    p.add_argument("--out", default="smc_tuned.toml", help="gains file to write (smc_tuned.toml)")
    p.add_argument("--vehicle", default="ekbf_smc", help="vehicle name or TOML (ekbf_smc)")
    p.add_argument("--base", default=None,
                   help="gains the search starts from and whose switching/limits it keeps "
                   "(default configs/controllers/smc.toml, Table 2)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds per run (6)")
    p.add_argument("--dt", type=float, default=None, help="simulation step, s (0.005)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavobs.controllers import load_controller_config
    from mavobs.model.params import load_vehicle
    from mavobs.tune import Scenario, gains_toml, tune_smc

    if args.controller not in TUNABLE:
        raise ConfigError(f"cannot tune controller '{args.controller}': choose one of "
                          f"{', '.join(TUNABLE)}")
    if args.generations < 1 or args.population < 2 or args.workers < 1:
        raise ConfigError("need --generations >= 1, --population >= 2, --workers >= 1")
    if args.generations > MAX_GENERATIONS or args.population > MAX_POPULATION or args.workers > MAX_WORKERS:
        raise ConfigError(f"need --generations <= {MAX_GENERATIONS}, --population <= {MAX_POPULATION}, "
                          f"--workers <= {MAX_WORKERS}")
    check_seed(args.seed)
    # <= 0 and NaN are Scenario's "need 0 < dt_s < duration_s"; here the upper bounds
    if args.duration is not None and args.duration > MAX_DURATION_S:
        raise ConfigError(f"--duration {args.duration:g}: choose 0 < S <= {MAX_DURATION_S:g} simulated seconds "
                          "per run (paper 2's run is 6 s)")
    lo, hi = DT_RANGE_S
    if args.dt is not None and (0 < args.dt < lo or args.dt > hi):
        raise ConfigError(f"--dt {args.dt:g}: choose {lo:g}..{hi:g} s (default 0.005)")
    vehicle = load_vehicle(args.vehicle)
    base = load_controller_config("smc", args.base)
    kw = {}
    if args.duration is not None:
        kw["duration_s"] = args.duration
    if args.dt is not None:
        kw["dt_s"] = args.dt
    try:
        scenario = Scenario(**kw)
    except ValueError as exc:
        raise ConfigError(f"tune: {exc}") from None
    out = Path(args.out)
    if out.is_dir() or not out.parent.exists():
        raise ConfigError(f"--out {out}: not a writable file path")
    if args.scheduler is not None and args.workers != 1:
        raise ConfigError("give --workers N (an embedded cluster) or --scheduler (a running one), "
                          "not both")
    if args.scheduler is not None or args.workers > 1:
        from mavobs.sweep.engine import Engine
        with Engine(workers=None if args.scheduler else args.workers,
                    scheduler=args.scheduler) as engine:
            if args.scheduler is not None:
                engine.wait_for_workers(1)
            res = tune_smc(base, vehicle, scenario, args.generations, args.population, args.seed,
                           args.workers, progress=not args.no_progress, engine=engine)
    else:
        res = tune_smc(base, vehicle, scenario, args.generations, args.population, args.seed,
                       args.workers, progress=not args.no_progress)
    text = gains_toml(base, res, vehicle, scenario, args.generations, args.population, args.seed)
    out.write_text(text)
    # the file must load back as a controller config
    load_controller_config("smc", out)
    print(f"tune smc: {args.generations} generations x {args.population}, seed {args.seed}, "
          f"{res.evaluations} evaluations in {res.wall_s:.1f} s wall, {res.cpu_s:.1f} s CPU"
          + ("" if args.workers == 1 and args.scheduler is None else " (main process)"))
    print(f"J best {res.cost:.6g}  (base gains {res.base_cost:.6g})")
    names = ("roll", "pitch", "yaw", "z", "x", "y")
    print("alpha " + "  ".join(f"{n}={v:.3f}" for n, v in zip(names, res.params[:6])))
    print("K     " + "  ".join(f"{n}={v:.3f}" for n, v in zip(names, res.params[6:])))
    print(f"wrote {out}")
    sys.stdout.flush()
    return 0
