"""``mavobs run``: the companion over a real MAVLink link (see mavobs.companion)."""

from __future__ import annotations

import argparse
import math

from mavobs.errors import UserError

DESCRIPTION = """\
Run an observer (and, with --arm, a controller) beside a MAVLink autopilot: ArduCopter in
GUIDED mode, PX4 in OFFBOARD (chosen from the autopilot's HEARTBEAT), or sim-vehicle. Without
--arm it only monitors: it never sends a setpoint, a mode change, an arm command or a parameter
write (only HEARTBEAT and telemetry requests).

examples:
  sim-vehicle &                       # real time, sends to udp 127.0.0.1:14550 like ArduPilot SITL
                                      # (with --lockstep, control mode paces it; a monitor does not)
  mavobs run --connect udpin:0.0.0.0:14550 --observer smo              # monitor
  mavobs run --connect udpin:0.0.0.0:14550 --observer hgo --controller backstepping \\
      --mission helix@20+gust@10 --arm --log run.csv
  mavobs run --connect /dev/ttyACM0 --baud 921600 --observer ekbf      # monitor a real autopilot
  sim-vehicle --autopilot px4 &       # PX4 SITL's ports: sends its offboard link to udp 14540
  mavobs run --connect udpin:127.0.0.1:14540 --observer smo --arm --mission hold   # PX4 OFFBOARD
"""


class NamesHelp(argparse.HelpFormatter):
    """Help texts may name {observers}, {controllers} and {vehicles}: the names, looked up
    only when the help is printed (the controllers' import compiles nothing but costs 0.3 s,
    which every other command would pay at start-up)."""

    def _get_help_string(self, action):
        text = super()._get_help_string(action) or ""
        if "{observers}" in text:
            from mavobs.observers import OBSERVERS
            text = text.replace("{observers}", ", ".join(OBSERVERS))
        if "{controllers}" in text:
            from mavobs.controllers import CONTROLLERS
            text = text.replace("{controllers}", ", ".join(CONTROLLERS))
        if "{vehicles}" in text:
            from mavobs.config import available
            text = text.replace("{vehicles}", ", ".join(available("vehicles")))
        return text


class NamesHelpFormatter(NamesHelp, argparse.RawDescriptionHelpFormatter):
    """:class:`NamesHelp` keeping the description's own line breaks (examples)."""


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="the companion: observer (+ controller with --arm) over a MAVLink link",
                       description=DESCRIPTION, formatter_class=NamesHelpFormatter)
    add_run_arguments(p)
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout at the end (the summary, outcome and "
                   "exit code, faults, events; units in the key names); everything else goes to "
                   "stderr")
    p.set_defaults(func=run)


