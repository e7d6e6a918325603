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
#: the train covers this much autopilot time (GUST_FIRST_S + GUST_COUNT x GUST_PERIOD_S)
GUST_SPAN_S = GUST_FIRST_S + GUST_COUNT * GUST_PERIOD_S
#: autopilot seconds from the end of the gust phase (the mission's end) to the vehicle on the
#: ground and disarmed, with margin: the next gust of the train must not come before
LANDING_S = 20.0

DESCRIPTION = """\
Fly the whole chain on your machine in under a minute: sim_vehicle (an ArduCopter-like
emulator) in a subprocess, the companion (observer + controller) against it over UDP loopback,
take-off -> helix (paper 3) -> hold under a 6 N gust (paper 1) -> land. Prints tracking and
estimation errors against the emulator's truth and writes a PNG plot.

With --autopilot ardupilot-json BINARY the autopilot is the real ArduCopter firmware (an
ArduPilot SITL build) flying the same quadrotor: sim-vehicle --physics json serves it the
physics over ArduPilot's JSON interface and keeps the truth; the firmware runs in OUT_DIR/
firmware, its defaults file (Tools/autotest/default_params/copter.parm) is found in the
ArduPilot tree the binary lies in (or --defaults FILE). It needs about 40 s of its own time
before it can arm (docs/json_backend.md).

examples:
  mavobs demo
  mavobs demo --observer smo --controller smc --plot smo_smc.png
  mavobs demo --autopilot ardupilot-json ~/ardupilot/build/sitl/bin/arducopter
"""


def add_parser(sub) -> None:
    from mavobs.commands.run import NamesHelpFormatter

    p = sub.add_parser("demo", help="sim_vehicle + companion end to end: helix, gust, plot",
                       description=DESCRIPTION, formatter_class=NamesHelpFormatter)
    p.add_argument("--observer", default="hgo", metavar="NAME",
                   help="observer: {observers} (default hgo)")
    p.add_argument("--controller", default="backstepping", metavar="NAME",
                   help="controller: {controllers} (default backstepping)")
    p.add_argument("--vehicle", default="ekbf_smc", help="vehicle for both the emulator and the companion")
    g = p.add_mutually_exclusive_group()
    # default None (= lock-step for the emulator): refused with the firmware, which sets its pace
    g.add_argument("--lockstep", dest="lockstep", action="store_true", default=None,
                   help="emulator in lock-step with the companion, faster than real time (default)")
    g.add_argument("--realtime", dest="lockstep", action="store_false",
                   help="emulator in real time (its ArduCopter-like 42 s EKF warm-up before arming then takes 42 s)")
    a = p.add_argument_group("the real firmware (--autopilot ardupilot-json)")
    a.add_argument("--autopilot", choices=AUTOPILOTS, default="emulator",
                   help="emulator: sim_vehicle's ArduCopter-like emulator (default); ardupilot-json: the "
                   "ArduCopter SITL binary given, its physics from sim-vehicle --physics json")
    a.add_argument("binary", nargs="?", metavar="ARDUCOPTER_BINARY",
                   help="with --autopilot ardupilot-json: ArduPilot's build/sitl/bin/arducopter")
    a.add_argument("--defaults", metavar="FILE",
                   help="the firmware's defaults file (default: Tools/autotest/default_params/copter.parm "
                   "of the ArduPilot tree the binary lies in)")
    a.add_argument("--speedup", type=float, default=None, metavar="N",
                   help=f"the firmware's --speedup, 0 < N <= {MAX_SPEEDUP:g} (default 1: real time)")
    a.add_argument("--instance", type=int, default=None, metavar="I",
                   help="the firmware's -I: MAVLink on tcp 5760+10*I, physics on udp 9002+10*I (default 0)")
    a.add_argument("--frame", choices=FIRMWARE_FRAMES, default=None,
                   help="the plant's rotor layout: plus_ardupilot = FRAME_TYPE 0, copter.parm's (default); "
                   "x = FRAME_TYPE 1 (set it in the defaults file)")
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
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout at the end (scores against the truth, "
                   "the companion's summary, outcome and exit code, faults, events; units in the "
                   "key names); everything else goes to stderr")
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


