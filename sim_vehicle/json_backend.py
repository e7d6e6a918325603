"""``sim-vehicle --physics json``: the papers' quadrotor served as ArduPilot SITL's JSON physics
backend (``arducopter --model JSON:127.0.0.1``), so the real firmware (its EKF3, its attitude and
position controllers) flies our plant while we keep the truth.

No autopilot personality and no MAVLink here: only the plant of :mod:`sim_vehicle.physics`
(:class:`~sim_vehicle.physics.Plant`, the compiled kernel :func:`sim_vehicle.kernel.advance`:
motor lag, rotor forces, input-channel disturbances, gusts, wind drag, one RK4 step of
:mod:`mavobs.model`, ground contact) with its inner controller switched off: the rotor speed
commands come from the firmware's servo PWM instead. ``--truth`` writes the CSV of
:mod:`sim_vehicle.truth` as the MAVLink emulator does.

The contract (ArduPilot ``libraries/SITL/examples/JSON/readme.md``, ``libraries/SITL/SIM_JSON.cpp``
and ``SIM_JSON.h``, read at 4.7.0-dev):

- **Transport.** We listen on UDP 127.0.0.1:9002 (``SIM_JSON.h``: ``control_port = 9002``) and
  answer each servo packet with one JSON text line to the address and port it came from
  (readme: "reply to the IP and port the messages were received from").
- **Servo packet** (``JSON::output_servos``), little-endian: ``uint16 magic = 18458, uint16
  frame_rate, uint32 frame_count, uint16 pwm[16]`` (40 bytes), or magic 29569 with ``pwm[32]``
  (72 bytes, SERVO_32_ENABLE). Any other magic or size is counted and dropped.
- **Lock-step.** ``frame_rate`` is SITL's ``rate_hz`` (SIM_RATE_HZ); each new ``frame_count``
  advances the plant by exactly one step of 1/frame_rate (integer microseconds, the remainder
  carried to the next step so the mean rate is exact), no wall clock. A repeated frame_count
  (SITL re-sends the servos after 1 s without a reply, ``recv_fdm``) is answered again with
  the same line, without stepping. A frame_count going backwards means SITL restarted
  ("This count will be reset when SITL is re-started"): the vehicle is reset to rest at the
  origin and physics time restarts at 0 (SIM_JSON.cpp then prints "Detected physics reset").
- **Reply** (``JSON::parse_sensors`` keytable in SIM_JSON.h): ``timestamp`` (s, absolute physics
  time; SITL advances its clock by the difference, ``time_now_us += deltat * 1.0e6``),
  ``imu.gyro`` and ``imu.accel_body`` (body FRD), ``position`` and ``velocity`` (earth NED,
  from the origin), ``attitude`` (roll, pitch, yaw, rad) and ``quaternion``; both attitude forms
  are sent and agree; SIM_JSON.cpp uses the quaternion when both arrive
  (``state.quaternion.rotation_matrix(dcm)``). Vectors are written ``"key":[a, b, c]``, no
  space after the colon: ``parse_sensors`` skips the key and its ``":`` and its
  ``sscanf("[%f, %f, %f]")`` must meet the bracket at once (else "Failed to parse Vector3f" and
  SITL never starts). Optional ``rng_1`` (m): the slant range to the ground along body down,
  sent while the tilt is under 60 deg (a SITL rangefinder, RNGFND1_TYPE 100).
  No ``airspeed`` (a copter: SITL then takes it from the velocity) and no ``windvane``.

Frames (the model is world NWU, body FLU, Z-Y-X Euler, Euler-angle rates; :mod:`sim_vehicle.wire`
converts with F = diag(1, -1, -1) on both sides):

- position, velocity: NED = F NWU, i.e. (north, east, down) = (x, -y, -z);
- attitude: R_ned_frd = F R_nwu_flu F, read as ZYX (roll, pitch, yaw) = (phi, -theta, -psi);
  ``quaternion`` is ``[q1, q2, q3, q4]`` = [w, x, y, z] of R_ned_frd (body FRD -> earth NED,
  ArduPilot's ``Quaternion`` order, q1 the scalar, w >= 0);
- ``gyro``: body rates FRD (p, -q, -r) of the FLU body rates, themselves from the model's
  Euler-angle rates (:func:`sim_vehicle.wire.body_rates_frd_from_model`), not the Euler rates;
- ``accel_body``: specific force (what an accelerometer reads, acceleration minus gravity) in
  FRD: at rest level it is (0, 0, -g) = (0, 0, -9.81) m/s^2 (:meth:`Plant.specific_force_body_flu`
  is (0, 0, +g) in FLU). It is the model's derivative at the state it is sent with (the step's
  rotor inputs and disturbance), so that it belongs to the same instant as the attitude.

Motor order and motor law: servo output k+1 is ArduPilot motor k+1 and drives model rotor
``mavobs.model.mixing.SERVO_TO_ROTOR[k]`` for every layout (``AP_MotorsMatrix::setup_quad_matrix``):
``--frame plus_ardupilot`` (FRAME_CLASS 1, FRAME_TYPE 0, QUAD/PLUS, what copter.parm flies):
motor 1 right CCW, 2 left CCW, 3 front CW, 4 back CW; ``--frame x`` (FRAME_TYPE 1): 1 front-right
CCW, 2 back-left CCW, 3 front-left CW, 4 back-right CW; the papers' ``plus`` is QUAD/PLUSREV
(FRAME_TYPE 6). A PWM gives the actuator a = (PWM - MOT_PWM_MIN) / (MOT_PWM_MAX - MOT_PWM_MIN),
clipped to 0..1, the rotor's thrust fraction f = (1 - e) a + e a^2 with e = MOT_THST_EXPO
(:func:`mavobs.model.mixing.rotor_speeds_from_servo_pwm`; 0.65, 1000 and 2000 us by default,
ArduCopter's defaults, so that the firmware's thrust linearisation matches the plant), and the
rotor speed command w = w_max sqrt(f); the kernel's first-order motor lag follows it.
"""