def add_run_arguments(p, connect_required: bool = True) -> None:
    p.add_argument("--connect", required=connect_required, metavar="URL",
                   help="udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT or a serial device; "
                   "MAVSDK's udp://:14540, tcp://HOST:PORT, serial:///dev/X:BAUD and MAVProxy's "
                   "/dev/X,BAUD too")
    p.add_argument("--baud", type=int, default=115200, help="serial baud rate (default 115200)")
    p.add_argument("--observer", default="hgo", metavar="NAME",
                   help="observer: {observers} (default hgo)")
    p.add_argument("--observer-config", metavar="FILE", help="observer gains TOML")
    p.add_argument("--mask", help="measured channels: pose (angles, positions) or full "
                   "(default: the observer's own)")
    p.add_argument("--controller", default="backstepping", metavar="NAME",
                   help="controller, flown with --arm: {controllers} (default backstepping)")
    p.add_argument("--vehicle", default="ekbf_smc", metavar="NAME|FILE",
                   help="vehicle model (default ekbf_smc; must match the airframe)")
    p.add_argument("--gains", metavar="FILE", help="controller gains TOML (e.g. from mavobs tune)")
    p.add_argument("--mission", default="hold",
                   help="phases joined by '+', each SPEC[@SECONDS]: hold, helix, gust, p2p:X,Y,Z, "
                   "waypoints:FILE (default hold)")
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="setpoint rate (default 50)")
    p.add_argument("--telemetry-rate", type=float, metavar="HZ",
                   help="ATTITUDE/LOCAL_POSITION_NED/SERVO_OUTPUT_RAW rate to ask for "
                   "(default max(100, 2*rate))")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--monitor", action="store_true", help="observer only (the default)")
    g.add_argument("--arm", action="store_true",
                   help="control mode: arm, take off, fly the mission in the autopilot's offboard "
                   "mode (ArduCopter: GUIDED; PX4: OFFBOARD, entered once our setpoints stream), "
                   "land, disarm")
    p.add_argument("--nogps", action="store_true",
                   help="ArduCopter: use GUIDED_NOGPS instead of GUIDED (refused for PX4)")
    p.add_argument("--takeoff-alt", type=float, default=2.0, metavar="M", help="take-off altitude (default 2 m)")
    p.add_argument("--guid-timeout", type=float, default=1.0, metavar="S",
                   help="ArduCopter: GUID_TIMEOUT set while flying (restored on exit): how long the autopilot "
                   "holds our last setpoint if they stop before it levels the vehicle (default 1 s; "
                   "ArduCopter's own is 3 s; 0 leaves the autopilot's). PX4's own COM_OF_LOSS_T is left as it is")
    p.add_argument("--frame", choices=("auto", "plus", "x", "plus_ardupilot"), default=None,
                   help="rotor layout of SERVO_OUTPUT_RAW: auto reads FRAME_CLASS/FRAME_TYPE (the "
                   "default with --arm; monitor mode reads no parameter unless told: it then "
                   "uses the vehicle file's layout), x = ArduPilot QUAD X, plus_ardupilot = QUAD "
                   "PLUS, plus = the papers' (QUAD PLUSREV)")
    p.add_argument("--inputs", choices=("auto", "command", "servo"), default="auto",
                   help="observer inputs: controller commands, SERVO_OUTPUT_RAW, or auto (default)")
    p.add_argument("--thrust-expo", type=float, metavar="E",
                   help="MOT_THST_EXPO of the autopilot for SERVO_OUTPUT_RAW inputs (default: read "
                   "from the autopilot in control mode, else ArduCopter's default 0.65; "
                   "sim_vehicle publishes its MOT_THST_EXPO)")
    p.add_argument("--publish", choices=("none", "named", "debug"), default="none",
                   help="publish estimates as NAMED_VALUE_FLOAT or DEBUG_VECT (default none)")
    p.add_argument("--log", metavar="FILE.csv", help="CSV log of measurements, estimates, setpoints")
    p.add_argument("--tlog", metavar="FILE", help="record the link (both directions) as a tlog")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds of telemetry time")
    p.add_argument("--heartbeat-timeout", type=float, default=10.0, metavar="S",
                   help="wait this long for the link to open (a refused TCP connection or an absent "
                   "serial device is tried again meanwhile) and for the autopilot's HEARTBEAT "
                   "(default 10; 120 on a companion that boots with its autopilot)")
    p.add_argument("--arm-timeout", type=float, default=120.0, metavar="S",
                   help="control mode: wait this long for the autopilot to be ready to arm "
                   "(SYS_STATUS's pre-arm bit, EKF_STATUS_REPORT, its PreArm: texts shown as they "
                   "come) and try again while it refuses for a reason that clears by itself; a "
                   "refusal that needs a person (a safety switch, a failsafe, a calibration) ends "
                   "it at once (default 120: a real ArduCopter needs 20-45 s after boot)")
    p.add_argument("--stale-timeout", type=float, default=0.5, metavar="S",
                   help="telemetry older than this (wall) is reported stale while flying (default 0.5)")
    p.add_argument("--link-timeout", type=float, default=10.0, metavar="S",
                   help="nothing received for this long: the link is lost (default 10); a monitor "
                   "also gives up when only ATTITUDE has been missing this long, asked for again "
                   "meanwhile")
    p.add_argument("--max-track-error", type=float, default=1.0, metavar="M",
                   help="control mode: the vehicle (its measured position) farther than this "
                   "from the reference for 2 s in all within any 6 s of flight (not counting the "
                   "first 5 s after control starts or resumes) is control lost: a flight fault, "
                   "and we land (default 1 m; 0 never)")
    p.add_argument("--gust", type=float, default=6.0, metavar="N",
                   help="gust force along z during 'gust' phases (default 6 N, paper 1)")
    p.add_argument("--no-hover-refine", action="store_true", help="keep MOT_THST_HOVER fixed")
    p.add_argument("--no-rate-ff", action="store_true",
                   help="send no body-rate feed-forward (on a link loss the autopilot keeps "
                   "rotating by the last one until GUID_TIMEOUT: the one sent is bounded so that "
                   "this adds at most 5 deg of tilt; without it the vehicle holds the last "
                   "attitude, then levels)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing: sign everything sent with this key (32 raw bytes, or "
                   "a passphrase hashed with SHA-256 as MAVProxy does; timestamp kept in FILE.ts)")
    p.add_argument("--require-signed", action="store_true",
                   help="with --signing-key: ignore unsigned or badly signed telemetry (counted)")
    p.add_argument("--quiet", action="store_true", help="no live status line")


#: numeric options of `run`: name -> (low, high, what); each must be finite and in range
NUMERIC_RANGES = {
    "rate": (1.0, 1000.0, "Hz"),
    # MAV_CMD_SET_MESSAGE_INTERVAL is in microseconds: ArduPilot and sim_vehicle go to 1 kHz
    "telemetry_rate": (1.0, 1000.0, "Hz"),
    "takeoff_alt": (0.5, 100.0, "m"),
    "heartbeat_timeout": (0.1, 3600.0, "s"),
    "arm_timeout": (0.0, 3600.0, "s"),
    "stale_timeout": (0.01, 60.0, "s"),
    "link_timeout": (0.1, 3600.0, "s"),
    "max_track_error": (0.0, 1000.0, "m"),
    "duration": (0.001, 1e6, "s"),
    "gust": (0.0, 100.0, "N"),
}


