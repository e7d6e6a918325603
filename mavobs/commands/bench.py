"""``mavobs bench GROUP``: benchmark groups, each a module mavobs/bench/<group>.py with
``add_arguments(parser)`` and ``run(args) -> int``. Benchmarks print figures and ratios measured
side by side in one run; they are never timed unit tests."""

from __future__ import annotations

import importlib

GROUPS = {
    "sim": "lock-step emulator speed (simulated s per wall s)",
    "observers": "per-step cost of every observer and controller (us), filterpy EKF baseline",
    "link": "telemetry-to-setpoint latency over UDP loopback and companion CPU",
    "replay": "tlog replay throughput vs pymavlink's mavlogdump",
    "soak": "long lock-step flight with faults: memory, queues and logs over simulated hours",
    "sweep": "mavobs sweep on its Dask engine: cases/s with 1 and 2 workers, overhead per case",
}


def add_parser(sub) -> None:
    from mavobs.commands.run import NamesHelp

    p = sub.add_parser("bench", help="run a benchmark group and print its figures",
                       description="Benchmarks: figures and ratios measured side by side in one run.")
    gsub = p.add_subparsers(dest="group", metavar="GROUP")
    for name, text in GROUPS.items():
        try:
            mod = importlib.import_module(f"mavobs.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mavobs.bench.{name}":
                raise
            continue
        gp = gsub.add_parser(name, help=text, description=text, formatter_class=NamesHelp)
        mod.add_arguments(gp)
        gp.set_defaults(func=mod.run)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
