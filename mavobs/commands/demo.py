"""``mavobs demo``: sim_vehicle in a subprocess, the companion against it over UDP loopback:
take-off -> paper 3's helix -> hold under paper 1's 6 N gust -> land; summary table and a PNG.

The gust: sim_vehicle applies gusts on its own clock (``--gust N,E,D,START,DUR``) and has no
parameter to switch one on at run time, while the time at which the companion's mission reaches
its hold is only known after take-off (a free-running emulator before lock-step begins). So the
demo schedules a train of identical gusts (every GUST_PERIOD_S from GUST_FIRST_S) and the
companion holds first for as long as needed to meet the next one (SessionOptions.gust_windows).
The direction is downward (NED +z), as the team's paper-1 experiment uses: +6 N up exceeds the
weight of paper 1's vehicle and leaves the default one almost weightless (configs/experiments/
ireaco2013.toml explains).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from mavobs.errors import UserError

#: wall seconds without telemetry before a lock-stepped demo calls it stale (> the sim's 1 s
#: lock-step timeout)
LOCKSTEP_STALE_S = 1.5

GUST_FIRST_S = 50.0
GUST_PERIOD_S = 40.0
GUST_COUNT = 40
GUST_DURATION_S = 8.0

DESCRIPTION = """\
Fly the whole chain on your machine in under a minute: sim_vehicle (an ArduCopter-like
emulator) in a subprocess, the companion (observer + controller) against it over UDP loopback,
take-off -> helix (paper 3) -> hold under a 6 N gust (paper 1) -> land. Prints tracking and
estimation errors against the emulator's truth and writes a PNG plot.

examples:
  mavobs demo
  mavobs demo --observer smo --controller smc --plot smo_smc.png
