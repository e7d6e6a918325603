"""``sim-vehicle``: a software-in-the-loop quadrotor flying the papers' dynamics and speaking
MAVLink like ArduCopter. Argument parsing only; :func:`main` is called by the tests too."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys

from mavobs import pipesafe
from mavobs.config import check_seed
from mavobs.errors import UserError
from mavobs.model.disturbances import Gust, InputDisturbance, Wind
from mavobs.model.mixing import LAYOUTS
from mavobs.model.params import DEFAULT_VEHICLE, load_vehicle
from sim_vehicle import defaults as DEFAULTS
from sim_vehicle import wire
from sim_vehicle.link_faults import FaultSpec

ORDERS = ("ardupilot4", "position-first")     # sim_vehicle.telemetry.ORDERS (not imported: numba)

PROG = "sim-vehicle"
CHANNELS = {"u1": 0, "thrust": 0, "tx": 1, "tau_x": 1, "ty": 2, "tau_y": 2, "tz": 3, "tau_z": 3}


def _floats(s: str, n_min: int, n_max: int, what: str, form: str) -> list[float]:
    parts = s.split(",")
    if not n_min <= len(parts) <= n_max:
        raise UserError(f"{what} '{s}': expected {form}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UserError(f"{what} '{s}': expected {form} (numbers)") from None
    if not all(math.isfinite(v) for v in vals):
        raise UserError(f"{what} '{s}': values must be finite")
    return vals


#: the strongest wind the vehicle model flies meaningfully (m/s; 1e9 made the physics NaN), and
#: the turbulence standard deviation (3 sigma within that)
MAX_WIND_M_S = 50.0
MAX_TURBULENCE_M_S = MAX_WIND_M_S / 3.0
#: a gust's force at most this many times the vehicle's weight (1e12 N made the physics NaN)
MAX_GUST_WEIGHTS = 10.0


def parse_wind(s: str, seed: int) -> Wind:
    """``SPEED,FROM_DEG[,TURB[,TAU]]``: m/s, compass degrees the wind blows from, turbulence
    standard deviation m/s, correlation time s."""
    form = "SPEED,FROM_DEG[,TURBULENCE[,TAU_S]] e.g. 5,270 or 5,270,1.0"
    v = _floats(s, 2, 4, "--wind", form)
    if v[0] < 0 or not 0 <= v[1] <= 360 or (len(v) > 2 and v[2] < 0) or (len(v) > 3 and v[3] <= 0):
        raise UserError(f"--wind '{s}': expected {form}, speed >= 0, 0 <= direction <= 360")
    if v[0] > MAX_WIND_M_S:
        raise UserError(f"--wind '{s}': speed {v[0]:g} m/s is beyond what the vehicle model can fly; "
                        f"at most {MAX_WIND_M_S:g} m/s")
    if len(v) > 2 and v[2] > MAX_TURBULENCE_M_S:
        raise UserError(f"--wind '{s}': turbulence {v[2]:g} m/s is beyond what the vehicle model can fly; "
                        f"at most {MAX_TURBULENCE_M_S:.1f} m/s (3 sigma within {MAX_WIND_M_S:g} m/s)")
    return Wind(v[0], v[1], v[2] if len(v) > 2 else 0.0, v[3] if len(v) > 3 else 2.0, seed)


def parse_gust(s: str, weight_n: float | None = None) -> Gust:
    """``N,E,D,START[,DURATION]``: force in newtons, world NED, from START s (paper 1's gust of
    6 N along the z-up axis from 10 s: ``0,0,-6,10``). With ``weight_n`` (the vehicle's m g),
    |force| is at most :data:`MAX_GUST_WEIGHTS` times that."""
    form = "N,E,D,START_S[,DURATION_S] (newtons, NED) e.g. 0,0,-6,10"
    v = _floats(s, 4, 5, "--gust", form)
    if v[3] < 0 or (len(v) > 4 and v[4] <= 0):
        raise UserError(f"--gust '{s}': expected {form}, start >= 0, duration > 0")
    if weight_n is not None:
        force = math.hypot(*v[:3])
        limit = MAX_GUST_WEIGHTS * weight_n
        if force > limit:
            raise UserError(f"--gust '{s}': |force| {force:.4g} N is beyond what the vehicle model can fly; "
                            f"at most {MAX_GUST_WEIGHTS:g} x its weight = {limit:.4g} N")
    f = wire.nwu_from_ned(v[:3])
    return Gust(tuple(float(a) for a in f), v[3], v[4] if len(v) > 4 else math.inf)


def input_authority(vehicle) -> list[float]:
    """The largest |U1|, |tau_x|, |tau_y|, |tau_z| the vehicle's rotors can produce (N, N m):
    every rotor whose mixer entry is positive at full speed."""
    from mavobs.model.mixing import mixer_matrix
    import numpy as np
    m = np.clip(mixer_matrix(vehicle), 0.0, None)
    return [float(v) for v in vehicle.rotor_speed_max_rad_s**2 * m.sum(axis=1)]


def parse_input_dist(s: str, vehicle=None) -> InputDisturbance:
    """``CHANNEL:SHAPE:AMPLITUDE:PERIOD[:START]`` (paper 4): CHANNEL u1|tx|ty|tz, SHAPE
    sine|square|sawtooth, amplitude in N (u1) or N m. With ``vehicle``, |amplitude| is at most
    :data:`MAX_GUST_WEIGHTS` times what its rotors produce on that channel (1e12 N on u1 made the
    physics NaN; so did a torque overwhelming the autopilot on two axes: the body spun up)."""
    form = "CHANNEL:SHAPE:AMPLITUDE:PERIOD_S[:START_S], CHANNEL u1|tx|ty|tz, SHAPE sine|square|sawtooth"
    parts = s.split(":")
    if not 4 <= len(parts) <= 5 or parts[0].lower() not in CHANNELS or \
            parts[1] not in ("sine", "square", "sawtooth"):
        raise UserError(f"--input-dist '{s}': expected {form}")
    try:
        nums = [float(p) for p in parts[2:]]
    except ValueError:
        raise UserError(f"--input-dist '{s}': expected {form}") from None
    if not all(math.isfinite(v) for v in nums) or nums[1] <= 0:
        raise UserError(f"--input-dist '{s}': expected {form}, period > 0")
    ch = CHANNELS[parts[0].lower()]
    if vehicle is not None:
        limit = MAX_GUST_WEIGHTS * input_authority(vehicle)[ch]
        unit = "N" if ch == 0 else "N m"
        if abs(nums[0]) > limit:
            raise UserError(f"--input-dist '{s}': amplitude {abs(nums[0]):.4g} {unit} is beyond what the vehicle "
                            f"model can fly; at most {MAX_GUST_WEIGHTS:g} x what its rotors can produce on "
                            f"{parts[0]} = {limit:.4g} {unit}")
    return InputDisturbance(ch, parts[1], nums[0], nums[1],
                            nums[2] if len(nums) > 2 else 0.0)


HOME_FORM = ("LAT,LON,ALT[,HEADING] (degrees, degrees, metres AMSL, compass degrees the vehicle "
             "faces) e.g. -35.363261,149.165230,584,353")


def parse_home(s: str) -> tuple[tuple[float, float, float], float]:
    """SITL's ``--home LAT,LON,ALT[,HEADING]`` -> ((lat, lon, alt), heading_deg): the origin
    of the GPS and the vehicle's initial yaw (compass degrees, 0 north, 90 east; default 0)."""
    v = _floats(s, 3, 4, "--home", HOME_FORM)
    if not (-90 <= v[0] <= 90 and -180 <= v[1] <= 180 and -1000 <= v[2] <= 10000):
        raise UserError(f"--home '{s}': expected {HOME_FORM}, |lat| <= 90, |lon| <= 180, -1000 <= alt <= 10000")
    heading = v[3] if len(v) > 3 else 0.0
    if not 0 <= heading <= 360:
        raise UserError(f"--home '{s}': heading {heading:g} must be 0..360 compass degrees")
    return (v[0], v[1], v[2]), heading


#: options whose value is a list of numbers that may start with '-' (``--home -35.36,149.16,584``):
#: argparse would take such a value for an option, so it is joined to its option first
NUMBER_LIST_OPTIONS = ("--home", "--gust", "--wind")


def _looks_like_numbers(s: str) -> bool:
    try:
        [float(p) for p in s.split(",")]
    except ValueError:
        return False
    return s.startswith("-")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--home -35.36,149.16,584`` -> ``--home=-35.36,149.16,584`` (as SITL and the help write
    it); anything else, and everything after ``--``, unchanged."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a == "--":
            out.extend(argv[i:])
            break
        if a in NUMBER_LIST_OPTIONS and i + 1 < len(argv) and _looks_like_numbers(argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Software-in-the-loop quadrotor: the papers' 12-state dynamics (mavobs.model) "
        "behind an ArduCopter-like MAVLink autopilot. Point a ground station or companion at it "
        "as at ArduPilot SITL (default: sends to 127.0.0.1:14550; connect with udpin:127.0.0.1:14550).")
    p.add_argument("--vehicle", default=DEFAULT_VEHICLE,
                   help="vehicle: a name in configs/vehicles/ (ekbf_smc, ireaco2013, iecon2006, smfo2023) "
                   "or a .toml file (default %(default)s)")
    p.add_argument("--frame", choices=tuple(LAYOUTS), default=None,
                   help="rotor layout, overriding the vehicle file's frame: plus (the papers' '+', "
                        "FRAME_TYPE 6), x (ArduPilot's QUAD X, FRAME_TYPE 1), plus_ardupilot "
                        "(ArduPilot's '+', FRAME_TYPE 0)")
    p.add_argument("--out", action="append", default=None, metavar="URL",
                   help="UDP output like SITL's and MAVProxy's --out: udpout:HOST:PORT, udp:HOST:PORT or "
                   "HOST:PORT (send there, answer replies), udpbcast:HOST:PORT (send to a broadcast address, "
                   "then answer whoever replies), udpin:HOST:PORT (bind that port, answer whoever sends). "
                   "Repeatable. Default udpout:127.0.0.1:14550 unless --listen/--serial/--no-out is given")
    p.add_argument("--no-out", action="store_true", help="no default UDP output")
    p.add_argument("--listen", action="append", default=[], metavar="URL",
                   help="bind a fixed local UDP port (udpin:HOST:PORT, udp:HOST:PORT or HOST:PORT) and answer "
                   "whoever sends; a port already in use is refused. Repeatable")
    p.add_argument("--serial", action="store_true",
                   help="also open a pseudo-terminal; its path (/dev/pts/N) is printed: open it at any baud")
    p.add_argument("--speedup", type=float, default=1.0, help="real-time factor (default 1)")
    p.add_argument("--lockstep", action="store_true",
                   help="run in simulated time: with a companion streaming setpoints, wait for its "
                   "answer to each frame; otherwise at most 50x real time while anyone is "
                   "connected or no --duration is given (a reader must keep up), and as fast as "
                   "the CPU allows for a --duration batch run (see docs/lockstep.md)")
    p.add_argument("--lockstep-timeout", type=float, default=1.0, metavar="S",
                   help="wall-clock wait for a lock-step answer before dropping the peer (default 1.0)")
    p.add_argument("--lockstep-start-wait", type=float, default=0.0, metavar="S",
                   help="lock-step only: hold at boot (t = 0) up to S wall seconds until a companion's first "
                   "setpoint, servicing commands meanwhile, so a closed loop is deterministic from boot "
                   "(default 0: free-run until a setpoint arrives)")
    p.add_argument("--wind", metavar="SPEED,FROM_DEG[,TURB[,TAU]]",
                   help="wind speed m/s blowing from FROM_DEG (compass), optional turbulence m/s and "
                   "its correlation time s (speed <= 50 m/s, turbulence <= 16.7 m/s)")
    p.add_argument("--gust", action="append", default=[], metavar="N,E,D,START[,DUR]",
                   help="a step force in newtons (world NED) from START s, for DUR s (default for ever); "
                   "repeatable; |force| <= 10 x the vehicle's weight. Paper 1's 6 N gust as the demo and "
                   "experiments apply it (downwards): 0,0,6,10; 0,0,-6,10 pushes up")
    p.add_argument("--input-dist", action="append", default=[], metavar="CH:SHAPE:AMP:PERIOD[:START]",
                   help="paper 4 input-channel disturbance added to U1 (u1, N) or a torque (tx, ty, tz, N m): "
                   "sine|square|sawtooth; repeatable; |amplitude| <= 10 x what the rotors produce on that channel")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--noise", dest="noise", action="store_true", default=True,
                   help="seeded Gaussian sensor noise (default; levels are the SIM_*_RND parameters)")
    g.add_argument("--no-noise", dest="noise", action="store_false", help="noise-free sensors")
    p.add_argument("--seed", type=int, default=0, help="random seed 0..2**32-1 for noise and turbulence (default 0)")
    p.add_argument("--tlog", metavar="PATH", help="write every packet sent and received to a tlog")
    p.add_argument("--truth", metavar="PATH", help="write the true state, inputs and disturbances to a CSV")
    p.add_argument("--truth-rate", type=float, default=50.0, metavar="HZ", help="truth CSV rate (default 50)")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id 1..255 (default 1)")
    p.add_argument("--home", default="-35.363261,149.165230,584", metavar="LAT,LON,ALT[,HEADING]",
                   help="home location as SITL's --home: degrees, degrees, metres AMSL and optionally the "
                   "initial heading in compass degrees, e.g. --home -35.363261,149.165230,584,353 "
                   "(default ArduPilot SITL's CMAC, heading 0 = north)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--physics-hz", type=int, default=1000, help="RK4 steps per second (default 1000)")
    p.add_argument("--loop-hz", type=int, default=400, help="inner attitude/rate loop rate (default 400)")
    p.add_argument("--stream-rate", type=float, default=4.0, metavar="HZ",
                   help="default telemetry rate of every stream (default 4; 0 = like a real ArduCopter: "
                   "HEARTBEAT only until asked with SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM)")
    p.add_argument("--quiet", action="store_true", help="no status lines on stdout")
    from sim_vehicle.px4.cli import add_options as add_px4_options
    add_px4_options(p)
    j = p.add_argument_group(
        "physics backend (--physics json: the plant only, served to ArduPilot SITL's JSON model, "
        "arducopter --model JSON:127.0.0.1; docs/json_backend.md)")
    j.add_argument("--physics", choices=("internal", "json"), default="internal",
                   help="internal: our ArduCopter personality flies the plant (default); json: the real "
                        "firmware does, over udp (servo packets in, one JSON state line out)")
    j.add_argument("--json-port", type=int, default=9002, metavar="PORT",
                   help="udp port on 127.0.0.1 the firmware sends to (default 9002, SITL's)")
    j.add_argument("--json-wait", type=float, default=60.0, metavar="S",
                   help="exit 2 when no servo packet arrived within S s of the start (default 60)")
    j.add_argument("--thst-expo", type=float, default=None, metavar="E",
                   help="the motors' thrust curve, the firmware's MOT_THST_EXPO (default 0.65)")
    j.add_argument("--pwm-range", default="1000,2000", metavar="MIN,MAX",
                   help="the firmware's MOT_PWM_MIN,MOT_PWM_MAX in us (default 1000,2000)")
    r = p.add_argument_group(
        "ArduCopter 4.x as it really is (issue 12; each default is sim_vehicle's old behaviour "
        "for now, the ArduCopter-like value is given)")
    r.add_argument("--msg-order", choices=ORDERS, default=None,
                   help="order of a cycle's messages: ardupilot4 as ArduCopter 4.x sends them (ATTITUDE "
                   "before GLOBAL_POSITION_INT / LOCAL_POSITION_NED of the same time_boot_ms: all 1108 "
                   "cycles of a real 4.7 SITL log; ArduCopter-like) or position-first (ATTITUDE last; "
                   f"default {DEFAULTS.DEFAULT_MSG_ORDER}, or SIM_VEHICLE_MSG_ORDER)")
    r.add_argument("--cycle-jitter-ms", type=float, default=None, metavar="MS",
                   help="stamp each message after the first of a cycle up to MS ms later (seeded by --seed, "
                   "non-decreasing, 0..50), as a board stamps each message when it sends it; 4.7 SITL: 0 "
                   f"in every cycle (default {DEFAULTS.DEFAULT_CYCLE_JITTER_MS:g}, or "
                   "SIM_VEHICLE_CYCLE_JITTER_MS)")
    r.add_argument("--ekf-warmup", type=float, default=None, metavar="S",
                   help="simulated seconds from boot until the EKF has a position, along ArduCopter "
                   "4.7 SITL's measured timeline scaled by S/42 (EKF_STATUS_REPORT 0x400, 0, 0xa7, "
                   "0x33f; GPS fix, origin and home at 19.6 s of 42, LOCAL_POSITION_NED only once ready; "
                   "arming FAILED with one 'Arm: ...' per failing check, 'PreArm: ...' every 30 s, "
                   "SYS_STATUS's pre-arm bit for the mode it is in) "
                   f"(default {DEFAULTS.DEFAULT_EKF_WARMUP_S:g}; ArduCopter-like: "
                   f"{DEFAULTS.ARDUCOPTER_EKF_WARMUP_S:g}, what 4.7 SITL took; 0: ready from boot)")
    r.add_argument("--ekf-align", type=float, default=None, metavar="S",
                   help="with --ekf-warmup: simulated seconds to the tilt alignment (5.6 s of 42 on "
                   "the measured timeline, scaled with the warm-up when not given); at most the warm-up")
    r.add_argument("--prearm-fail", action="append", default=[], metavar="TEXT",
                   help="a pre-arm check that never passes, e.g. 'Hardware safety switch' or 'Throttle below "
                   "failsafe' (ArduCopter's texts for a safety switch and an RC failsafe): 'PreArm: TEXT' every "
                   "30 s, an unforced arm FAILED with 'Arm: TEXT', the pre-arm bit clear; repeatable")
    r.add_argument("--ekf-reset", action="append", default=[], metavar="T:DN,DE,DD[,DYAW_DEG]",
                   help="at simulated time T the autopilot's estimate jumps by DN, DE, DD m (NED) and DYAW "
                   "degrees and stays offset (LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE yaw, "
                   "ATTITUDE_TARGET, headings), the truth does not move, with the STATUSTEXTs of an EKF3 lane "
                   "switch ('EKF3 lane switch N', 'EKF primary changed:N'; ArduPilot exposes no reset counter "
                   "over MAVLink); targets in the estimate's frame are shifted as ArduCopter's controllers "
                   "do; repeatable (default none)")
    r.add_argument("--crash", type=float, default=None, metavar="T",
                   help="at simulated time T motor 1 fails: the vehicle flips and falls, ArduCopter's crash "
                   "check disarms it once it lies still ('Crash: Disarming: AngErr=..>30, Accel=..<3.0': "
                   "armed, not landed, attitude error over 30 deg and filtered acceleration under 3 m/s^2 "
                   "for 2 s), and it lies on the ground tilted or inverted, sending telemetry (default none)")
    r.add_argument("--crash-check", action=argparse.BooleanOptionalAction, default=None,
                   help="ArduCopter's crash check (FS_CRASH_CHECK 1 there; default "
                   f"{'on' if DEFAULTS.DEFAULT_CRASH_CHECK else 'off'} here, as there); "
                   "--no-crash-check: a vehicle lying tilted stays armed")
    s = p.add_argument_group("MAVLink 2 signing")
    s.add_argument("--signing-key", metavar="FILE",
                   help="sign everything sent and accept only correctly signed, fresh packets (unsigned "
                   "HEARTBEAT and RADIO_STATUS still accepted). FILE: 32 raw bytes, or a passphrase "
                   "hashed with SHA-256 as MAVProxy does; the timestamp is kept in FILE.ts")
    f = p.add_argument_group("link faults (seeded by --seed; simulated time under --lockstep, wall time "
                             "otherwise; counted and printed at exit)")
    f.add_argument("--loss", type=float, default=0.0, metavar="P", help="drop each packet with probability P")
    f.add_argument("--delay", type=float, default=0.0, metavar="MS", help="fixed delay of every packet, ms")
    f.add_argument("--jitter", type=float, default=0.0, metavar="MS",
                   help="extra delay uniform in [0, MS] per packet (reorders packets closer than MS)")
    f.add_argument("--duplicate", type=float, default=0.0, metavar="P", help="send a packet twice with probability P")
    f.add_argument("--reorder", type=float, default=0.0, metavar="P",
                   help="hold a packet back behind the next one with probability P")
    f.add_argument("--corrupt", type=float, default=0.0, metavar="P", help="flip one random bit with probability P")
    f.add_argument("--blackout", action="append", default=[], metavar="START:LEN",
                   help="deliver nothing from START s for LEN s of link time; repeatable")
    f.add_argument("--faults", choices=("out", "in", "both"), default="out",
                   help="which direction the faults apply to: what the vehicle sends (default), what it "
                   "receives, or both")
    return p