from __future__ import annotations

import math
import socket
import struct
import sys
import time

import numpy as np

from mavobs.errors import UserError
from mavobs.model import mixing
from mavobs.model.kernels import deriv_into
from mavobs.model.state import hover_state
from sim_vehicle import kernel as K
from sim_vehicle import wire
from sim_vehicle.physics import Plant, rotation_nwu_flu

MAGIC_16 = 18458
MAGIC_32 = 29569
HEADER = struct.Struct("<HHI")
SIZE_16 = HEADER.size + 2 * 16
SIZE_32 = HEADER.size + 2 * 32
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 9002
#: the slowest frame rate the integrator follows: one RK4 step per frame, 10 ms at most
#: (SITL's default SIM_RATE_HZ is 1200 for copter, its loop 400 Hz)
MIN_FRAME_RATE_HZ = 100
#: rangefinder sent below this tilt only (deg)
RNG_MAX_TILT_DEG = 60.0
_COS_RNG_TILT = math.cos(math.radians(RNG_MAX_TILT_DEG))

START_HINT = ("start ArduPilot SITL with its JSON model, e.g. arducopter --model JSON:127.0.0.1 "
              "--speedup 1 --defaults Tools/autotest/default_params/copter.parm -I0 "
              "(or Tools/autotest/sim_vehicle.py -v ArduCopter --model JSON)")


class FrameRateError(UserError):
    pass


class _Ap:
    """What :class:`sim_vehicle.truth.TruthWriter` reads of an autopilot: the firmware's mode is
    not known here (-1); ``armed`` is 1 while any motor PWM is above MOT_PWM_MIN."""
    mode = -1
    armed = False


