"""``mavobs bench soak``: a long lock-step flight with link faults and the companion in the loop
(issue 6): memory and socket queues over simulated hours, and the logs after a ``kill -9``.

Two child processes: sim_vehicle (``--lockstep``, faults on what it sends, a train of 6 N
downward gusts every cycle, ``--tlog``) and the companion (``mavobs run``'s Session: take-off,
then the cycle ``helix@20 + p2p back to the start @10 + gust@20`` repeated for the requested
simulated time, CSV log and tlog). Every ``--sample-s`` wall seconds the harness reads each
child's VmRSS (``/proc/PID/status``) and the receive/transmit queues of its UDP sockets
(``/proc/net/udp``, matched by socket inode), and the newest mission time the companion has
printed. When the simulated time is reached the companion is killed with SIGKILL in mid-flight,
then, ``--kill-gap-s`` later, the emulator (now free-running, still writing its tlog) is killed
the same way. Then:

- every file must be readable: the companion's CSV (all rows whole, one column count), its
  tlog and the emulator's tlog (pymavlink reads every record; a torn last record is allowed);
- nothing older than the flush interval may be missing: the last mission time the companion
  printed at least ``FLUSH_S`` + 0.5 s of wall time before its kill must be in its CSV and tlog;
- memory growth: RSS at the end minus RSS after the first 10 % of the run (warm-up: numba,
  buffers), and the slope over the second half in MB per simulated hour.

``--json`` prints one object with all figures.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np

from mavobs.errors import UserError

CYCLE = ("helix@20", "p2p:0,0,2,8@10", "gust@20")
CYCLE_S = 50.0
GUST_OFFSET_S = 30.0           # the gust phase's start within a cycle
GUST_FIRST_S = 50.0
GUST_DUR_S = 8.0
DEFAULT_FAULTS = "loss=0.05,jitter=20,duplicate=0.02,reorder=0.02,corrupt=0.002"
FAULT_KEYS = ("loss", "delay", "jitter", "duplicate", "reorder", "corrupt", "blackout")
#: the ranges sim_vehicle applies to its fault flags (sim_vehicle/link_faults.py, FaultSpec:
#: probabilities 0..1, delay and jitter 0..60000 ms; blackout START:LEN, START >= 0, LEN > 0),
#: checked here before either program starts (loss=2 started both, then "sim_vehicle exited
#: early"); tests/test_cli_validation.py holds the two in step

def add_arguments(p) -> None:
    p.add_argument("--sim-hours", type=float, default=1.0, metavar="H",
                   help="simulated flight time under control (default 1 h)")
    p.add_argument("--sim-seconds", type=float, metavar="S", help="same in seconds (overrides --sim-hours)")
    p.add_argument("--faults", default=DEFAULT_FAULTS, metavar="SPEC",
                   help="sim_vehicle link faults on its telemetry, KEY=VALUE joined by ',' "
                   f"({', '.join(FAULT_KEYS)}; blackout=START:LEN, repeatable) or 'none' "
                   f"(default {DEFAULT_FAULTS})")
    p.add_argument("--observer", default="hgo", metavar="NAME",
                   help="the companion's observer: {observers} (default hgo)")
    p.add_argument("--controller", default="backstepping", metavar="NAME",
                   help="the companion's controller: {controllers} (default backstepping)")
    p.add_argument("--seed", type=int, default=1,
                   help="sim_vehicle's seed for its sensor noise and link faults, 0..2**32-1 "
                   "(default 1)")
    p.add_argument("--sample-s", type=float, default=2.0, metavar="S",
                   help="wall seconds between memory/queue samples (default 2)")
    p.add_argument("--kill-gap-s", type=float, default=2.0, metavar="S",
                   help="wall seconds between the companion's kill -9 and the emulator's (default 2)")
    p.add_argument("--out-dir", default="mavobs-soak", metavar="DIR",
                   help="where the companion's CSV and tlog, the emulator's tlog and both logs go "
                   "(default ./mavobs-soak)")
    p.add_argument("--wall-limit", type=float, metavar="S",
                   help="give up after this much wall time (default 60 + 2 x simulated time / 8)")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object")


def parse_faults(spec: str) -> list[str]:
    """'loss=0.05,jitter=20,blackout=30:5' -> sim_vehicle flags; UserError on anything else,
    before either program starts: values are checked by sim_vehicle's own FaultSpec."""
    from sim_vehicle.link_faults import FaultSpec

    if spec is None or spec.strip().lower() in ("", "none"):
        return []
    out, kw, blackouts = [], {}, []
    for part in spec.split(","):
        key, eq, val = part.strip().partition("=")
        if not eq or key not in FAULT_KEYS or not val:
            raise UserError(f"--faults '{part}': want KEY=VALUE with KEY one of {', '.join(FAULT_KEYS)}")
        try:
            if key == "blackout":
                blackouts.append(FaultSpec.parse_blackout(val))
            else:
                try:
                    v = float(val)
                except ValueError:
                    raise UserError(f"{val} is not a number") from None
                field = {"delay": "delay_ms", "jitter": "jitter_ms"}.get(key, key)
                FaultSpec(**{field: v})          # its range check, on this value alone
                kw[field] = v
        except UserError as exc:
            raise UserError(f"--faults '{part}': {exc}") from None
        out += [f"--{key}", val]
    FaultSpec(**kw, blackout=tuple(blackouts))
    return out