AUTOPILOTS = ("emulator", "ardupilot-json")
FIRMWARE_FRAMES = ("plus_ardupilot", "x")
#: the fastest --speedup offered: the firmware then asks 1200 x N physics steps per wall second
#: of sim-vehicle --physics json, which makes about 4,400 beside it on a 2-core machine
MAX_SPEEDUP = 3.0
#: the highest -I (SITL's ports stay below 65536 and apart from the emulator's defaults)
MAX_INSTANCE = 255


#: the longest helix / hold the demo flies (its gust train covers GUST_FIRST_S + GUST_COUNT x
#: GUST_PERIOD_S = 1650 s) and the fastest setpoint rate (sim_vehicle's 400 Hz inner loop)
MAX_PHASE_S = 600.0
MAX_RATE_HZ = 400.0


def _check_args(args) -> None:
    """Every numeric flag and the vehicle, before the emulator starts (one line each; a
    negative --seed killed the emulator and then waited 20 s for its heartbeat, a 1e9 N gust
    made its physics NaN)."""
    from mavobs.config import check_seed
    from mavobs.controllers import CONTROLLERS
    from mavobs.model.params import load_vehicle
    from mavobs.observers import observer_class
    from sim_vehicle.cli import MAX_GUST_WEIGHTS

    observer_class(args.observer)            # unknown names: one line, before anything is said
    if args.controller not in CONTROLLERS:
        raise UserError(f"unknown controller '{args.controller}': choose one of "
                        f"{', '.join(CONTROLLERS)}")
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


_FIRMWARE_ONLY = (("binary", "ARDUCOPTER_BINARY"), ("defaults", "--defaults"), ("speedup", "--speedup"),
                  ("instance", "--instance"), ("frame", "--frame"))


def _check_autopilot(args) -> None:
    """The flags of the one autopilot chosen, and for the firmware its binary, before anything
    starts (one line each)."""
    if args.autopilot == "emulator":
        for name, flag in _FIRMWARE_ONLY:
            v = getattr(args, name, None)
            if v is not None:
                hint = (f" (mavobs demo --autopilot ardupilot-json {v})" if name == "binary" else "")
                raise UserError(f"{flag if name != 'binary' else v}: for --autopilot ardupilot-json "
                                f"(the real firmware) only{hint}")
        return
    for flag, on in (("--lockstep/--realtime", args.lockstep is not None),
                     ("--no-noise", args.no_noise), ("--signing-key", bool(args.signing_key))):
        if on:
            why = {"--no-noise": "the firmware adds its own sensor noise (SIM_ACC_RND, SIM_GYR_RND...)",
                   "--signing-key": "set signing up on the firmware itself (MAVProxy: signing setup)",
                   }.get(flag, "the firmware's --speedup sets the pace")
            raise UserError(f"{flag} is the emulator's: {why}")
    from mavobs.companion import firmware
    args.binary = firmware.check_binary(args.binary)
    args.speedup = 1.0 if args.speedup is None else args.speedup
    if not (math.isfinite(args.speedup) and 0 < args.speedup <= MAX_SPEEDUP):
        raise UserError(f"--speedup must be > 0 and <= {MAX_SPEEDUP:g}, got {args.speedup:g}")
    args.instance = 0 if args.instance is None else args.instance
    if not 0 <= args.instance <= MAX_INSTANCE:
        raise UserError(f"--instance must be 0..{MAX_INSTANCE}, got {args.instance}")
    args.frame = args.frame or "plus_ardupilot"
    args.defaults = firmware.resolve_defaults(args.binary, args.defaults)


def gust_windows(first=GUST_FIRST_S, period=GUST_PERIOD_S, count=GUST_COUNT, dur=GUST_DURATION_S):
    return tuple((first + k * period, dur) for k in range(count))