class JsonPlant:
    """The plant stepped by servo packets. ``step(pwm, dt_us)`` one RK4 step; ``reply()`` the
    JSON line of the state after it. Pure computation: no sockets (the tests use it directly)."""

    def __init__(self, vehicle, wind=None, gusts=(), input_dists=(), thrust_expo=mixing.ARDUCOPTER_THST_EXPO,
                 pwm_min=mixing.PWM_MIN_US, pwm_max=mixing.PWM_MAX_US, yaw_rad=0.0):
        self.vehicle = vehicle
        self.thrust_expo = float(thrust_expo)
        self.pwm_min = float(pwm_min)
        self.pwm_max = float(pwm_max)
        self.yaw_rad = yaw_rad
        self.plant = Plant(vehicle, physics_hz=1000, loop_hz=400, wind=wind, gusts=gusts,
                           input_dists=input_dists, yaw_rad=yaw_rad)
        self._controller_off()
        self.ap = _Ap()
        self._k = np.zeros(12)
        self.acc = np.zeros(3)
        self.steps = 0

    def _controller_off(self) -> None:
        # the kernel's inner loop runs when t_us >= cst[S_T_NEXT]: never, so S_WCMD is ours
        self.plant.cst[K.S_T_NEXT] = math.inf
        self.plant.cst[K.S_WCMD:K.S_WCMD + 4] = 0.0

    def reset(self) -> None:
        """Back to rest on the ground at the origin, time 0, rotors stopped (SITL restarted)."""
        p = self.plant
        p.t_us = 0
        p.x[:] = hover_state(yaw_rad=self.yaw_rad)
        p.w[:] = 0.0
        self.acc[:] = 0.0
        p.cst[:] = 0.0
        p.cst[K.S_GROUND] = 1.0
        self._controller_off()
        self.steps = 0

    def rotor_commands(self, pwm) -> np.ndarray:
        """Model rotor speed commands (4,) rad/s from servo outputs 1..4 (us): the vehicle's
        motor law, :func:`mavobs.model.mixing.rotor_speeds_from_servo_pwm` (servo order included)."""
        return mixing.rotor_speeds_from_servo_pwm(pwm[:4], self.vehicle, self.thrust_expo, self.pwm_min,
                                                  self.pwm_max)

    def step(self, pwm, dt_us: int) -> None:
        p = self.plant
        p.cst[K.S_WCMD:K.S_WCMD + 4] = self.rotor_commands(pwm)
        self.ap.armed = bool(max(pwm[:4]) > self.pwm_min)
        p.dt_us = int(dt_us)
        p.advance_to(p.t_us + p.dt_us)
        # the acceleration AT the new state (the kernel keeps the one at the step's start,
        # S_ACC = k1, one step behind the position, velocity and attitude sent with it): the
        # model's derivative there with the step's inputs and disturbance; at rest on the ground 0
        if p.cst[K.S_GROUND] > 0.5:
            self.acc[:] = 0.0
        else:
            deriv_into(p.x, p.cst[K.S_U:K.S_U + 5].copy(), p.pv, p.cst[K.S_DIST:K.S_DIST + 6].copy(), self._k)
            self.acc[:] = self._k[3:6]
        self.steps += 1

    def state(self) -> dict:
        """The reply's fields (NED/FRD), as numbers. The closed forms below are
        :mod:`sim_vehicle.wire`'s conversions written out (F R F of a Z-Y-X attitude is the Z-Y-X
        attitude (phi, -theta, -psi)); the tests check them equal to wire's, and wire itself
        is used outside the principal ranges (|roll| > pi or |pitch| > pi/2)."""
        p = self.plant
        x = p.x.tolist()
        phi, theta, psi = x[6], x[7], x[8]
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        dphi, dth, dpsi = x[9], x[10], x[11]
        # body rates FLU of the Euler-angle rates (wire.body_rates_flu_from_euler_rates), then FRD
        gyro = [dphi - st * dpsi, -(cf * dth + sf * ct * dpsi), -(-sf * dth + cf * ct * dpsi)]
        # specific force FLU = R_nwu_flu^T (a_world + g e_up), then FRD
        acc = self.acc.tolist()
        ax, ay, az = acc[0], acc[1], acc[2] + float(p.pv[8])
        r00, r01, r02 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
        r10, r11, r12 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
        r20, r21, r22 = -st, sf * ct, cf * ct
        accel = [r00 * ax + r10 * ay + r20 * az, -(r01 * ax + r11 * ay + r21 * az),
                 -(r02 * ax + r12 * ay + r22 * az)]
        if abs(phi) <= math.pi and abs(theta) <= math.pi / 2:
            roll, pitch, yaw = phi, -theta, math.atan2(-sp, cp)
            h1, h2, h3 = 0.5 * roll, 0.5 * pitch, 0.5 * yaw
            c1, s1, c2, s2, c3, s3 = math.cos(h1), math.sin(h1), math.cos(h2), math.sin(h2), math.cos(h3), math.sin(h3)
            q = [c1 * c2 * c3 + s1 * s2 * s3, s1 * c2 * c3 - c1 * s2 * s3,
                 c1 * s2 * c3 + s1 * c2 * s3, c1 * c2 * s3 - s1 * s2 * c3]
            if q[0] < 0:
                q = [-q[0], -q[1], -q[2], -q[3]]
        else:
            roll, pitch, yaw = wire.euler_ned_from_model(phi, theta, psi)
            q = list(wire.quat_ned_frd_from_model(phi, theta, psi))
        out = {
            "timestamp": p.t_us * 1e-6,
            "imu": {"gyro": gyro, "accel_body": accel},
            "position": [x[0], -x[1], -x[2]],
            "velocity": [x[3], -x[4], -x[5]],
            "attitude": [roll, pitch, yaw],
            "quaternion": q,
        }
        tilt = cf * ct
        if tilt > _COS_RNG_TILT:
            out["rng_1"] = max(x[2], 0.0) / tilt
        return out

    def state_via_wire(self) -> dict:
        """The same fields through :mod:`sim_vehicle.wire` and :class:`Plant` (the reference)."""
        p = self.plant
        x = p.x
        phi, theta, psi = float(x[6]), float(x[7]), float(x[8])
        return {
            "timestamp": p.t_us * 1e-6,
            "imu": {"gyro": list(wire.body_rates_frd_from_model(x[6:9], x[9:12])),
                    "accel_body": list(wire.frd_from_flu(
                        rotation_nwu_flu(phi, theta, psi).T @ (self.acc + [0.0, 0.0, p.pv[8]])))},
            "position": list(wire.ned_from_nwu(x[0:3])),
            "velocity": list(wire.ned_from_nwu(x[3:6])),
            "attitude": list(wire.euler_ned_from_model(phi, theta, psi)),
            "quaternion": list(wire.quat_ned_frd_from_model(phi, theta, psi)),
        }

    def reply(self) -> bytes:
        s = self.state()
        imu = s["imu"]

        def v(a):
            return "[" + ", ".join(map(repr, a)) + "]"
        # no space after a colon: SIM_JSON.cpp skips the key and its '":' and sscanf's "[" must
        # meet the bracket at once ("Failed to parse Vector3f" otherwise)
        rng = f',"rng_1":{s["rng_1"]!r}' if "rng_1" in s else ""
        line = (f'{{"timestamp":{s["timestamp"]!r},"imu":{{"gyro":{v(imu["gyro"])},'
                f'"accel_body":{v(imu["accel_body"])}}},"position":{v(s["position"])},'
                f'"velocity":{v(s["velocity"])},"attitude":{v(s["attitude"])},'
                f'"quaternion":{v(s["quaternion"])}{rng}}}')
        return ("\n" + line + "\n").encode()


