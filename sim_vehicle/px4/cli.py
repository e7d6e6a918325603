"""``sim-vehicle --autopilot px4``: the options of the PX4 personality and its start.

Ports as PX4 SITL's px4-rc.mavlink sets them for instance N (``px4 -i N``): the offboard/API
link ("onboard" mode) binds udp 14580+N and sends to 14540+N (where MAVSDK, MAVROS and
``mavobs run --connect udpin:127.0.0.1:14540`` listen), the ground-station link ("normal"
mode) binds 18570+N and sends to 14550. All on 127.0.0.1. Each port can be given (0 = any
free local port; ``--gcs-port 0``: no ground-station link), so tests run in parallel.
"""

from __future__ import annotations

import argparse
import math

from mavobs.errors import UserError

#: PX4 SITL's origin (PX4_HOME_LAT/LON/ALT defaults: Zurich), used unless --home is given
PX4_HOME = (47.397742, 8.545594, 488.0)
#: the ArduCopter personality's --home default (cli.py), which means "not given" here
ARDUPILOT_HOME_DEFAULT = "-35.363261,149.165230,584"
OFFBOARD_LOCAL, OFFBOARD_REMOTE, GCS_LOCAL, GCS_REMOTE = 14580, 14540, 18570, 14550
HOST = "127.0.0.1"


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--autopilot", choices=("arducopter", "px4"), default="arducopter",
                   help="the autopilot it emulates: arducopter (ArduCopter 4.x, default) or px4 (PX4 1.16: "
                   "its HEARTBEAT, modes, OFFBOARD, streams, parameters and SITL ports; see the PX4 options)")
    g = p.add_argument_group("PX4 personality (--autopilot px4; ports as PX4 SITL instance N)")
    g.add_argument("--px4-instance", type=int, default=0, metavar="N",
                   help="PX4 SITL instance: the default ports below are offset by N (default 0)")
    g.add_argument("--offboard-port", type=int, default=None, metavar="PORT",
                   help="offboard/API link: send to 127.0.0.1:PORT (default 14540+N; MAVSDK's and mavobs's "
                   "udpin:127.0.0.1:14540)")
    g.add_argument("--offboard-local-port", type=int, default=None, metavar="PORT",
                   help="offboard/API link: bind 127.0.0.1:PORT (default 14580+N; 0: any free port)")
    g.add_argument("--gcs-port", type=int, default=None, metavar="PORT",
                   help="ground-station link: send to 127.0.0.1:PORT (default 14550; 0: no ground-station link)")
    g.add_argument("--gcs-local-port", type=int, default=None, metavar="PORT",
                   help="ground-station link: bind 127.0.0.1:PORT (default 18570+N; 0: any free port)")


#: ArduCopter-only options refused with --autopilot px4 (they would silently do nothing)
_NOT_PX4 = (("serial", "--serial"), ("signing_key", "--signing-key"),
            ("crash", "--crash"), ("msg_order", "--msg-order"), ("cycle_jitter_ms", "--cycle-jitter-ms"),
            ("ekf_align", "--ekf-align"))


def _check(args) -> None:
    for attr, opt in _NOT_PX4:
        v = getattr(args, attr, None)
        if v not in (None, False, [], 0.0) or (attr == "crash" and v is not None):
            raise UserError(f"{opt} is an option of the ArduCopter personality, not of --autopilot px4")
    for attr, opt in (("ekf_reset", "--ekf-reset"), ("prearm_fail", "--prearm-fail"), ("blackout", "--blackout"),
                      ("listen", "--listen")):
        if getattr(args, attr, None):
            raise UserError(f"{opt} is an option of the ArduCopter personality, not of --autopilot px4")
    if args.out:
        raise UserError("--out: with --autopilot px4 the links are PX4 SITL's (--offboard-port, --gcs-port, ...)")
    if args.physics != "internal":
        raise UserError("--physics json flies ArduPilot's firmware; --autopilot px4 is the internal autopilot")
    for name in ("loss", "delay", "jitter", "duplicate", "reorder", "corrupt"):
        if getattr(args, name, 0.0):
            raise UserError(f"--{name}: link faults are not available with --autopilot px4")
    if not 0 <= args.px4_instance <= 100:
        raise UserError(f"--px4-instance {args.px4_instance}: choose 0..100")
    for opt in ("offboard_port", "offboard_local_port", "gcs_port", "gcs_local_port"):
        v = getattr(args, opt)
        if v is not None and not 0 <= v <= 65535:
            raise UserError(f"--{opt.replace('_', '-')} {v}: choose 0..65535")
    if args.offboard_port == 0:
        raise UserError("--offboard-port 0: the offboard/API link needs a port to send to")


def ports(args) -> tuple[int, int, int, int]:
    """(offboard local, offboard remote, gcs local, gcs remote); gcs remote 0: no GCS link."""
    n = args.px4_instance
    pick = (lambda v, d: d if v is None else v)
    return (pick(args.offboard_local_port, OFFBOARD_LOCAL + n), pick(args.offboard_port, OFFBOARD_REMOTE + n),
            pick(args.gcs_local_port, GCS_LOCAL + n), pick(args.gcs_port, GCS_REMOTE))


