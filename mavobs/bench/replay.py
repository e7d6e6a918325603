"""``mavobs bench replay``: tlog replay throughput (messages/s) with one observer, measured in
the same run as pymavlink's own ``mavlogdump.py`` decoding the same file.

Figures (best of ``--repeat`` runs each, interleaved so both see the same machine load):

- ``replay``: :func:`mavobs.replay.session.replay_file` in-process: every record read and
  decoded by pymavlink (mavlogfile, robust parsing), damage counted, measurements built, the
  observer run, the table scored (no CSV/PNG). Records per second of wall time.
- ``mavlogdump``: ``python -m pymavlink.tools.mavlogdump FILE`` as a subprocess, output to
  /dev/null (it decodes and prints every record). Records per wall second, its start-up
  (interpreter + imports, measured on a one-record copy of the file) included.
- ``mavlogdump_net``: the same with that start-up subtracted: the fair comparison with the
  in-process replay; the goal ratio replay / mavlogdump_net is >= GOAL_X.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mavobs.data import SAMPLE_TLOG

GOAL_X = 1.5
MAX_REPEAT = 1000
#: a real log of 2.7 MB: in a source checkout (tests/data), absent from an installed package
_FIXTURE = Path(__file__).resolve().parents[2] / "tests" / "data" / "real-3dr-arducopter-2015.tlog"
_SIM = SAMPLE_TLOG


def _default_file() -> str:
    return str(_FIXTURE if _FIXTURE.exists() else _SIM)


def add_arguments(p) -> None:
    p.add_argument("--file", default=None, metavar="FILE.tlog",
                   help=f"log to replay (default: the 2015 fixture if present, else {_SIM.name})")
    p.add_argument("--observer", default="hgo", help="the observer run by replay (default hgo)")
    p.add_argument("--repeat", type=int, default=3, help="runs of each; the best is kept (default 3)")
    p.add_argument("--json", action="store_true", help="print rows {name, msgs_per_s} and the ratio as JSON")


def _mavlogdump(path: str, check: bool = True) -> float:
    t0 = time.perf_counter()
    with open(os.devnull, "wb") as null:
        subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", path],
                       stdout=null, stderr=subprocess.DEVNULL, check=check, timeout=600)
    return time.perf_counter() - t0


def _count_mavlogdump_lines(path: str) -> int:
    out = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", path],
                         capture_output=True, check=True, timeout=600).stdout
    return out.count(b"\n")


def run(args) -> int:
    from mavobs.errors import UserError
    from mavobs.model.params import load_vehicle
    from mavobs.observers import OBSERVERS
    from mavobs.replay.reader import check_path
    from mavobs.replay.session import replay_file

    from mavobs.bench import check_range
    check_range("--repeat", args.repeat, 1, MAX_REPEAT)
    path = args.file or _default_file()
    check_path(path)
    if args.observer not in OBSERVERS:
        raise UserError(f"unknown observer '{args.observer}': choose one of {', '.join(OBSERVERS)}")
    vehicle = load_vehicle("ekbf_smc")
    with tempfile.TemporaryDirectory() as d:
        small = Path(d) / "one.tlog"
        with open(path, "rb") as f:
            small.write_bytes(f.read(64))
        n_dump = _count_mavlogdump_lines(path)
        replay_file(path, [args.observer], vehicle, progress=False, t_to=1.0)   # warm: JIT, caches
        t_rep, t_dump, t_start = [], [], []
        n_rep = 0
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            res = replay_file(path, [args.observer], vehicle, progress=False)
            t_rep.append(time.perf_counter() - t0)
            n_rep = res.messages
            t_dump.append(_mavlogdump(path))
            t_start.append(_mavlogdump(str(small), check=False))
    rep_rate = n_rep / min(t_rep)
    dump_rate = n_dump / min(t_dump)
    net = min(t_dump) - min(t_start)
    reliable = net > 0.2 * min(t_dump)      # else the file is too short: start-up dominates
    dump_net = n_dump / net if reliable else float("nan")
    ratio = rep_rate / dump_net if reliable else float("nan")
    rows = [
        {"name": f"replay ({args.observer})", "msgs_per_s": round(rep_rate, 1), "messages": n_rep,
         "seconds": round(min(t_rep), 4)},
        {"name": "mavlogdump", "msgs_per_s": round(dump_rate, 1), "messages": n_dump,
         "seconds": round(min(t_dump), 4)},
        {"name": "mavlogdump_net", "msgs_per_s": round(dump_net, 1) if reliable else None,
         "messages": n_dump, "seconds": round(net, 4), "startup_s": round(min(t_start), 4)},
    ]
    result = {"file": path, "rows": rows, "ratio": round(ratio, 3) if reliable else None,
              "ratio_incl_startup": round(rep_rate / dump_rate, 3), "goal": GOAL_X,
              "met": bool(reliable and ratio >= GOAL_X)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"file {path}")
        for r in rows:
            rate = "       n/a" if r["msgs_per_s"] is None else f"{r['msgs_per_s']:>10.0f}"
            print(f"{r['name']:<16} {rate} msgs/s  ({r['messages']} records in {r['seconds']:.3f} s)")
        print(f"startup of mavlogdump (one-record file): {min(t_start):.3f} s")
        if not reliable:
            print("file too short for a net figure (mavlogdump's start-up dominates): "
                  f"ratio incl. start-up {rep_rate / dump_rate:.2f}x")
        else:
            print(f"ratio replay / mavlogdump_net = {ratio:.2f}x (incl. start-up {rep_rate / dump_rate:.2f}x); "
                  f"goal >= {GOAL_X}x: {'met' if ratio >= GOAL_X else 'NOT met'}")
    return 0