def parse_faults(args):
    """FaultSpec from the fault options (UserError with one clear line for a bad value)."""
    for name in ("loss", "delay", "jitter", "duplicate", "reorder", "corrupt"):
        v = getattr(args, name)
        if not math.isfinite(v):
            raise UserError(f"--{name} {v}: must be a finite number")
    spec = FaultSpec(loss=args.loss, delay_ms=args.delay, jitter_ms=args.jitter, duplicate=args.duplicate,
                     reorder=args.reorder, corrupt=args.corrupt,
                     blackout=tuple(FaultSpec.parse_blackout(b) for b in args.blackout))
    if spec.active and args.lockstep and args.faults in ("in", "both") and \
            (spec.delay_ms or spec.jitter_ms or spec.reorder):
        raise UserError("--faults in/both with --lockstep: --delay, --jitter and --reorder apply to what the "
                        "vehicle sends only (an inbound delay in simulated time would stall the lock-step wait)")
    return spec


def parse_msg_order(args) -> tuple[str, float]:
    """--msg-order / --cycle-jitter-ms, else the environment's SIM_VEHICLE_MSG_ORDER /
    SIM_VEHICLE_CYCLE_JITTER_MS, else sim_vehicle.defaults (UserError for a bad value)."""
    order = args.msg_order
    if order is None:
        order = os.environ.get("SIM_VEHICLE_MSG_ORDER", "") or DEFAULTS.DEFAULT_MSG_ORDER
        if order not in ORDERS:
            raise UserError(f"SIM_VEHICLE_MSG_ORDER={order}: choose {' or '.join(ORDERS)}")
    jit = args.cycle_jitter_ms
    what = "--cycle-jitter-ms"
    if jit is None:
        env = os.environ.get("SIM_VEHICLE_CYCLE_JITTER_MS", "")
        what = f"SIM_VEHICLE_CYCLE_JITTER_MS={env}"
        try:
            jit = float(env) if env else DEFAULTS.DEFAULT_CYCLE_JITTER_MS
        except ValueError:
            raise UserError(f"{what}: expected a number of ms, 0..50") from None
    if not (math.isfinite(jit) and 0 <= jit <= 50):
        raise UserError(f"{what if what != '--cycle-jitter-ms' else f'{what} {jit:g}'}: choose 0..50 ms")
    return order, jit