def demo_gusts(hold_s: float, lead_s: float) -> tuple:
    """The train of gusts for a gust hold of ``hold_s`` that meets one ``lead_s`` in: each
    lasts GUST_DURATION_S but at most to the end of the hold, and the next comes no sooner
    than the landing is over, so the landing never flies in a gust."""
    dur = min(GUST_DURATION_S, hold_s - lead_s)
    period = max(GUST_PERIOD_S, hold_s - lead_s + LANDING_S)
    count = max(1, math.ceil((GUST_SPAN_S - GUST_FIRST_S) / period))
    return gust_windows(period=period, count=count, dur=dur)


def _firmware_text(code, session) -> str:
    """The firmware's end in words: SIGTERM (-15) or SIGKILL (-9) are the demo's stop."""
    from mavobs.companion.firmware import exit_words
    if code is None:
        return "not started"
    if code in (-15, -9, 143, 0):
        return ("stopped by the demo after the interruption, once landed" if session.interrupted
                else "stopped by the demo when the flight ended")
    return exit_words(code)


def _emulator_text(code, session) -> str:
    if code is None:
        return "not started"
    if code in (130, -2):
        return ("stopped by the demo after the interruption (Ctrl-C), once landed"
                if session.interrupted else "stopped by the demo when the flight ended")
    return f"sim_vehicle exit {code}"


def _gust_not_met(args, session, result) -> str:
    """Why there is no gust response to show, in the words of what happened."""
    if args.gust == 0:
        return "none (--gust 0)"
    reached = any(name == "gust" for name, _ in result.phases)
    if session.interrupted and not reached:
        return "not flown: interrupted (Ctrl-C) before the gust phase"
    if session.interrupted:
        return "not flown: interrupted (Ctrl-C) before the gust came"
    if session.taken_over:
        return f"not flown: taken over ({session.taken_over})"
    if session.flight_faults:
        return f"not flown: the flight ended first ({session.flight_faults[0]})"
    return "not met: no controlled sample while it blew (see the events above)"


def _num(v, spec) -> str:
    return format(v, spec) if v is not None and math.isfinite(v) else "-"


def run(args) -> int:
    from mavobs.companion import summary

    as_json = bool(args.json)
    try:
        return _run(args, sys.stderr if as_json else sys.stdout)
    except UserError as exc:
        if as_json:
            s = getattr(exc, "session", None)
            doc = (summary.run_doc(s, exc.exit_code, str(exc)) if s is not None else
                   {"exit_code": exc.exit_code, "outcome": summary.outcome(exc.exit_code),
                    "error": str(exc)})
            doc["command"] = "demo"
            summary.emit(doc)
        raise
    except KeyboardInterrupt:
        # Ctrl-C before the flight (while the kernels compile): nothing flew
        if as_json:
            summary.emit({"command": "demo", "exit_code": 130, "outcome": summary.outcome(130),
                          "error": "interrupted before the flight"})
        raise