"""


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="sim_vehicle + companion end to end: helix, gust, plot",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--observer", default="hgo", help="observer name (default hgo)")
    p.add_argument("--controller", default="backstepping", help="controller name (default backstepping)")
    p.add_argument("--vehicle", default="ekbf_smc", help="vehicle for both the emulator and the companion")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--lockstep", dest="lockstep", action="store_true", default=True,
                   help="emulator in lock-step with the companion, faster than real time (default)")
    g.add_argument("--realtime", dest="lockstep", action="store_false", help="emulator in real time")
    p.add_argument("--helix", type=float, default=15.0, metavar="S", help="helix duration (default 15 s)")
    p.add_argument("--hold", type=float, default=14.0, metavar="S",
                   help="gust hold duration, gust starts 2 s in (default 14 s)")
    p.add_argument("--gust", type=float, default=6.0, metavar="N", help="gust force, downward (default 6 N)")
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="setpoint rate (default 50)")
    p.add_argument("--inputs", choices=("auto", "command", "servo"), default="auto",
                   help="observer inputs: controller commands, SERVO_OUTPUT_RAW, auto (default)")
    p.add_argument("--seed", type=int, default=1, help="emulator noise seed (default 1)")
    p.add_argument("--no-noise", action="store_true", help="noise-free emulator sensors")
    p.add_argument("--out-dir", default="mavobs-demo", metavar="DIR",
                   help="where truth.csv, companion.csv, sim.log and the plot go (default ./mavobs-demo)")
    p.add_argument("--plot", metavar="FILE.png", help="plot path (default OUT_DIR/demo.png)")
    p.add_argument("--tlog", action="store_true", help="also record the link as OUT_DIR/companion.tlog")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing on both sides with this key (the emulator refuses "
                   "unsigned commands, the companion unsigned telemetry)")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.set_defaults(func=run)


def _check_out_dir(out_dir: str) -> None:
    """--out-dir made (or found) as a writable directory, else one line."""
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise UserError(f"--out-dir {out_dir}: exists and is not a directory")
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out-dir {out_dir}: cannot create it ({exc.strerror or exc})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise UserError(f"--out-dir {out_dir}: not writable")


#: the longest helix / hold the demo flies (its gust train covers GUST_FIRST_S + GUST_COUNT x
#: GUST_PERIOD_S = 1650 s) and the fastest setpoint rate (sim_vehicle's 400 Hz inner loop)
MAX_PHASE_S = 600.0
MAX_RATE_HZ = 400.0


def _check_args(args) -> None:
    """Every numeric flag and the vehicle, before the emulator starts (one line each; a
    negative --seed killed the emulator and then waited 20 s for its heartbeat, a 1e9 N gust
    made its physics NaN)."""
    from mavobs.config import check_seed
    from mavobs.model.params import load_vehicle
    from sim_vehicle.cli import MAX_GUST_WEIGHTS

    for name, top, unit in (("helix", MAX_PHASE_S, "s"), ("hold", MAX_PHASE_S, "s"),
                            ("rate", MAX_RATE_HZ, "Hz")):
        v = getattr(args, name)
        if not (math.isfinite(v) and 0 < v <= top):
            raise UserError(f"--{name} must be > 0 and <= {top:g} {unit}, got {v}")
    check_seed(args.seed)
    from mavobs.companion.session import SessionOptions
    lead = SessionOptions.gust_lead_s
    if args.gust > 0 and args.hold <= lead:
        raise UserError(f"--hold {args.hold:g}: the gust comes {lead:g} s into the hold, so a hold "
                        f"of {lead:g} s or less never meets it; give --hold above {lead:g} s "
                        "(or --gust 0 for none)")
    vehicle = load_vehicle(args.vehicle)
    limit = MAX_GUST_WEIGHTS * vehicle.hover_thrust_n
    if not (math.isfinite(args.gust) and 0 <= args.gust <= limit):
        raise UserError(f"--gust must be >= 0 N and at most {MAX_GUST_WEIGHTS:g} x the weight of vehicle "
                        f"{vehicle.name} = {limit:.4g} N (beyond, the vehicle model cannot fly it), "
                        f"got {args.gust:g}")


def gust_windows(first=GUST_FIRST_S, period=GUST_PERIOD_S, count=GUST_COUNT, dur=GUST_DURATION_S):
    return tuple((first + k * period, dur) for k in range(count))


def run(args) -> int:
    from mavobs.companion.plot import plot_run
    from mavobs.companion.report import fmt, summary_table
    from mavobs.companion.score import read_csv, score_run
    from mavobs.companion.session import SessionOptions
    from mavobs.companion.simproc import run_session_against_sim
    from mavobs.model import state as S

    _check_args(args)
    from mavobs.commands.replay import _check_plot_format, _check_writable
    _check_plot_format(args.plot or "demo.png")
    _check_out_dir(args.out_dir)
    truth = os.path.join(args.out_dir, "truth.csv")
    log = os.path.join(args.out_dir, "companion.csv")
    simlog = os.path.join(args.out_dir, "sim.log")
    plot = args.plot or os.path.join(args.out_dir, "demo.png")
    # checked before flying (they were tracebacks after the whole flight)
    for path in (truth, log, simlog):
        _check_writable("--out-dir", path)
    _check_writable("--plot", plot)
    windows = gust_windows()
    sim_args = ["--vehicle", args.vehicle, "--truth", truth, "--truth-rate", "100",
                "--seed", str(args.seed), "--stream-rate", "0"]
    sim_args += ["--lockstep"] if args.lockstep else []
    sim_args += ["--no-noise"] if args.no_noise else []
    if args.signing_key:
        from mavobs.mavlink.signing import load_key
        load_key(args.signing_key)        # a bad key file: one line before anything starts
        sim_args += ["--signing-key", args.signing_key]
    for g0, gd in windows:
        sim_args += ["--gust", f"0,0,{args.gust:g},{g0:g},{gd:g}"]
    opts = SessionOptions(
        url="", observer=args.observer, controller=args.controller, vehicle=args.vehicle,
        mission=f"helix@{args.helix:g}+gust@{args.hold:g}", rate_hz=args.rate, control=True,
        log=log, tlog=os.path.join(args.out_dir, "companion.tlog") if args.tlog else None,
        quiet=args.quiet, gust_n=args.gust, inputs=args.inputs, gust_windows=windows, heartbeat_timeout_s=20.0,
        signing_key=args.signing_key, require_signed=bool(args.signing_key),
        # in lock-step the emulator may pause up to its 1 s --lockstep-timeout waiting for a
        # setpoint (docs/lockstep.md rule 3): that pacing wait is not stale telemetry
        stale_s=LOCKSTEP_STALE_S if args.lockstep else SessionOptions.stale_s)
    t_wall = time.monotonic()
    print(f"mavobs demo: sim_vehicle ({'lock-step' if args.lockstep else 'real time'}, vehicle "
          f"{args.vehicle}) <-> companion {args.observer} + {args.controller} over UDP loopback")
    from mavobs.companion.session import Terminated, terminate_as_interrupt
    # SIGTERM / SIGHUP as Ctrl-C: the companion lands and disarms, the emulator is stopped;
    # exit 143 / 129
    with terminate_as_interrupt():
        try:
            session, result, code = run_session_against_sim(opts, sim_args, sim_log=simlog)
        except Terminated as exc:
            print(f"mavobs: terminated ({exc.name})", file=sys.stderr)
            return exc.exit_code
    wall = time.monotonic() - t_wall
    print(session.summary())
    if session.terminated:
        return 128 + session.term_signal
    gw = session._gust_window
    sc = score_run(log, truth, phases=result.phases, gust_window=gw)
    how = ("stopped by the demo when the flight ended" if code in (130, -2)
           else f"sim_vehicle exit {code}")
    rows = [("emulator", f"{how}, log {simlog}"),
            ("wall time", f"{wall:.1f} s"),
            ("tracking RMS m", "  ".join(f"{n} {fmt(v).strip()}" for n, v in zip("xyz", sc.track_rms)))]
    for name, v in sc.phase_track.items():
        rows.append((f"  {name}", "  ".join(f"{n} {fmt(x).strip()}" for n, x in zip("xyz", v))))
    rows.append(("estimate - truth RMS", "  ".join(
        f"{S.STATE_NAMES[i]} {fmt(sc.est_rms[i]).strip()}" for i in range(6))))
    rows.append(("", "  ".join(f"{S.STATE_NAMES[i]} {fmt(sc.est_rms[i]).strip()}" for i in range(6, 12))))
    if sc.gust:
        gd = sc.gust
        def num(v, spec):
            return format(v, spec) if v is not None and math.isfinite(v) else "-"
        rows.append(("gust", f"{args.gust:g} N down at t={gd['start_s']:.1f} s for {gd['duration_s']:g} s: "
                     f"z error before {num(gd['z_err_before_m'], '.3f')} m RMS, peak "
                     f"{num(gd['z_err_peak_m'], '+.3f')} m ({num(gd['t_peak_s'], '.2f')} s in), at the "
                     f"end {num(gd['z_err_end_m'], '+.3f')} m, after {num(gd['z_err_after_m'], '.3f')} m "
                     f"RMS; xy max {num(gd['xy_err_during_m'], '.3f')} m"))
    elif args.gust == 0:
        rows.append(("gust", "none (--gust 0)"))
    else:
        rows.append(("gust", "not met (see the events above)"))
    plot_run(plot, sc, read_csv(log), f"mavobs demo: {args.observer} + {args.controller}, vehicle "
             f"{args.vehicle}", gust_window=gw, phases=result.phases)
    rows.append(("plot", plot))
    print(summary_table("mavobs demo (scored against sim_vehicle's truth)", rows))
    if session.interrupted:
        # Ctrl-C: landed and disarmed; what was flown is scored above, nothing to judge
        return 130
    ok = bool(np.all(np.isfinite(sc.track_rms))) and float(np.max(sc.track_rms)) < 1.0
    if not ok:
        print("mavobs demo: tracking failed (RMS >= 1 m or no controlled samples)")
        return 1
    return result.exit_code