#: the longest warm-up a run may ask for (an hour of simulated time)
MAX_WARMUP_S = 3600.0


def parse_ekf(args) -> tuple[float, float | None, list[str]]:
    """--ekf-warmup, --ekf-align, --prearm-fail (UserError with one clear line)."""
    warm = DEFAULTS.DEFAULT_EKF_WARMUP_S if args.ekf_warmup is None else args.ekf_warmup
    if not (math.isfinite(warm) and 0 <= warm <= MAX_WARMUP_S):
        raise UserError(f"--ekf-warmup {warm:g}: choose 0..{MAX_WARMUP_S:g} simulated seconds")
    align = args.ekf_align
    if align is not None:
        if warm <= 0:
            raise UserError(f"--ekf-align {align:g}: needs --ekf-warmup S (> 0)")
        if not (math.isfinite(align) and 0 <= align <= warm):
            raise UserError(f"--ekf-align {align:g}: choose 0..the warm-up ({warm:g} s)")
    texts = []
    for t in args.prearm_fail:
        t = t.strip()
        if t.startswith("PreArm:"):
            t = t[len("PreArm:"):].strip()
        if not t or not t.isprintable() or len(t.encode()) > 50 - len("PreArm: "):
            raise UserError(f"--prearm-fail '{t}': a printable text of 1..42 bytes (STATUSTEXT holds 50, "
                            "with 'PreArm: ')")
        texts.append(t)
    return warm, align, texts