def parse_servo(data: bytes):
    """(frame_rate, frame_count, pwm tuple) of a servo packet, or None (wrong magic or size)."""
    if len(data) < HEADER.size:
        return None
    magic, rate, count = HEADER.unpack_from(data)
    if magic == MAGIC_16 and len(data) == SIZE_16:
        n = 16
    elif magic == MAGIC_32 and len(data) == SIZE_32:
        n = 32
    else:
        return None
    return rate, count, struct.unpack_from(f"<{n}H", data, HEADER.size)


def check_frame_rate(rate: int, vehicle) -> None:
    from sim_vehicle.params import check_simulable
    if rate < MIN_FRAME_RATE_HZ:
        raise FrameRateError(
            f"the firmware's frame_rate is {rate} Hz: one RK4 step of {1e3 / max(rate, 1e-9):.3g} ms per frame "
            f"is more than the integrator follows (at most {1e3 / MIN_FRAME_RATE_HZ:g} ms); set SIM_RATE_HZ "
            f">= {MIN_FRAME_RATE_HZ} (SITL's default 1200) on the firmware")
    try:
        check_simulable(vehicle, 1.0 / rate)
    except ValueError as exc:
        raise FrameRateError(f"the firmware's frame_rate {rate} Hz: {exc}") from None


class JsonServer:
    """The UDP side: bind, receive servo packets, step, answer. ``run()`` returns the exit code."""

    def __init__(self, jp: JsonPlant, host=DEFAULT_HOST, port=DEFAULT_PORT, truth=None, duration_s=None,
                 wait_s=60.0, say=print, warn=None):
        self.jp = jp
        self.truth = truth
        self.duration_us = None if duration_s is None else int(round(duration_s * 1e6))
        self.wait_s = wait_s
        self.say = say
        self.warn = warn or (lambda s: print(f"sim-vehicle: {s}", file=sys.stderr, flush=True))
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(self.addr)
        except OSError as exc:
            self.sock.close()
            raise UserError(f"--physics json: cannot listen on udp {host}:{port} ({exc.strerror}): another "
                            f"physics backend (sim-vehicle --physics json?) has it; stop it or choose --json-port")
        self.port = self.sock.getsockname()[1]
        self.stats = {"frames": 0, "repeats": 0, "resets": 0, "skipped": 0, "bad_magic": 0}
        self.last_count = None
        self.last_reply = b""
        self._frac = 0.0
        self._rate_ok = None
        self.peer = None

    def _dt_us(self, rate: int) -> int:
        exact = 1e6 / rate + self._frac
        dt = int(exact)
        self._frac = exact - dt
        return dt

    def handle(self, data: bytes, peer) -> bytes | None:
        """One datagram -> the reply to send (None: dropped)."""
        pkt = parse_servo(data)
        if pkt is None:
            self.stats["bad_magic"] += 1
            if self.stats["bad_magic"] == 1 or self.stats["bad_magic"] % 1000 == 0:
                magic = HEADER.unpack_from(data)[0] if len(data) >= HEADER.size else None
                self.warn(f"dropped a {len(data)}-byte packet from {peer[0]}:{peer[1]} with magic {magic} "
                          f"(expected {MAGIC_16} with 16 servos, {SIZE_16} bytes, or {MAGIC_32} with 32, {SIZE_32} "
                          f"bytes); {self.stats['bad_magic']} dropped so far")
            return None
        rate, count, pwm = pkt
        if self.last_count is not None and count == self.last_count:
            self.stats["repeats"] += 1
            return self.last_reply
        if self.last_count is not None and count < self.last_count:
            self.stats["resets"] += 1
            self.say(f"frame_count went back from {self.last_count} to {count}: the firmware restarted; "
                     "vehicle reset to rest at the origin, time 0")
            self.jp.reset()
            self._frac = 0.0
            if self.truth is not None:
                self.truth.next_us = 0
        elif self.last_count is not None and count > self.last_count + 1:
            self.stats["skipped"] += count - self.last_count - 1
        if rate != self._rate_ok:
            check_frame_rate(rate, self.jp.vehicle)
            self._rate_ok = rate
        self.jp.step(pwm, self._dt_us(rate))
        self.stats["frames"] += 1
        t_us = self.jp.plant.t_us
        if self.truth is not None and t_us >= self.truth.next_us:
            self.truth.write(t_us, self.jp)
        self.last_count = count
        self.last_reply = self.jp.reply()
        return self.last_reply

    def run(self) -> int:
        sock = self.sock
        sock.settimeout(1.0)
        t0 = time.monotonic()
        last_rx = None
        quiet_said = 0
        self.say(f"physics json: listening on udp {self.addr[0]}:{self.port} for ArduPilot SITL's servo packets "
                 f"(up to {self.wait_s:g} s, --json-wait): {START_HINT}")
        while True:
            try:
                data, peer = sock.recvfrom(2048)
            except (TimeoutError, socket.timeout):
                now = time.monotonic()
                if last_rx is None:
                    if now - t0 >= self.wait_s:
                        raise UserError(f"--physics json: nothing arrived on udp {self.addr[0]}:{self.port} in "
                                        f"{self.wait_s:g} s: {START_HINT}") from None
                elif now - last_rx >= 10.0 * (quiet_said + 1):
                    quiet_said += 1
                    self.say(f"no servo packet for {now - last_rx:.0f} s after frame {self.last_count}: "
                             "the firmware stopped? waiting for it (a restart resets the vehicle)")
                continue
            if quiet_said or last_rx is None:
                last_rx = time.monotonic()
                quiet_said = 0
            if self.peer is None:
                self.peer = peer
                self.say(f"physics json: first servo packet from {peer[0]}:{peer[1]}")
            out = self.handle(data, peer)
            if out is not None:
                last_rx = time.monotonic()
                sock.sendto(out, peer)
                if self.duration_us is not None and self.jp.plant.t_us >= self.duration_us:
                    return 0

    def close(self) -> None:
        self.sock.close()
        if self.truth is not None:
            self.truth.close()