def _run(args, out) -> int:
    from mavobs.companion import summary
    from mavobs.companion.plot import plot_run
    from mavobs.companion.report import Console
    from mavobs.companion.score import read_csv, score_run
    from mavobs.companion.session import SessionOptions
    from mavobs.companion.simproc import run_session_against_sim

    def say(text: str) -> None:
        print(f"mavobs demo: {text}", file=out, flush=True)

    _check_autopilot(args)
    real = args.autopilot == "ardupilot-json"
    if not real and args.lockstep is None:
        args.lockstep = True
    _check_args(args)
    from mavobs.commands.replay import _check_plot_format, _check_writable
    _check_plot_format(args.plot or "demo.png")
    _check_out_dir(args.out_dir)
    truth = os.path.join(args.out_dir, "truth.csv")
    log = os.path.join(args.out_dir, "companion.csv")
    simlog = os.path.join(args.out_dir, "physics.log" if real else "sim.log")
    fwlog = os.path.join(args.out_dir, "firmware.log")
    plot = args.plot or os.path.join(args.out_dir, "demo.png")
    # checked before flying (they were tracebacks after the whole flight)
    for path in (truth, log, simlog) + ((fwlog,) if real else ()):
        _check_writable("--out-dir", path)
    _check_writable("--plot", plot)
    lead = SessionOptions.gust_lead_s
    # with --gust 0 too (a train of 0 N gusts: the gust phase is aligned as ever); a hold
    # of the lead or less is refused above unless --gust 0
    windows = demo_gusts(args.hold, lead) if args.hold > lead else gust_windows()
    sim_args = ["--vehicle", args.vehicle, "--truth", truth, "--truth-rate", "100",
                "--seed", str(args.seed)]
    if real:
        # the firmware connects only once the companion has (SITL's SERIAL0 waits): the
        # backend's own 60 s wait for it would count our kernels' compiling
        sim_args += ["--frame", args.frame, "--json-wait", "900"]
    else:
        sim_args += ["--stream-rate", "0"]
    sim_args += ["--lockstep"] if args.lockstep else []
    sim_args += ["--no-noise"] if args.no_noise else []
    if args.signing_key:
        from mavobs.mavlink.signing import load_key
        load_key(args.signing_key)        # a bad key file: one line before anything starts
        sim_args += ["--signing-key", args.signing_key]
    for g0, gd in windows:
        sim_args += ["--gust", f"0,0,{args.gust:g},{g0:g},{gd:g}"]
    fw = _firmware(args, fwlog) if real else None
    opts = SessionOptions(
        url="", observer=args.observer, controller=args.controller, vehicle=args.vehicle,
        mission=f"helix@{args.helix:g}+gust@{args.hold:g}", rate_hz=args.rate, control=True,
        log=log, tlog=os.path.join(args.out_dir, "companion.tlog") if args.tlog else None,
        quiet=args.quiet, gust_n=args.gust, inputs=args.inputs, gust_windows=windows,
        # counted from the emulator's "ready" (its kernels compiled or loaded, its link up), so
        # compiling is never in it: simproc.start_beside waits for that without a deadline
        heartbeat_timeout_s=20.0,
        # the firmware's ~41 s of its own time before it can arm, in wall seconds at its --speedup
        arm_timeout_s=SessionOptions.arm_timeout_s / min(1.0, args.speedup) if real else SessionOptions.arm_timeout_s,
        signing_key=args.signing_key, require_signed=bool(args.signing_key),
        # in lock-step the emulator may pause up to its 1 s --lockstep-timeout waiting for a
        # setpoint (docs/lockstep.md rule 3): that pacing wait is not stale telemetry
        stale_s=LOCKSTEP_STALE_S if args.lockstep else SessionOptions.stale_s)
    t_wall = time.monotonic()
    if real:
        banner = (f"ArduCopter SITL {args.binary} (--speedup {args.speedup:g}, -I {args.instance}, in "
                  f"{fw.workdir}) flying sim-vehicle --physics json (vehicle {args.vehicle}, frame "
                  f"{args.frame}) <-> companion {args.observer} + {args.controller} over {fw.url}")
    else:
        banner = (f"sim_vehicle ({'lock-step' if args.lockstep else 'real time'}, vehicle "
                  f"{args.vehicle}) <-> companion {args.observer} + {args.controller} over UDP loopback")
    from mavobs.companion.session import Terminated, terminate_as_interrupt
    info: dict = {}
    # SIGTERM / SIGHUP as Ctrl-C: the companion lands and disarms, the emulator is stopped;
    # exit 143 / 129
    with terminate_as_interrupt():
        try:
            console = Console(stream=out, quiet=args.quiet)
            if real:
                from mavobs.companion.firmware import run_session_against_firmware
                session, result = run_session_against_firmware(
                    opts, fw, sim_args, simlog, console=console, say=say,
                    before_start=lambda: say(banner), info=info)
                code = info.get("backend_exit")
            else:
                session, result, code = run_session_against_sim(
                    opts, sim_args, sim_log=simlog, console=console, say=say,
                    before_start=lambda: say(banner), info=info)
        except Terminated as exc:
            print(f"mavobs: terminated ({exc.name})", file=sys.stderr)
            if args.json:
                summary.emit({"command": "demo", "exit_code": exc.exit_code,
                              "outcome": summary.outcome(exc.exit_code),
                              "error": f"terminated ({exc.name})"})
            return exc.exit_code
        except UserError as exc:
            s = getattr(exc, "session", None)
            if s is not None and s.loop is not None and s.loop.stats.measurements:
                print(summary.run_table(s), file=out, flush=True)    # what was flown; then the error
            raise
    wall = time.monotonic() - t_wall
    print(summary.run_table(session), file=out, flush=True)
    companion = summary.run_doc(session, result.exit_code)
    if session.terminated:
        rc = 128 + session.term_signal
        if args.json:
            summary.emit(_doc(args, rc, companion, info, wall, code, simlog, None, None, None))
        return rc
    gw = session._gust_window
    sc = score_run(log, truth, phases=result.phases, gust_window=gw)
    if real:
        rows = [("firmware", "", f"{_firmware_text(info.get('firmware_exit'), session)}, log {fwlog}"),
                ("physics", "", f"sim-vehicle --physics json: {_emulator_text(code, session)}, log {simlog}")]
        if "startup_s" in info:
            rows.append(("start-up", "s", f"{info['startup_s']:.1f} (until the firmware served MAVLink)"))
    else:
        rows = [("emulator", "", f"{_emulator_text(code, session)}, log {simlog}")]
    if "startup_s" in info and not real:
        rows.append(("start-up", "s", f"{info['startup_s']:.1f} (kernels "
                     + ("compiled: the first run" if info.get("kernels_compiled") else "loaded from the cache")
                     + ")"))
    rows += [("wall time", "s", f"{wall:.1f}"),
             ("tracking RMS", "m", summary.words(sc.track_rms, "xyz"))]
    for name, v in sc.phase_track.items():
        rows.append((f"  {name}", "m", summary.words(v, "xyz")))
    rows += summary.state_rows("estimate - truth RMS", sc.est_rms)
    ap_err = autopilot_position_error(read_csv(log), sc)
    if ap_err is not None:
        rows.append(("autopilot pos - truth", "m", f"{ap_err[0]:.3f} RMS, {ap_err[1]:.3f} max (its "
                     "LOCAL_POSITION_NED while controlled)"))
    gust_text = None
    if sc.gust and args.gust > 0:
        gd = sc.gust
        cut = (f" (cut to end with the --hold of {args.hold:g} s: the landing flies without it)"
               if gd["duration_s"] < GUST_DURATION_S else "")
        rows.append(("gust", "", f"{args.gust:g} N down at t={gd['start_s']:.1f} s for "
                     f"{gd['duration_s']:g} s{cut}"))
        rows.append(("  z error", "m", f"before {_num(gd['z_err_before_m'], '.3f')} RMS, peak "
                     f"{_num(gd['z_err_peak_m'], '+.3f')} ({_num(gd['t_peak_s'], '.2f')} s in), at "
                     f"the end {_num(gd['z_err_end_m'], '+.3f')}, after "
                     f"{_num(gd['z_err_after_m'], '.3f')} RMS"))
        rows.append(("  xy error", "m", f"max {_num(gd['xy_err_during_m'], '.3f')} while it blew"))
    else:
        gust_text = _gust_not_met(args, session, result)
        rows.append(("gust", "", gust_text))
    plot_run(plot, sc, read_csv(log), f"mavobs demo: {args.observer} + {args.controller}, vehicle "
             f"{args.vehicle}", gust_window=gw, phases=result.phases)
    rows.append(("plot", "", plot))
    print(summary.table("mavobs demo (scored against sim_vehicle's truth)", rows), file=out, flush=True)
    if session.interrupted:
        # Ctrl-C: landed and disarmed; what was flown is scored above, nothing to judge
        rc = 130
    else:
        ok = bool(np.all(np.isfinite(sc.track_rms))) and float(np.max(sc.track_rms)) < 1.0
        rc = result.exit_code
        if not ok:
            print("mavobs demo: tracking failed (RMS >= 1 m or no controlled samples)", file=out, flush=True)
            rc = 1
    if args.json:
        summary.emit(_doc(args, rc, companion, info, wall, code, simlog, sc, gust_text, plot, ap_err))
    return rc