def build(args, on_config=None):
    """Build the simulator from parsed args (raises UserError with one clear line).
    ``on_config(cfg)``, if given, is called once everything is checked, just before the
    simulator is made (which loads or compiles the kernels)."""
    from sim_vehicle.fault_path import FaultPath
    from sim_vehicle.links import SerialLink, TlogWriter, make_udp_links
    from sim_vehicle.params import check_simulable
    from sim_vehicle.signed import SignedLinks
    from sim_vehicle.simulator import SimConfig, Simulator
    from sim_vehicle.truth import TruthWriter

    if not 1 <= args.sysid <= 255:
        raise UserError(f"--sysid {args.sysid}: choose 1..255")
    check_seed(args.seed)
    if not (math.isfinite(args.speedup) and args.speedup > 0):
        raise UserError(f"--speedup {args.speedup}: must be > 0")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UserError(f"--duration {args.duration}: must be > 0")
    if not (math.isfinite(args.lockstep_timeout) and args.lockstep_timeout > 0):
        raise UserError(f"--lockstep-timeout {args.lockstep_timeout}: must be > 0")
    if not (math.isfinite(args.lockstep_start_wait) and args.lockstep_start_wait >= 0):
        raise UserError(f"--lockstep-start-wait {args.lockstep_start_wait}: must be >= 0")
    if not (math.isfinite(args.stream_rate) and 0 <= args.stream_rate <= 400):
        raise UserError(f"--stream-rate {args.stream_rate}: choose 0..400 Hz")
    if args.physics_hz < 500 or 1_000_000 % args.physics_hz:
        raise UserError(f"--physics-hz {args.physics_hz}: choose >= 500 Hz dividing 1000000 (e.g. 1000, 2000)")
    if not 50 <= args.loop_hz <= args.physics_hz:
        raise UserError(f"--loop-hz {args.loop_hz}: choose 50..{args.physics_hz}")
    vehicle = load_vehicle(args.vehicle)
    if args.frame is not None:
        vehicle = vehicle.replace(frame=args.frame)
    try:
        check_simulable(vehicle, 1.0 / args.physics_hz)
    except ValueError as exc:
        raise UserError(f"--vehicle {args.vehicle}: {exc}") from None
    wind = parse_wind(args.wind, args.seed) if args.wind else Wind(seed=args.seed)
    gusts = [parse_gust(s, vehicle.hover_thrust_n) for s in args.gust]
    idists = [parse_input_dist(s, vehicle) for s in args.input_dist]
    home, heading_deg = parse_home(args.home)
    faults = parse_faults(args)
    msg_order, cycle_jitter_ms = parse_msg_order(args)
    ekf_warmup_s, ekf_align_s, prearm_fail = parse_ekf(args)
    from sim_vehicle.ekf import parse_reset
    if args.crash is not None and not (math.isfinite(args.crash) and args.crash >= 0):
        raise UserError(f"--crash {args.crash:g}: choose a simulated time >= 0 s")
    crash_check = DEFAULTS.DEFAULT_CRASH_CHECK if args.crash_check is None else args.crash_check
    try:
        resets = [parse_reset(r) for r in args.ekf_reset]
    except ValueError as exc:
        raise UserError(str(exc)) from None
    signed = SignedLinks(args.signing_key, args.sysid) if args.signing_key else None
    signer = signed.signer if signed else None
    outs = args.out
    if outs is None:
        outs = [] if (args.no_out or args.listen or args.serial) else ["udpout:127.0.0.1:14550"]
    links = make_udp_links(outs, args.listen, args.sysid, signer=signer)
    if args.serial:
        links.append(SerialLink(args.sysid, signer=signer))
    if faults.active:
        for i, ln in enumerate(links):
            ln.set_faults(out=FaultPath(faults, args.seed, i, 0) if args.faults != "in" else None,
                          inbound=FaultPath(faults, args.seed, i, 1) if args.faults != "out" else None)
    tlog = TlogWriter(args.tlog) if args.tlog else None
    truth = TruthWriter(args.truth, args.truth_rate) if args.truth else None
    cfg = SimConfig(vehicle=vehicle, sysid=args.sysid, home=home, heading_deg=heading_deg,
                    physics_hz=args.physics_hz,
                    loop_hz=args.loop_hz, lockstep=args.lockstep, lockstep_timeout_s=args.lockstep_timeout,
                    lockstep_start_wait_s=args.lockstep_start_wait,
                    speedup=args.speedup, duration_s=args.duration, seed=args.seed, noise=args.noise,
                    wind=wind, gusts=gusts, input_dists=idists, stream_hz=args.stream_rate, quiet=args.quiet,
                    msg_order=msg_order, cycle_jitter_ms=cycle_jitter_ms, ekf_warmup_s=ekf_warmup_s,
                    ekf_align_s=ekf_align_s, prearm_fail=prearm_fail, ekf_resets=resets,
                    crash_s=args.crash, crash_check=crash_check)
    if on_config is not None:
        on_config(cfg)
    return Simulator(cfg, links=links, tlog=tlog, truth=truth, signing=signed)