def run_json(args, say) -> int:
    """``sim-vehicle --physics json`` from the parsed arguments of :mod:`sim_vehicle.cli`."""
    from mavobs.config import check_seed
    from mavobs.model.disturbances import Wind
    from mavobs.model.params import load_vehicle
    from sim_vehicle import cli
    from sim_vehicle.params import check_simulable
    from sim_vehicle.truth import TruthWriter

    for flag, on in (("--out", args.out), ("--listen", args.listen), ("--serial", args.serial),
                     ("--lockstep", args.lockstep), ("--tlog", args.tlog), ("--crash", args.crash is not None)):
        if on:
            raise UserError(f"--physics json serves the plant only (the firmware speaks MAVLink itself): "
                            f"{flag} does not apply")
    check_seed(args.seed)
    if not 1 <= args.json_port <= 65535:
        raise UserError(f"--json-port {args.json_port}: choose 1..65535")
    if not (math.isfinite(args.json_wait) and args.json_wait > 0):
        raise UserError(f"--json-wait {args.json_wait}: must be > 0")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UserError(f"--duration {args.duration}: must be > 0")
    expo = mixing.ARDUCOPTER_THST_EXPO if args.thst_expo is None else args.thst_expo
    if not (math.isfinite(expo) and 0.0 <= expo <= 1.0):
        raise UserError(f"--thst-expo {expo}: choose 0..1 (the firmware's MOT_THST_EXPO)")
    pr = cli._floats(args.pwm_range, 2, 2, "--pwm-range", "MIN,MAX in us e.g. 1000,2000")
    if not 800 <= pr[0] < pr[1] <= 2200:
        raise UserError(f"--pwm-range {args.pwm_range}: expected 800 <= MIN < MAX <= 2200 us")
    vehicle = load_vehicle(args.vehicle)
    if args.frame is not None:
        vehicle = vehicle.replace(frame=args.frame)
    try:
        check_simulable(vehicle, 1.0 / MIN_FRAME_RATE_HZ)
    except ValueError as exc:
        raise UserError(f"--vehicle {args.vehicle}: {exc}") from None
    wind = cli.parse_wind(args.wind, args.seed) if args.wind else Wind(seed=args.seed)
    gusts = [cli.parse_gust(s, vehicle.hover_thrust_n) for s in args.gust]
    idists = [cli.parse_input_dist(s, vehicle) for s in args.input_dist]
    _, heading_deg = cli.parse_home(args.home)
    lay = mixing.layout(vehicle)
    jp = JsonPlant(vehicle, wind=wind, gusts=gusts, input_dists=idists, thrust_expo=expo,
                   pwm_min=pr[0], pwm_max=pr[1], yaw_rad=wire.model_from_euler_ned(0.0, 0.0, math.radians(heading_deg))[2])
    truth = TruthWriter(args.truth, args.truth_rate) if args.truth else None
    try:
        srv = JsonServer(jp, port=args.json_port, truth=truth, duration_s=args.duration, wait_s=args.json_wait,
                         say=say)
    except UserError:
        if truth is not None:
            truth.close()
        raise
    say(f"vehicle {vehicle.name}, frame {vehicle.frame} = ArduPilot {lay.ardupilot_name} (set FRAME_CLASS 1, "
        f"FRAME_TYPE {lay.frame_type} on the firmware), MOT_THST_EXPO {expo:g}, MOT_PWM {pr[0]:g}..{pr[1]:g} us")
    code = 0
    try:
        code = srv.run()
    except KeyboardInterrupt as exc:
        code = 143 if isinstance(exc, cli.Terminated) else 130
    finally:
        srv.close()
        st = srv.stats
        say("stats " + " ".join(f"{k}={v}" for k, v in st.items()) + f" t={jp.plant.t_us / 1e6:.3f}s")
    return code


__all__ = ["JsonPlant", "JsonServer", "parse_servo", "MAGIC_16", "MAGIC_32", "DEFAULT_PORT"]