def _firmware(args, fwlog):
    """The firmware process (not started) in OUT_DIR/firmware: SITL writes eeprom.bin, logs/
    and terrain/ in its working directory. --frame x adds FRAME_TYPE 1 to the defaults (SITL
    reads a comma-separated list, the later file winning)."""
    from mavobs.companion.firmware import FirmwareProcess
    workdir = os.path.join(args.out_dir, "firmware")
    try:
        os.makedirs(workdir, exist_ok=True)
        defaults = args.defaults
        if args.frame == "x":
            extra = os.path.join(workdir, "frame_x.parm")
            with open(extra, "w") as f:
                f.write("FRAME_CLASS 1\nFRAME_TYPE 1\n")
            defaults = f"{defaults},{os.path.abspath(extra)}"
    except OSError as exc:
        raise UserError(f"--out-dir {args.out_dir}: cannot write the firmware's folder {workdir} "
                        f"({exc.strerror or exc})") from None
    return FirmwareProcess(args.binary, defaults, os.path.abspath(workdir), fwlog, instance=args.instance,
                           speedup=args.speedup)


def autopilot_position_error(log: dict, sc):
    """(RMS, max) m of the autopilot's own position (the companion log's measured y_x, y_y,
    y_z: LOCAL_POSITION_NED in the model frame) against the truth, over the controlled rows;
    None without those columns or rows."""
    from mavobs.model import state as S
    cols = ("y_x", "y_y", "y_z")
    if not all(c in log for c in cols) or not sc.controlled.any():
        return None
    y = np.column_stack([log[c] for c in cols])
    d = np.linalg.norm(y - sc.truth[:, S.POS], axis=1)[sc.controlled]
    d = d[np.isfinite(d)]
    if d.size == 0:
        return None
    return float(np.sqrt(np.mean(d * d))), float(np.max(d))