class Terminated(KeyboardInterrupt):
    """SIGTERM: unwinds like Ctrl-C (logs closed in ``finally``) but exits 128 + 15."""


def _sigterm(signum, frame):
    raise Terminated


def die_with_parent() -> None:
    """SIM_VEHICLE_PARENT_PID=PID in the environment (set by mavobs demo and the tests, which
    start us in a session of our own so that a terminal's Ctrl-C reaches only them): SIGTERM
    to ourselves when that parent dies, so an emulator is never left running (Linux prctl
    PR_SET_PDEATHSIG; elsewhere nothing). Set in this process after exec, not in a
    preexec_fn, which is unsafe in a parent with threads."""
    pid = os.environ.get("SIM_VEHICLE_PARENT_PID", "")
    if not pid.isdigit() or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != int(pid):          # it died before the prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


def main(argv: list[str] | None = None) -> int:
    with pipesafe.protected():      # a reader that goes away (| head) drops output, not the run
        return _main(argv)


#: A parent that started us (mavobs demo, mavobs.companion.simproc) and wants to know how the
#: start-up goes passes the number of a pipe's write end in NOTIFY_FD_ENV: one word a line,
#: "compiling" (the kernels are being compiled: a cold numba cache, the first run after an
#: install or an upgrade), "kernels" (compiled or loaded from the cache; the line carries the
#: seconds it took and "compiled" or "cached"), "waiting" (for GO_FD_ENV), "ready" (the links
#: are up: the first HEARTBEAT follows at once). The same facts are printed as status lines.
#: With GO_FD_ENV (a pipe's read end) we wait, kernels ready and sockets bound, until the parent
#: writes "go" (its own kernels compiled meanwhile, in parallel), so that simulated time starts
#: when it is ready to fly; end of file there means the parent has gone: we exit.
NOTIFY_FD_ENV = "SIM_VEHICLE_NOTIFY_FD"
GO_FD_ENV = "SIM_VEHICLE_GO_FD"
#: when numba's cache cannot be read: seconds of building after which the kernels are said to
#: be compiling (a warm start loads them in 0.2-0.8 s, a cold one compiles them in 7-40 s)
COMPILING_AFTER_S = 1.0