def _check_numbers(args) -> None:
    """Every numeric option finite and in its range, one line otherwise (they were taken as
    given and failed only mid-flight: --telemetry-rate nan crashed at landing)."""
    for name, (lo, hi, unit) in NUMERIC_RANGES.items():
        v = getattr(args, name, None)
        if v is None:
            continue
        if not (math.isfinite(v) and lo <= v <= hi):
            raise UserError(f"--{name.replace('_', '-')} must be a number in {lo:g}..{hi:g} {unit}, got {v}")
    baud = getattr(args, "baud", None)
    if baud is not None and not 0 < baud <= 100_000_000:
        raise UserError(f"--baud must be > 0, got {baud}")


def options_from_args(args):
    from mavobs.companion.session import SessionOptions

    _check_numbers(args)
    from mavobs.commands.replay import check_distinct
    check_distinct([], [(o, p) for o, p in (("--log", args.log), ("--tlog", args.tlog)) if p])
    if args.thrust_expo is not None and not 0.0 <= args.thrust_expo <= 1.0:
        raise UserError(f"--thrust-expo must be in 0..1, got {args.thrust_expo}")
    if not (math.isfinite(args.guid_timeout) and (args.guid_timeout == 0 or 0.1 <= args.guid_timeout <= 5.0)):
        raise UserError(f"--guid-timeout must be 0 (leave it) or 0.1..5 s (ArduCopter's range), "
                        f"got {args.guid_timeout}")
    return SessionOptions(
        url=args.connect, baud=args.baud, observer=args.observer, controller=args.controller,
        vehicle=args.vehicle, gains=args.gains, observer_config=args.observer_config,
        mask=args.mask, mission=args.mission, rate_hz=args.rate, telemetry_hz=args.telemetry_rate,
        control=bool(args.arm), log=args.log, tlog=args.tlog, duration_s=args.duration,
        takeoff_alt_m=args.takeoff_alt, nogps=args.nogps, inputs=args.inputs,
        publish=args.publish, heartbeat_timeout_s=args.heartbeat_timeout,
        arm_timeout_s=args.arm_timeout,
        stale_s=args.stale_timeout, link_timeout_s=args.link_timeout, quiet=args.quiet,
        gust_n=args.gust, hover_refine=not args.no_hover_refine, thrust_expo=args.thrust_expo,
        signing_key=args.signing_key, require_signed=args.require_signed,
        rate_ff=not args.no_rate_ff, frame=args.frame,
        guid_timeout_s=args.guid_timeout or None, max_track_error_m=args.max_track_error,
    )


def run(args) -> int:
    import sys

    from mavobs.companion import summary
    from mavobs.companion.report import Console
    from mavobs.companion.session import Session, Terminated, terminate_as_interrupt
    from mavobs.errors import UserError

    as_json = bool(getattr(args, "json", False))
    human = sys.stderr if as_json else sys.stdout    # --json: stdout holds the document alone
    session = None
    try:
        opts = options_from_args(args)
        flight_only = [o for o, given in (("--mission", args.mission != "hold"), ("--gains", args.gains),
                                          ("--controller", args.controller != "backstepping")) if given]
        if flight_only and not args.arm and not args.quiet:
            print(f"mavobs: note: monitor mode (no --arm): the observer only watches, nothing is "
                  f"flown, so {' and '.join(flight_only)} {'has' if len(flight_only) == 1 else 'have'} "
                  "no effect", file=human, flush=True)
        session = Session(opts, console=Console(stream=human, quiet=opts.quiet))
    except UserError as exc:
        if as_json:
            summary.emit({"command": "run", "exit_code": exc.exit_code,
                          "outcome": summary.outcome(exc.exit_code), "error": str(exc)})
        raise
    # SIGTERM (kill, timeout, systemd stop) and SIGHUP (terminal closed) as Ctrl-C: land,
    # disarm, restore, then exit 143 / 129
    with terminate_as_interrupt():
        try:
            result = session.run()
        except Terminated as exc:
            print(f"mavobs: terminated ({exc.name})", file=sys.stderr)   # before anything flew
            if as_json:
                summary.emit(summary.run_doc(session, exc.exit_code, f"terminated ({exc.name})"))
            return exc.exit_code
        except UserError as exc:
            # a session that ends on an error (the link lost, mid-flight or while monitoring)
            # still prints what it measured; the error itself is the last line
            if session.loop is not None and session.loop.stats.measurements:
                print(summary.run_table(session), file=human, flush=True)
            if as_json:
                summary.emit(summary.run_doc(session, exc.exit_code, str(exc)))
            raise
        print(summary.run_table(session), file=human, flush=True)
    if as_json:
        summary.emit(summary.run_doc(session, result.exit_code))
    return result.exit_code
