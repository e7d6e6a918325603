"""``mavobs bench replay``: tlog replay throughput (messages/s) with one observer, measured in
the same run as pymavlink's own ``mavlogdump.py`` decoding the same file.

Figures (best of ``--repeat`` runs each, interleaved so both see the same machine load):

- ``replay``: :func:`mavobs.replay.session.replay_file` in-process: every record read and
  decoded by pymavlink (mavlogfile, robust parsing), damage counted, measurements built, the
  observer run with its kernels compiled, the table scored (no CSV/PNG). Records per second
  of wall time.
- ``mavlogdump``: ``python -m pymavlink.tools.mavlogdump FILE`` as a subprocess, output to
  /dev/null (it decodes and prints every record). Records per wall second, its start-up
  (interpreter + imports, measured on a one-record copy of the file) included.
- ``mavlogdump_net``: the same with that start-up subtracted: the fair comparison with the
  in-process replay; the goal ratio replay / mavlogdump_net is >= GOAL_X.
- ``mavobs replay (process)``: the command as a user runs it, ``python -m mavobs replay FILE
  --observer NAME --out X.csv`` as a subprocess (stdout to /dev/null), the whole process:
  interpreter, imports, decoding, observer (its kernels interpreted or compiled as ``--kernels
  auto`` picks: numba's import and kernel loading where compiled), CSV. Its goal is the same
  GOAL_X against the whole mavlogdump process on the same file (``ratio_process`` =
  mavlogdump seconds / mavobs replay seconds).

The timed processes (mavlogdump's and mavobs replay's) run in the same Python and the same
environment; with ``--bytecode cached`` (the default) both have their modules' bytecode cached
in a temporary PYTHONPYCACHEPREFIX filled by their untimed warm-up runs, as an installed
package has (``--bytecode env``: the environment as it is; see :func:`_env`).

Every figure is the best of ``--repeat`` runs, the four interleaved. ``/proc/loadavg`` is read
before and after and printed with the figures (they vary with the machine's load). Several
``--file`` are measured one after the other, each with its own rows and ratios.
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
    p.add_argument("--file", nargs="+", default=None, metavar="FILE.tlog",
                   help=f"logs to replay, each measured on its own (default: the 2015 fixture if "
                   f"present, else {_SIM.name})")
    p.add_argument("--observer", default="hgo", help="the observer run by replay (default hgo)")
    p.add_argument("--repeat", type=int, default=3, help="runs of each; the best is kept (default 3)")
    p.add_argument("--bytecode", choices=BYTECODE_MODES, default="cached",
                   help="the processes' bytecode: 'cached' (default: both with their modules' "
                   "bytecode cached, as an installed package runs, in a temporary "
                   "PYTHONPYCACHEPREFIX) or 'env' (this environment as it is)")
    p.add_argument("--json", action="store_true", help="print rows {name, msgs_per_s} and the ratio as JSON")


def _mavlogdump(path: str, env: dict, check: bool = True) -> float:
    t0 = time.perf_counter()
    with open(os.devnull, "wb") as null:
        subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", path],
                       stdout=null, stderr=subprocess.DEVNULL, check=check, timeout=600, env=env)
    return time.perf_counter() - t0


def _count_mavlogdump_lines(path: str, env: dict) -> int:
    out = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", path],
                         capture_output=True, check=True, timeout=600, env=env).stdout
    return out.count(b"\n")


def _loadavg() -> str:
    """The first three fields of /proc/loadavg ('' where there is none)."""
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return ""


#: --bytecode: ``cached`` (the default) runs both processes with their bytecode cached, as
#: in an installed package; ``env`` runs them with this environment as it is
BYTECODE_MODES = ("cached", "env")


def _env(bytecode: str = "cached", pycache: str | None = None) -> dict:
    """The environment of the timed processes (mavlogdump's and mavobs replay's alike): this
    mavobs first on the path (a source checkout run as ``python -m mavobs`` is not installed).

    ``cached``: PYTHONDONTWRITEBYTECODE is dropped and the bytecode of both goes to
    ``pycache`` (PYTHONPYCACHEPREFIX, a directory of this run, filled by the untimed warm-up
    runs), so neither recompiles its modules at each start, as with an installed package
    (pip compiles them at install) or a checkout run twice; nothing is written into the
    checkout. ``env``: the environment unchanged (where it sets PYTHONDONTWRITEBYTECODE, a
    source checkout's modules are compiled again at every start: 0.15 s of mavobs replay's on
    this project's box, docs/replay_speed.md)."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if bytecode == "cached" and pycache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = pycache
    return env


def _bytecode_text(bytecode: str) -> str:
    if bytecode == "cached":
        return ("bytecode cached for both (as installed; PYTHONDONTWRITEBYTECODE "
                + ("of this environment dropped" if os.environ.get("PYTHONDONTWRITEBYTECODE")
                   else "not set") + ")")
    return ("environment as it is (PYTHONDONTWRITEBYTECODE "
            + (f"={os.environ['PYTHONDONTWRITEBYTECODE']}: modules outside site-packages "
               "recompiled at every start)" if os.environ.get("PYTHONDONTWRITEBYTECODE")
               else "not set)"))


def _mavobs_replay(path: str, observer: str, out: str, env: dict) -> float:
    """Wall seconds of ``python -m mavobs replay PATH --observer OBS --out OUT``, the whole
    process; a failure is one UserError line with its last stderr line."""
    from mavobs.errors import UserError
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "mavobs", "replay", path, "--observer", observer,
                        "--out", out], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       env=env, timeout=600)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        last = (r.stderr.decode(errors="replace").strip().splitlines() or [""])[-1]
        raise UserError(f"mavobs replay {path} exited {r.returncode}: {last}")
    return dt