class _Notifier:
    """The NOTIFY_FD_ENV pipe (nothing when it is not given or the parent closed it)."""

    def __init__(self):
        fd = os.environ.get(NOTIFY_FD_ENV, "")
        self.fd = int(fd) if fd.isdigit() else None

    def __call__(self, word: str) -> None:
        if self.fd is None:
            return
        try:
            os.write(self.fd, (word + "\n").encode())
        except OSError:               # the parent has gone or closed its end: no one to tell
            self.fd = None


def _env_fd(name: str) -> int | None:
    v = os.environ.get(name, "")
    return int(v) if v.isdigit() else None


def _wait_for_go(fd: int) -> bool:
    """Block until the parent writes a line "go" on ``fd`` (True) or closes it (False)."""
    buf = b""
    while True:
        try:
            chunk = os.read(fd, 64)
        except InterruptedError:
            continue
        if not chunk:
            return False
        buf += chunk
        if b"go" in buf:
            return True


def _kernels_cached() -> bool | None:
    """Whether numba's cache holds the emulator's kernel for this machine (True: it will be
    loaded, False: it will be compiled, None: cannot tell). Reads numba's cache index the way
    numba itself does before it compiles (internals: any failure answers None)."""
    try:
        from sim_vehicle import kernel as K
        disp = K.advance
        if disp._cache is None or not getattr(disp._cache, "_enabled", True):
            return None
        index = disp._cache._cache_file._load_index()
        magic = disp.targetctx.codegen().magic_tuple()
        return any(k[1] == magic for k in index)
    except Exception:
        return None