def build(args):
    """The PX4 vehicle from parsed args (UserError with one clear line for bad input)."""
    from mavobs.config import check_seed
    from mavobs.model.disturbances import Wind
    from mavobs.model.params import load_vehicle
    from sim_vehicle import cli as C
    from sim_vehicle.links import LinkError, TlogWriter, UdpLink
    from sim_vehicle.params import check_simulable
    from sim_vehicle.px4.estimator import PX4_WARMUP_S
    from sim_vehicle.px4.streams import LinkStreams
    from sim_vehicle.px4.vehicle import Px4Config, Px4Vehicle
    from sim_vehicle.truth import TruthWriter

    _check(args)
    if not 1 <= args.sysid <= 250:
        raise UserError(f"--sysid {args.sysid}: choose 1..250 (PX4's MAV_SYS_ID)")
    check_seed(args.seed)
    if not (math.isfinite(args.speedup) and args.speedup > 0):
        raise UserError(f"--speedup {args.speedup}: must be > 0")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UserError(f"--duration {args.duration}: must be > 0")
    if not (math.isfinite(args.lockstep_timeout) and args.lockstep_timeout > 0):
        raise UserError(f"--lockstep-timeout {args.lockstep_timeout}: must be > 0")
    if not (math.isfinite(args.lockstep_start_wait) and args.lockstep_start_wait >= 0):
        raise UserError(f"--lockstep-start-wait {args.lockstep_start_wait}: must be >= 0")
    if args.physics_hz < 500 or 1_000_000 % args.physics_hz:
        raise UserError(f"--physics-hz {args.physics_hz}: choose >= 500 Hz dividing 1000000 (e.g. 1000, 2000)")
    if not 50 <= args.loop_hz <= args.physics_hz:
        raise UserError(f"--loop-hz {args.loop_hz}: choose 50..{args.physics_hz}")
    warm = PX4_WARMUP_S if args.ekf_warmup is None else args.ekf_warmup
    if not (math.isfinite(warm) and 0 <= warm <= C.MAX_WARMUP_S):
        raise UserError(f"--ekf-warmup {warm:g}: choose 0..{C.MAX_WARMUP_S:g} simulated seconds")
    vehicle = load_vehicle(args.vehicle)
    if args.frame is not None:
        vehicle = vehicle.replace(frame=args.frame)
    try:
        check_simulable(vehicle, 1.0 / args.physics_hz)
    except ValueError as exc:
        raise UserError(f"--vehicle {args.vehicle}: {exc}") from None
    wind = C.parse_wind(args.wind, args.seed) if args.wind else Wind(seed=args.seed)
    gusts = [C.parse_gust(s, vehicle.hover_thrust_n) for s in args.gust]
    idists = [C.parse_input_dist(s, vehicle) for s in args.input_dist]
    if args.home == ARDUPILOT_HOME_DEFAULT:
        home, heading = PX4_HOME, 0.0
    else:
        home, heading = C.parse_home(args.home)
    ob_local, ob_remote, gcs_local, gcs_remote = ports(args)
    links = []
    try:
        links.append((UdpLink(args.sysid, out=(HOST, ob_remote), listen=(HOST, ob_local),
                              name=f"offboard udp {HOST}:{ob_local} -> {ob_remote}"), LinkStreams("onboard")))
        if gcs_remote:
            links.append((UdpLink(args.sysid, out=(HOST, gcs_remote), listen=(HOST, gcs_local),
                                  name=f"gcs udp {HOST}:{gcs_local} -> {gcs_remote}"), LinkStreams("normal")))
        tlog = TlogWriter(args.tlog) if args.tlog else None
        truth = TruthWriter(args.truth, args.truth_rate) if args.truth else None
    except (LinkError, UserError):
        for ln, _ in links:
            ln.close()
        raise
    cfg = Px4Config(vehicle=vehicle, sysid=args.sysid, home=home, heading_deg=heading,
                    physics_hz=args.physics_hz, loop_hz=args.loop_hz, speedup=args.speedup,
                    duration_s=args.duration, seed=args.seed, noise=args.noise, wind=wind, gusts=gusts,
                    input_dists=idists, warmup_s=warm, quiet=args.quiet, lockstep=args.lockstep,
                    lockstep_timeout_s=args.lockstep_timeout, lockstep_start_wait_s=args.lockstep_start_wait)
    return Px4Vehicle(cfg, links=links, tlog=tlog, truth=truth)


def run(args, say, notify, go_fd) -> int:
    """Build, announce the links, run; exit codes as the ArduCopter personality's (0, 130 on
    Ctrl-C, 143 on SIGTERM, 2 for bad input)."""
    import sys
    import time

    from sim_vehicle import cli as C

    veh = None
    try:
        t0 = time.monotonic()
        say(f"PX4 personality (PX4 1.16 as SITL runs it), vehicle {args.vehicle}, sysid {args.sysid}, "
            + ("lock-step" if args.lockstep else f"real time x{args.speedup:g}"))
        veh = build(args)
        notify(f"kernels {time.monotonic() - t0:.2f} cached")
        if go_fd is not None:
            notify("waiting")
            if not C._wait_for_go(go_fd):
                veh.say("the program that started us went away before the start: not started")
                return 0
            C._restart_wall_clock(veh)
        for ln, st in veh.links:
            veh.say(f"link {ln.name} ({st.mode} streams, local port {ln.local_port})")
        veh.say("ready")
        notify("ready")
        return veh.run()
    except UserError as exc:
        print(f"{C.PROG}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        term = isinstance(exc, C.Terminated)
        if veh is not None:
            veh.close()
            veh.say(("terminated" if term else "interrupted") + "; logs closed")
        return 143 if term else 130
    finally:
        if veh is not None:
            veh.close()
            veh.say("stats " + " ".join(f"{k}={v}" for k, v in veh.stats.items())
                    + f" t={veh.plant.t_us / 1e6:.3f}s")