def run(args) -> int:
    from mavobs.bench import check_range
    check_range("--repeat", args.repeat, 1, MAX_REPEAT)
    paths = args.file or [_default_file()]
    from mavobs.errors import UserError
    from mavobs.observers import OBSERVERS
    from mavobs.replay.reader import check_path
    for p in paths:                  # every file and the observer checked before any is measured
        check_path(p)
    if args.observer not in OBSERVERS:
        raise UserError(f"unknown observer '{args.observer}': choose one of {', '.join(OBSERVERS)}")
    load0 = _loadavg()
    results = [_bench_file(p, args) for p in paths]
    load1 = _loadavg()
    for r in results:
        r["loadavg"] = [load0, load1]
    if args.json:
        doc = results[0] if len(results) == 1 else {
            "files": results, "goal": GOAL_X, "loadavg": [load0, load1],
            "met": all(r["met"] for r in results),
            "met_process": all(r["met_process"] for r in results), "bytecode": args.bytecode}
        print(json.dumps(doc, indent=2))
        return 0
    print(f"load (/proc/loadavg 1, 5, 15 min) before {load0 or 'n/a'}, after {load1 or 'n/a'}")
    print(f"processes: {sys.executable}, {_bytecode_text(args.bytecode)}")
    for n, r in enumerate(results):
        if n:
            print()
        _print(r)
    if len(results) > 1:
        worst = min(r["ratio_process"] for r in results)
        print(f"\nas a user runs it, worst of {len(results)} files: {worst:.2f}x mavlogdump; goal "
              f">= {GOAL_X}x: {'met' if worst >= GOAL_X else 'NOT met'}")
    return 0


def _print(result: dict) -> None:
    print(f"file {result['file']}")
    for r in result["rows"]:
        rate = "       n/a" if r["msgs_per_s"] is None else f"{r['msgs_per_s']:>10.0f}"
        print(f"{r['name']:<24} {rate} msgs/s  ({r['messages']} records in {r['seconds']:.3f} s)")
    print(f"startup of mavlogdump (one-record file): {result['rows'][2]['startup_s']:.3f} s")
    ratio, incl = result["ratio"], result["ratio_incl_startup"]
    if ratio is None:
        print("file too short for a net figure (mavlogdump's start-up dominates): "
              f"in-process ratio incl. mavlogdump's start-up {incl:.2f}x")
    else:
        print(f"in-process: replay / mavlogdump_net = {ratio:.2f}x (incl. mavlogdump's start-up "
              f"{incl:.2f}x); goal >= {GOAL_X}x: {'met' if result['met'] else 'NOT met'}")
    print(f"as a user runs it (whole processes): mavlogdump {result['mavlogdump_s']:.3f} s / "
          f"mavobs replay {result['mavobs_replay_s']:.3f} s = {result['ratio_process']:.2f}x; "
          f"goal >= {GOAL_X}x: {'met' if result['met_process'] else 'NOT met'}")


def _bench_file(path: str, args) -> dict:
    """The four figures of one log (see the module's docstring) and their ratios."""
    from mavobs.model.params import load_vehicle
    from mavobs.replay.session import replay_file

    vehicle = load_vehicle("ekbf_smc")
    bytecode = getattr(args, "bytecode", "cached")
    with tempfile.TemporaryDirectory() as d:
        small = Path(d) / "one.tlog"
        with open(path, "rb") as f:
            small.write_bytes(f.read(64))
        env = _env(bytecode, str(Path(d) / "pycache"))
        n_dump = _count_mavlogdump_lines(path, env)           # warm: its bytecode, the page cache
        # in-process, start-up excluded: the kernels compiled (interpreted only pays off
        # where numba's start-up counts, as in the whole-process row: mavobs._jit)
        replay_file(path, [args.observer], vehicle, progress=False, t_to=1.0,
                    kernels="compiled")                     # warm: JIT, caches
        csv = str(Path(d) / "replay.csv")
        _mavobs_replay(path, args.observer, csv, env)        # warm: the page cache, numba's
        t_rep, t_dump, t_start, t_user = [], [], [], []
        n_rep = 0
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            res = replay_file(path, [args.observer], vehicle, progress=False, kernels="compiled")
            t_rep.append(time.perf_counter() - t0)
            n_rep = res.messages
            t_dump.append(_mavlogdump(path, env))
            t_start.append(_mavlogdump(str(small), env, check=False))
            t_user.append(_mavobs_replay(path, args.observer, csv, env))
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
        {"name": "mavobs replay (process)", "msgs_per_s": round(n_dump / min(t_user), 1),
         "messages": n_dump, "seconds": round(min(t_user), 4)},
    ]
    ratio_process = min(t_dump) / min(t_user)
    return {"file": path, "rows": rows, "ratio": round(ratio, 3) if reliable else None,
            "ratio_incl_startup": round(rep_rate / dump_rate, 3), "goal": GOAL_X,
            "met": bool(reliable and ratio >= GOAL_X),
            "mavlogdump_s": round(min(t_dump), 4), "mavobs_replay_s": round(min(t_user), 4),
            "ratio_process": round(ratio_process, 3), "met_process": bool(ratio_process >= GOAL_X),
            "command": f"python -m mavobs replay {path} --observer {args.observer} --out X.csv",
            "bytecode": bytecode}