def _build_kernels(args, notify: "_Notifier", say):
    """``build(args)``: bad input is refused before anything compiles; then the vehicle line,
    and the simulator is made, which loads the compiled kernels from numba's cache or, the
    first time, compiles them (said at once, or after COMPILING_AFTER_S when the cache cannot
    be read, and then how long it took)."""
    import threading
    import time as _time

    import sim_vehicle.simulator  # noqa: F401  (imports first: the time below is the kernels')

    done = threading.Event()
    t0 = [0.0]

    def compiling():
        notify("compiling")
        say("compiling kernels (first run only: numba caches them for the next start)")

    def hint():
        if not done.wait(COMPILING_AFTER_S):
            compiling()

    def on_config(cfg):
        mode = "lock-step" if args.lockstep else f"real time x{args.speedup:g}"
        say(f"vehicle {cfg.vehicle.name}, sysid {args.sysid}, {mode}, physics "
            f"{args.physics_hz} Hz, inner loop {args.loop_hz} Hz")
        cached = _kernels_cached()
        t0[0] = _time.monotonic()
        if cached is False:
            compiling()
        elif cached is None:
            threading.Thread(target=hint, name="compiling-hint", daemon=True).start()

    try:
        sim = build(args, on_config=on_config)
    finally:
        done.set()
    dt = _time.monotonic() - t0[0]
    how = "cached"
    try:
        from sim_vehicle import kernel as K
        if K.advance.stats.cache_misses:
            how = "compiled"
    except Exception:             # a numba without these stats: the time says enough
        how = "compiled" if dt > COMPILING_AFTER_S else "cached"
    notify(f"kernels {dt:.2f} {how}")
    say(f"kernels {'compiled' if how == 'compiled' else 'loaded from the cache'} in {dt:.1f} s")
    return sim


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(join_negative_values(sys.argv[1:] if argv is None else list(argv)))
    sim = None
    notify = _Notifier()
    go_fd = _env_fd(GO_FD_ENV)
    try:
        if threading_main():
            # before the build, which may compile for a while: a parent that dies meanwhile
            # (or a SIGTERM) stops us there too
            signal.signal(signal.SIGTERM, _sigterm)
            die_with_parent()
        say = (lambda s: None) if args.quiet else (lambda s: print(f"{PROG}: {s}", flush=True))
        if args.physics == "json":
            from sim_vehicle.json_backend import run_json
            return run_json(args, say)
        if args.autopilot == "px4":
            from sim_vehicle.px4.cli import run as run_px4
            return run_px4(args, say, notify, go_fd)
        sim = _build_kernels(args, notify, say)
        if go_fd is not None:
            notify("waiting")
            if not _wait_for_go(go_fd):
                sim.say("the program that started us went away before the start: not started")
                return 0
            _restart_wall_clock(sim)
        for ln in sim.links:
            if hasattr(ln, "path"):
                # printed even with --quiet: the pty's name is known only now, and without it
                # nobody can connect (what --quiet drops is status, not this)
                print(f"{PROG}: serial {ln.path}", file=sim.out, flush=True)
            else:
                sim.say(f"link {ln.name} (local port {ln.local_port})")
        sim.say("ready")
        notify("ready")
        return sim.run()
    except UserError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        term = isinstance(exc, Terminated)
        if sim is not None:
            sim.close()
            sim.say(("terminated" if term else "interrupted") + "; logs closed")
        elif not args.quiet:
            # while the kernels were loading or compiling: nothing was written yet
            print(f"{PROG}: {'terminated' if term else 'interrupted'}; logs closed (before the "
                  "start)", flush=True)
        return 143 if term else 130
    finally:
        if sim is not None:
            sim.close()
            st = sim.stats
            for line in sim.fault_report():
                sim.say(line)
            sim.say("stats " + " ".join(f"{k}={v}" for k, v in st.items()) + f" t={sim.plant.t_us / 1e6:.3f}s")


def _restart_wall_clock(sim) -> None:
    """After waiting for the parent's go: wall time (real-time pacing, link faults' wall
    clock, SYSTEM_TIME) counts from now, not from the build, as if we had just started."""
    import time as _time
    if hasattr(sim, "_wall_mono0"):
        sim._wall_mono0 = _time.monotonic()
    if hasattr(sim, "wall_unix0"):
        sim.wall_unix0 = _time.time()


def threading_main() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":
    sys.exit(main())