def _doc(args, rc, companion, info, wall, code, simlog, sc, gust_text, plot, ap_err=None) -> dict:
    """The demo's JSON document (mavobs.companion.summary: units in the key names)."""
    from mavobs.companion import summary

    doc = {"command": "demo", "exit_code": rc, "outcome": summary.outcome(rc),
           "observer": args.observer, "controller": args.controller, "vehicle": args.vehicle,
           "mission": companion.get("mission"), "lockstep": bool(args.lockstep), "seed": args.seed,
           "wall_s": wall,
           "autopilot": args.autopilot,
           "emulator": {"exit_code": code, "log": simlog, "startup_s": info.get("startup_s"),
                        "kernels_compiled": info.get("kernels_compiled")},
           "files": {"out_dir": args.out_dir, "plot": plot}}
    if args.autopilot == "ardupilot-json":
        doc["firmware"] = {"binary": args.binary, "defaults": args.defaults, "speedup": args.speedup,
                           "instance": args.instance, "frame": args.frame,
                           "exit_code": info.get("firmware_exit"),
                           "log": os.path.join(args.out_dir, "firmware.log")}
    if ap_err is not None:
        doc["autopilot_position_error_m"] = {"rms": ap_err[0], "max": ap_err[1]}
    if sc is not None:
        doc["scored_against"] = "sim_vehicle's truth (the companion's own figures, against the autopilot's estimate, are under 'companion')"
        doc["tracking_rms_m"] = summary.xyz(sc.track_rms)
        doc["phase_tracking_rms_m"] = {n: summary.xyz(v) for n, v in sc.phase_track.items()}
        doc["estimate_rms"] = summary.per_state(sc.est_rms)
        g = {"force_n": args.gust, "direction": "down"}
        if gust_text is None:
            gd = sc.gust
            g.update({"met": True, "start_s": gd["start_s"], "duration_s": gd["duration_s"],
                      "z_err_before_rms_m": gd["z_err_before_m"], "z_err_peak_m": gd["z_err_peak_m"],
                      "t_peak_s": gd["t_peak_s"], "z_err_end_m": gd["z_err_end_m"],
                      "z_err_after_rms_m": gd["z_err_after_m"], "xy_err_max_m": gd["xy_err_during_m"]})
        else:
            g.update({"met": False, "why": gust_text})
        doc["gust"] = g
    doc["companion"] = companion
    doc["faults"] = companion.get("faults", [])
    doc["events"] = companion.get("events", [])
    return doc