# --- the companion child -------------------------------------------------------------------
def companion_main(argv=None) -> int:
    """``python -m mavobs.bench.soak CONFIG_JSON``: one Session with the given options."""
    from mavobs.companion.session import Session, SessionOptions

    cfg = json.loads((sys.argv[1:] if argv is None else argv)[0])
    cfg["gust_windows"] = tuple(tuple(w) for w in cfg.get("gust_windows", ()))
    opts = SessionOptions(**cfg)
    session = Session(opts)
    res = session.run()
    print(session.summary(), flush=True)
    return res.exit_code


# --- /proc readers ---------------------------------------------------------------------------
def rss_kb(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for ln in f:
                if ln.startswith("VmRSS:"):
                    return int(ln.split()[1])
    except OSError:
        return None
    return None


def socket_inodes(pid: int) -> set[str]:
    out = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                t = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if t.startswith("socket:["):
                out.add(t[8:-1])
    except OSError:
        pass
    return out


def udp_queues(inodes: set[str]) -> tuple[int, int]:
    """Sum of (tx_queue, rx_queue) bytes of the UDP sockets with these inodes."""
    tx = rx = 0
    for name in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(name) as f:
                next(f)
                for ln in f:
                    p = ln.split()
                    if len(p) > 9 and p[9] in inodes:
                        t, r = p[4].split(":")
                        tx += int(t, 16)
                        rx += int(r, 16)
        except OSError:
            continue
    return tx, rx


# --- file checks -------------------------------------------------------------------------------
def check_tlog(path: str) -> dict:
    """Read every record with pymavlink; counts, last ATTITUDE time, bytes after the last whole
    record (a record torn by the kill)."""
    from pymavlink import mavutil

    out = {"path": path, "bytes": 0, "records": 0, "bad": 0, "last_attitude_s": None,
           "readable": False, "error": None}
    try:
        out["bytes"] = os.path.getsize(path)
        log = mavutil.mavlink_connection(path, dialect="ardupilotmega", robust_parsing=True)
        last = None
        while True:
            m = log.recv_msg()
            if m is None:
                break
            if m.get_type() == "BAD_DATA":
                out["bad"] += 1
                continue
            out["records"] += 1
            if m.get_type() == "ATTITUDE":
                last = m.time_boot_ms * 1e-3 if last is None else max(last, m.time_boot_ms * 1e-3)
        log.close()
        out["last_attitude_s"] = last
        out["readable"] = out["records"] > 0
    except Exception as exc:  # noqa: BLE001 - a report, not a crash
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


def check_csv(path: str) -> dict:
    out = {"path": path, "rows": 0, "whole": False, "last_t_s": None, "readable": False,
           "error": None, "gaps": None, "duplicates": None, "out_of_order": None,
           "setpoint_rows": 0}
    try:
        with open(path, "rb") as f:
            data = f.read()
        out["whole"] = data.endswith(b"\n")
        lines = data.decode("ascii").splitlines()
        head = lines[0].split(",")
        n = len(head)
        it = head.index("t_s")
        isp = head.index("sp_thrust_norm")
        rows = [ln.split(",") for ln in lines[1:]]
        bad = [i for i, r in enumerate(rows) if len(r) != n]
        if bad:
            raise ValueError(f"{len(bad)} rows with a wrong column count (first at row {bad[0] + 1})")
        out["rows"] = len(rows)
        if rows:
            last = rows[-1]
            out["last_t_s"] = float(last[it])
            for k in ("gaps", "duplicates", "out_of_order"):
                out[k] = int(last[head.index(k)])
            out["setpoint_rows"] = sum(1 for r in rows if r[isp])
            ts = np.array([float(r[it]) for r in rows])
            out["t_monotonic"] = bool(np.all(np.diff(ts) >= 0))
        out["readable"] = out["whole"] and out["rows"] > 0
    except Exception as exc:  # noqa: BLE001
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


# --- the run ------------------------------------------------------------------------------------
PHASE_RE = re.compile(r"mission phase (\w+) \(.*\) at t=([0-9.]+) s")


def _growth(samples, key, t_key="wall_s"):
    """(growth kB from 10 % of the run to the end, slope kB per simulated hour over the 2nd half)."""
    s = [x for x in samples if x.get(key) is not None and x.get("sim_s") is not None]
    if len(s) < 4:
        return None, None
    n = len(s)
    i10 = max(1, n // 10)
    growth = s[-1][key] - s[i10][key]
    half = s[n // 2:]
    t = np.array([x["sim_s"] for x in half])
    v = np.array([x[key] for x in half], dtype=float)
    slope = float(np.polyfit(t, v, 1)[0] * 3600.0) if np.ptp(t) > 0 else None
    return int(growth), slope


#: flag bounds (seconds): the simulated flight, the sampling period, the gap between the kills
MAX_SIM_S = 100 * 3600.0
MAX_SAMPLE_S = 600.0
MAX_KILL_GAP_S = 600.0


def check_args(args) -> float:
    """Every flag before a child starts (one line each; a NaN --kill-gap-s was a traceback
    after the whole soak, a NaN --wall-limit never gave up); returns the simulated seconds."""
    from mavobs.config import check_seed
    from mavobs.controllers import CONTROLLERS
    from mavobs.observers import OBSERVERS

    if args.sim_seconds is not None:
        sim_s, what = float(args.sim_seconds), f"--sim-seconds {args.sim_seconds:g}"
    else:
        sim_s, what = float(args.sim_hours) * 3600.0, f"--sim-hours {args.sim_hours:g}"
    if not (math.isfinite(sim_s) and 0 < sim_s <= MAX_SIM_S):
        raise UserError(f"{what}: simulated time must be > 0 and <= {MAX_SIM_S / 3600:g} h")
    if not (math.isfinite(args.sample_s) and 0 < args.sample_s <= MAX_SAMPLE_S):
        raise UserError(f"--sample-s must be > 0 and <= {MAX_SAMPLE_S:g} s, got {args.sample_s}")
    if not (math.isfinite(args.kill_gap_s) and 0 <= args.kill_gap_s <= MAX_KILL_GAP_S):
        raise UserError(f"--kill-gap-s must be >= 0 and <= {MAX_KILL_GAP_S:g} s, got {args.kill_gap_s}")
    if args.wall_limit is not None and not (math.isfinite(args.wall_limit) and args.wall_limit > 0):
        raise UserError(f"--wall-limit must be > 0 s, got {args.wall_limit}")
    check_seed(args.seed)
    if args.observer not in OBSERVERS:
        raise UserError(f"unknown observer '{args.observer}': choose one of {', '.join(OBSERVERS)}")
    if args.controller not in CONTROLLERS:
        raise UserError(f"unknown controller '{args.controller}': choose one of {', '.join(CONTROLLERS)}")
    return sim_s


def soak(args) -> dict:
    from mavobs.companion.simproc import free_udp_port

    sim_s = check_args(args)
    fault_args = parse_faults(args.faults)
    try:
        os.makedirs(args.out_dir, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out-dir {args.out_dir}: cannot create it ({exc.strerror or exc})") from None
    d = args.out_dir
    paths = {k: os.path.join(d, v) for k, v in (("csv", "companion.csv"), ("ctlog", "companion.tlog"),
                                                   ("stlog", "sim.tlog"), ("simlog", "sim.log"),
                                                   ("clog", "companion.out"))}
    n_cycles = int(math.ceil(sim_s / CYCLE_S)) + 1
    windows = [(GUST_FIRST_S + k * CYCLE_S, GUST_DUR_S) for k in range(n_cycles + 8)]
    port = free_udp_port()
    sim_cmd = [sys.executable, "-m", "sim_vehicle", "--out", f"udpout:127.0.0.1:{port}", "--lockstep",
               "--lockstep-timeout", "1", "--seed", str(args.seed), "--stream-rate", "0", "--quiet",
               "--tlog", paths["stlog"], *fault_args]
    for g0, gd in windows:
        sim_cmd += ["--gust", f"0,0,6,{g0:g},{gd:g}"]
    cfg = dict(url=f"udpin:127.0.0.1:{port}", observer=args.observer, controller=args.controller,
               mission="+".join(CYCLE * n_cycles), control=True, log=paths["csv"], tlog=paths["ctlog"],
               quiet=True, heartbeat_timeout_s=30.0, gust_windows=windows, link_timeout_s=30.0,
               rate_hz=50.0, telemetry_hz=50.0)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    wall_limit = args.wall_limit or (60.0 + 2.0 * sim_s / 8.0)
    samples = []
    events: list[tuple[float, float]] = []       # (wall s, mission phase start sim s)
    t_ctrl0 = None
    killed = {}
    t0 = time.monotonic()
    clog = open(paths["clog"], "w")
    comp = subprocess.Popen([sys.executable, "-m", "mavobs.bench.soak", json.dumps(cfg)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            stdin=subprocess.DEVNULL)
    sim = None
    lines_q: list[tuple[float, str]] = []

    def reader():
        for ln in comp.stdout:
            lines_q.append((time.monotonic() - t0, ln))

    import threading
    th = threading.Thread(target=reader, daemon=True)
    th.start()
    seen = 0
    stalls = 0
    try:
        with open(paths["simlog"], "w") as slog:
            sim = subprocess.Popen(sim_cmd, stdout=slog, stderr=subprocess.STDOUT, env=env,
                                   stdin=subprocess.DEVNULL)
        next_sample = 0.0
        while True:
            now = time.monotonic() - t0
            while seen < len(lines_q):
                w, ln = lines_q[seen]
                seen += 1
                clog.write(ln)
                if "telemetry stale" in ln:
                    stalls += 1          # the companion waited > stale_s of wall for a frame
                m = PHASE_RE.search(ln)
                if m:
                    t = float(m.group(2))
                    if t_ctrl0 is None:
                        t_ctrl0 = t
                    events.append((w, t - t_ctrl0))
            if comp.poll() is not None or sim.poll() is not None:
                who = "companion" if comp.poll() is not None else "sim_vehicle"
                raise UserError(f"soak: {who} exited early (see {paths['clog']} and {paths['simlog']})")
            if now >= next_sample:
                next_sample = now + args.sample_s
                ctx, crx = udp_queues(socket_inodes(comp.pid))
                stx, srx = udp_queues(socket_inodes(sim.pid))
                samples.append({"wall_s": round(now, 2), "sim_s": events[-1][1] if events else None,
                                "companion_rss_kb": rss_kb(comp.pid), "sim_rss_kb": rss_kb(sim.pid),
                                "companion_rx_q": crx, "companion_tx_q": ctx,
                                "sim_rx_q": srx, "sim_tx_q": stx})
            if events and events[-1][1] >= sim_s:
                break
            if now > wall_limit:
                raise UserError(f"soak: {sim_s:g} simulated s not reached within {wall_limit:.0f} s of wall time")
            time.sleep(0.05)
        # kill -9 the companion in mid-flight, then (free-running, still logging) the emulator
        t_kill = time.monotonic() - t0
        comp.send_signal(signal.SIGKILL)
        comp.wait(10)
        killed["companion_wall_s"] = t_kill
        time.sleep(args.kill_gap_s)
        sim.send_signal(signal.SIGKILL)
        sim.wait(10)
        killed["sim_wall_s"] = time.monotonic() - t0
    finally:
        for p in (comp, sim):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(10)
        th.join(5)
        for _w, ln in lines_q[seen:]:
            clog.write(ln)
        clog.close()
    wall = time.monotonic() - t0
    from mavobs.companion.log import FLUSH_S
    # the newest mission time printed at least FLUSH_S + 0.5 s before the kill must be on disk
    old = [t for w, t in events if w <= killed["companion_wall_s"] - FLUSH_S - 0.5]
    must_t = (old[-1] + t_ctrl0) if old else None
    csv_r = check_csv(paths["csv"])
    ctl = check_tlog(paths["ctlog"])
    stl = check_tlog(paths["stlog"])
    g_c, s_c = _growth(samples, "companion_rss_kb")
    g_s, s_s = _growth(samples, "sim_rss_kb")
    q = {k: max((x[k] for x in samples), default=0) for k in ("companion_rx_q", "sim_rx_q",
                                                               "companion_tx_q", "sim_tx_q")}
    # a queue that grows climbs to the socket buffer (4-8 MB for the companion); one that only
    # spikes while a loaded machine starves a reader drains again: the median tells them apart
    q_med = {k: (sorted(x[k] for x in samples)[len(samples) // 2] if samples else 0) for k in q}
    sim_done = events[-1][1] if events else 0.0
    res = {
        "sim_seconds_flown": sim_done, "wall_s": round(wall, 1),
        "speed_x": round(sim_done / killed["companion_wall_s"], 2) if killed else None,
        "faults": args.faults, "observer": args.observer, "controller": args.controller,
        "samples": len(samples),
        "companion_rss_kb": {"first": samples[0]["companion_rss_kb"] if samples else None,
                             "after_10pct": samples[max(1, len(samples) // 10)]["companion_rss_kb"]
                             if len(samples) > 1 else None,
                             "end": samples[-1]["companion_rss_kb"] if samples else None,
                             "growth_kb": g_c, "slope_kb_per_sim_h": s_c},
        "sim_rss_kb": {"first": samples[0]["sim_rss_kb"] if samples else None,
                       "after_10pct": samples[max(1, len(samples) // 10)]["sim_rss_kb"]
                       if len(samples) > 1 else None,
                       "end": samples[-1]["sim_rss_kb"] if samples else None,
                       "growth_kb": g_s, "slope_kb_per_sim_h": s_s},
        "max_udp_queue_bytes": q, "median_udp_queue_bytes": q_med,
        "kill": killed, "must_have_t_s": must_t, "stale_events": stalls,
        "stale_per_sim_h": round(stalls / (sim_done / 3600.0), 1) if sim_done > 0 else None,
        "csv": csv_r, "companion_tlog": ctl, "sim_tlog": stl,
        "out_dir": d,
    }
    res["csv_has_flushed"] = must_t is None or (csv_r["last_t_s"] is not None and csv_r["last_t_s"] >= must_t)
    res["ctlog_has_flushed"] = must_t is None or (ctl["last_attitude_s"] is not None
                                                  and ctl["last_attitude_s"] >= must_t)
    res["sim_tlog_has_flushed"] = must_t is None or (stl["last_attitude_s"] is not None
                                                     and stl["last_attitude_s"] >= must_t)
    with open(os.path.join(d, "samples.json"), "w") as f:
        json.dump(samples, f)
    return res


def run(args) -> int:
    res = soak(args)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        c, s = res["companion_rss_kb"], res["sim_rss_kb"]
        print(f"mavobs bench soak: {res['sim_seconds_flown']:.0f} s simulated under control in "
              f"{res['wall_s']:.0f} s wall ({res['speed_x']}x), faults {res['faults']}")
        for name, r in (("companion", c), ("sim_vehicle", s)):
            if r["growth_kb"] is None:
                grow = "growth n/a (fewer than 4 samples: a longer --sim-seconds or a shorter --sample-s)"
            else:
                slope = r["slope_kb_per_sim_h"]
                grow = (f"growth {r['growth_kb']} kB, slope "
                        + (f"{slope:.0f} kB/sim h" if slope is not None else "n/a"))
            print(f"  {name:12s} RSS {r['first']} -> {r['after_10pct']} (10 %) -> {r['end']} kB, {grow}")
        print(f"  max UDP queues (bytes): {res['max_udp_queue_bytes']}")
        print(f"  median UDP queues (bytes): {res['median_udp_queue_bytes']}")
        print(f"  telemetry-stale events (lock-step stalls): {res['stale_events']} "
              f"({res['stale_per_sim_h']} per simulated hour)")
        for k in ("csv", "companion_tlog", "sim_tlog"):
            r = res[k]
            print(f"  {k:15s} readable {r['readable']}  {r.get('rows', r.get('records'))} rows/records, "
                  f"last t {r.get('last_t_s', r.get('last_attitude_s'))}  {r['error'] or ''}")
        print(f"  after kill -9: must hold t >= {res['must_have_t_s']}: csv {res['csv_has_flushed']}, "
              f"companion tlog {res['ctlog_has_flushed']}, sim tlog {res['sim_tlog_has_flushed']}")
    ok = (res["csv"]["readable"] and res["companion_tlog"]["readable"] and res["sim_tlog"]["readable"]
          and res["csv_has_flushed"] and res["ctlog_has_flushed"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(companion_main())
