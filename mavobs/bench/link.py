"""``mavobs bench link``: telemetry-to-setpoint latency over UDP loopback and companion CPU, for
each observer (with the backstepping controller), at 250 Hz by default.

A small autopilot stand-in runs as a child process (so the companion's CPU is its own): it sends
LOCAL_POSITION_NED + ATTITUDE frames at the rate on the wall clock and timestamps each; the
companion here runs the real chain (pymavlink link -> MeasurementBuilder -> observer.step ->
controller -> SET_ATTITUDE_TARGET) answering every frame; the stand-in matches each setpoint's
time_boot_ms to its frame and records the latency on its own monotonic clock. Companion CPU is
this process's CPU time over the measured wall time. Goal (issue 4): p99 < 1 ms and < 25 % of a
core at 250 Hz.

Measured beside them in the same run, so that the machine's own share of the tail shows:

- an ``echo`` row just before each observer: the same stand-in, link and pymavlink
  parsing/packing, but the companion answers each ATTITUDE with a constant SET_ATTITUDE_TARGET
  (no builder, observer or controller). ``p99/echo`` is the observer's p99 over that echo's
  p99, measured seconds apart (the machine's load drifts over a run): near 1 means the tail is
  the machine (scheduling, preemption by other processes), not the companion's work.
- ``compute p99``: ATTITUDE in -> setpoint out inside the companion; ``late p99``: how late the
  stand-in's own sends were against their schedule (the sim side's preemption);
  ``gc``: the companion's garbage collections during the measured window (count, longest).

``--stages`` measures instead, in this process and without UDP, the CPU microseconds per frame
of each stage of the same chain (builder, observer, the loop's divergence check and scoring,
mission reference, controller, setpoint building, rotor mixing, SET_ATTITUDE_TARGET packing)
on the stand-in's frames: where a frame's time goes, free of the link and the other process.

``--realtime`` runs both processes under SCHED_FIFO (as ``chrt -f`` would on a companion
computer; needs CAP_SYS_NICE), so that other processes on the machine cannot preempt them.
"""

from __future__ import annotations

import gc
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

from mavobs.errors import UserError


def add_arguments(p) -> None:
    p.add_argument("--rate", type=float, default=250.0, metavar="HZ", help="telemetry = setpoint rate (default 250)")
    p.add_argument("--seconds", type=float, default=4.0, metavar="S", help="measured seconds per observer (default 4)")
    p.add_argument("--observers", metavar="A,B",
                   help="comma-separated observers, of {observers} (default: every one)")
    p.add_argument("--controller", default="backstepping", metavar="NAME",
                   help="controller run on every frame: {controllers} (default backstepping)")
    p.add_argument("--vehicle", default="ekbf_smc", metavar="NAME|FILE",
                   help="vehicle model of the observers and the controller: {vehicles} or a TOML "
                   "file (default ekbf_smc)")
    p.add_argument("--realtime", action="store_true",
                   help="run the companion and the stand-in under SCHED_FIFO (needs CAP_SYS_NICE)")
    p.add_argument("--no-echo", action="store_true",
                   help="skip the echo baseline measured before each observer")
    p.add_argument("--stages", action="store_true",
                   help="instead: CPU us per frame of each stage, in-process without UDP")
    p.add_argument("--json", action="store_true", help="rows {name, p50_ms, p99_ms, cpu_percent}")


#: the longest measurement per observer (wall seconds)
MAX_SECONDS = 3600.0
#: SCHED_FIFO priority of both processes with --realtime (low: above every normal process only)
RT_PRIORITY = 10
WARM_S = 1.0
#: after its last frame the stand-in waits for the replies still due while they keep coming
#: (each within QUIET_S of the one before), at most GRACE_S (s)
GRACE_S = 10.0
QUIET_S = 1.5
T_MS0 = 1000


def _set_realtime(on: bool) -> None:
    if on:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    else:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


# --- the autopilot stand-in (child process) ---------------------------------------------
def autopilot_main(argv=None) -> None:
    """``python -c 'from mavobs.bench.link import autopilot_main; autopilot_main()' PORT HZ SECONDS WARMUP [RT]``"""
    from mavobs.mavlink.link import open_link
    from pymavlink.dialects.v20 import ardupilotmega as m2

    args = sys.argv[1:] if argv is None else list(argv)
    port, hz, secs, warm = args[:4]
    hz, secs, warm = float(hz), float(secs), float(warm)
    if len(args) > 4 and args[4] == "rt":
        _set_realtime(True)
    link = open_link(f"udpout:127.0.0.1:{int(port)}", source_system=1, source_component=1,
                     heartbeat_hz=0)
    mav = link.mav
    period = 1.0 / hz
    sent: dict[int, float] = {}
    lat: list[float] = []
    late: list[float] = []
    t0 = time.monotonic()
    n = 0
    while True:
        now = time.monotonic()
        el = now - t0
        if el > warm + secs:
            break
        if n % int(hz) == 0:
            mav.heartbeat_send(m2.MAV_TYPE_QUADROTOR, m2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                               m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m2.MAV_MODE_FLAG_SAFETY_ARMED, 4, 4)
        t_ms = T_MS0 + int(round(n * period * 1000))
        s = 0.05 * math.sin(0.5 * n * period)
        mav.local_position_ned_send(t_ms, s, -s, -2.0, 0.0, 0.0, 0.0)
        ts = time.monotonic()
        mav.attitude_send(t_ms, 0.01 * s, -0.01 * s, 0.0, 0.0, 0.0, 0.0)
        if el >= warm:
            sent[t_ms] = ts
            late.append(now - (t0 + n * period))      # one entry per frame in the window
        n += 1
        next_t = t0 + n * period
        while True:
            left = next_t - time.monotonic()
            if left <= 0:
                break
            msg = link.recv(timeout_s=left)    # select(): wakes as soon as a reply arrives
            if msg is None:
                continue
            if msg.get_type() == "SET_ATTITUDE_TARGET":
                t_sent = sent.pop(msg.time_boot_ms, None)
                if t_sent is not None:
                    lat.append(time.monotonic() - t_sent)
    # replies to the window's last frames still on their way are latencies too (a loaded
    # companion answers late, not never): wait for them, bounded
    t_grace = time.monotonic() + GRACE_S
    t_quiet = time.monotonic() + QUIET_S
    while sent and time.monotonic() < min(t_grace, t_quiet):
        msg = link.recv(timeout_s=0.05)
        if msg is not None and msg.get_type() == "SET_ATTITUDE_TARGET":
            t_sent = sent.pop(msg.time_boot_ms, None)
            if t_sent is not None:
                lat.append(time.monotonic() - t_sent)
                t_quiet = time.monotonic() + QUIET_S
    link.close()
    print(json.dumps({"latency_s": lat, "frames": len(late), "late_s": late}))


# --- the companion side -----------------------------------------------------------------
class _GcWatch:
    """Collections (and their pause) while ``on``, from gc.callbacks."""

    def __init__(self):
        self.on = False
        self.pauses: list[float] = []
        self._t = 0.0

    def __call__(self, phase, info):
        if phase == "start":
            self._t = time.perf_counter()
        elif self.on:
            self.pauses.append(time.perf_counter() - self._t)


def _serve(name: str, answer, rate: float, seconds: float, realtime: bool) -> dict:
    """Run the stand-in against ``answer(msg, in_window) -> bool`` (True: a setpoint was
    sent for this message) and return the row."""
    from mavobs.companion.simproc import free_udp_port
    from mavobs.mavlink.link import open_link

    port = free_udp_port()
    link = open_link(f"udpin:127.0.0.1:{port}", heartbeat_hz=0)
    code = "from mavobs.bench.link import autopilot_main; autopilot_main()"
    cmd = [sys.executable, "-c", code, str(port), str(rate), str(seconds), str(WARM_S)]
    if realtime:
        cmd.append("rt")
    watch = _GcWatch()
    gc.callbacks.append(watch)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if realtime:                        # after the fork: the child sets itself after its imports
        _set_realtime(True)
    try:
        link.wait_heartbeat(timeout_s=20.0)
        compute: list[float] = []
        cpu0 = wall0 = None
        t_win_ms = T_MS0 + WARM_S * 1000
        t_end = time.monotonic() + WARM_S + seconds + GRACE_S + 20.0
        while proc.poll() is None and time.monotonic() < t_end:
            msg = link.recv(timeout_s=0.05)
            if msg is None:
                continue
            c0 = time.perf_counter()
            if answer(link, msg) and wall0 is not None:
                compute.append(time.perf_counter() - c0)
            if wall0 is None and msg.get_type() == "ATTITUDE" and msg.time_boot_ms >= t_win_ms:
                cpu0, wall0 = time.process_time(), time.monotonic()
                watch.on = True
        watch.on = False
        cpu1, wall1 = time.process_time(), time.monotonic()
        out, err = proc.communicate(timeout=20)
    finally:
        if realtime:
            _set_realtime(False)
        gc.callbacks.remove(watch)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        link.close()
    try:
        res = json.loads(out.strip().splitlines()[-1])
    except (ValueError, IndexError):
        raise UserError(f"bench link: the autopilot stand-in failed: {err.strip()[-200:]}") from None
    lat = np.array(res["latency_s"]) * 1e3
    late = np.array(res["late_s"]) * 1e3
    cpu = 100.0 * (cpu1 - cpu0) / (wall1 - wall0) if wall0 is not None and wall1 > wall0 else math.nan

    def pct(a, q):
        return float(np.percentile(a, q)) if len(a) else math.nan
    return {"name": name, "p50_ms": pct(lat, 50), "p99_ms": pct(lat, 99), "cpu_percent": cpu,
            "answered": int(lat.size), "frames": int(res["frames"]),
            "compute_p99_ms": pct(np.array(compute) * 1e3, 99), "late_p99_ms": pct(late, 99),
            "gc_count": len(watch.pauses),
            "gc_max_ms": max(watch.pauses) * 1e3 if watch.pauses else 0.0}


def measure_echo(rate: float, seconds: float, realtime: bool = False) -> dict:
    """The baseline: answer each ATTITUDE with a constant SET_ATTITUDE_TARGET at once."""
    q = [1.0, 0.0, 0.0, 0.0]

    def answer(link, msg):
        if msg.get_type() != "ATTITUDE":
            return False
        link.mav.set_attitude_target_send(msg.time_boot_ms, link.target_system or 0,
                                          link.target_component or 0, 0, q, 0.0, 0.0, 0.0, 0.5)
        return True
    return _serve("echo", answer, rate, seconds, realtime)


def measure(observer: str, controller: str, vehicle: str, rate: float, seconds: float,
            realtime: bool = False) -> dict:
    from mavobs.mavlink.setpoint import send_setpoint

    _, feed = _chain(observer, controller, vehicle, rate)

    def answer(link, msg):
        sp = feed(msg)
        if sp is not None:
            send_setpoint(link, sp)
        return sp is not None
    return _serve(observer, answer, rate, seconds, realtime)


#: --stages: the stages timed, in the order of a frame
STAGES = ("builder", "observer", "diverged", "score", "reference", "controller", "setpoint",
          "mixing", "pack")


def _stand_in_frames(rate: float, n: int) -> list:
    """The stand-in's LOCAL_POSITION_NED + ATTITUDE frames (autopilot_main), packed and
    decoded by pymavlink as the link would deliver them."""
    from pymavlink.dialects.v20 import ardupilotmega as m2

    enc = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    dec = m2.MAVLink(None)
    period = 1.0 / rate
    out = []
    for k in range(n):
        t_ms = T_MS0 + int(round(k * period * 1000))
        s = 0.05 * math.sin(0.5 * k * period)
        for msg in (m2.MAVLink_local_position_ned_message(t_ms, s, -s, -2.0, 0.0, 0.0, 0.0),
                    m2.MAVLink_attitude_message(t_ms, 0.01 * s, -0.01 * s, 0.0, 0.0, 0.0, 0.0)):
            out.append(dec.decode(bytearray(msg.pack(enc))))
    return out


class _NullLink:
    """What send_setpoint needs of a link; the packed bytes go nowhere."""

    class _Sink:
        def write(self, b):
            return len(b)

    def __init__(self):
        from pymavlink.dialects.v20 import ardupilotmega as m2
        self.mav = m2.MAVLink(self._Sink(), srcSystem=255, srcComponent=191)
        self.target_system = self.target_component = 1


def measure_stages(observer: str, controller: str, vehicle: str, rate: float, seconds: float) -> dict:
    """CPU us per frame (thread CPU time) of each of STAGES and of the whole frame, over
    ``seconds`` of frames at ``rate`` after one second of warm-up: {name, total_us, <stage>_us}.
    The whole frame is timed in a pass of its own (the per-stage timers cost ~1 us each)."""
    import mavobs.companion.loop as loop_mod
    import mavobs.mavlink.setpoint as setpoint_mod

    n_warm = int(rate * WARM_S)
    n = max(1, int(rate * seconds))
    frames = _stand_in_frames(rate, n_warm + n)
    sink = _NullLink()
    clock = time.thread_time
    row = {"name": observer}

    def chain():
        loop, feed = _chain(observer, controller, vehicle, rate)

        def answer(msg):
            sp = feed(msg)
            if sp is not None:
                setpoint_mod.send_setpoint(sink, sp)
        for msg in frames[:2 * n_warm]:
            answer(msg)
        return loop, answer

    def timed(acc, key, f):
        def g(*a, **kw):
            t0 = clock()
            try:
                return f(*a, **kw)
            finally:
                acc[key] = acc.get(key, 0.0) + clock() - t0
        return g

    gc.collect()
    gc.disable()
    try:
        loop, answer = chain()
        body = frames[2 * n_warm:]          # both passes: a fresh chain, the same frames
        t0 = clock()
        for msg in body:
            answer(msg)
        row["total_us"] = (clock() - t0) / n * 1e6
        loop, answer = chain()
        acc: dict = {}
        saved = [(loop_mod, "build_setpoint", loop_mod.build_setpoint),
                 (setpoint_mod, "send_setpoint", setpoint_mod.send_setpoint)]
        loop.builder.feed = timed(acc, "builder", loop.builder.feed)
        loop.observer.step = timed(acc, "observer", loop.observer.step)
        loop._diverged = timed(acc, "diverged", loop._diverged)
        loop._score = timed(acc, "score", loop._score)
        loop.mission.reference = timed(acc, "reference", loop.mission.reference)
        loop.controller.update = timed(acc, "controller", loop.controller.update)
        if getattr(loop, "_mixer", None) is not None:
            loop._mixer.residual = timed(acc, "mixing", loop._mixer.residual)
        loop_mod.build_setpoint = timed(acc, "setpoint", loop_mod.build_setpoint)
        setpoint_mod.send_setpoint = timed(acc, "pack", setpoint_mod.send_setpoint)
        try:
            for msg in body:
                answer(msg)
        finally:
            for mod, name, f in saved:
                setattr(mod, name, f)
    finally:
        gc.enable()
    for k in STAGES:
        row[f"{k}_us"] = acc.get(k, 0.0) / n * 1e6
    return row


def _chain(observer: str, controller: str, vehicle: str, rate: float):
    """(loop, feed(msg) -> Setpoint to send or None): the companion chain of :func:`measure`;
    control starts once every measured channel has arrived."""
    from mavobs.companion.loop import CompanionLoop, LoopConfig
    from mavobs.companion.mission import MissionRunner, parse_mission
    from mavobs.controllers import make_controller
    from mavobs.mavlink.measurement import MeasurementBuilder
    from mavobs.mavlink.setpoint import ThrustModel
    from mavobs.model.params import load_vehicle
    from mavobs.observers import make_observer

    veh = load_vehicle(vehicle)
    loop = CompanionLoop(make_observer(observer, veh), veh, controller=make_controller(controller, veh),
                         mission=MissionRunner(parse_mission("hold@86400")),
                         thrust=ThrustModel(veh.hover_throttle, veh.hover_thrust_n, True),
                         config=LoopConfig(rate_hz=rate, inputs="command", settle_s=0.0),
                         builder=MeasurementBuilder(sysid=1, compid=1))
    loop.warm_up()
    started = False

    def feed(msg):
        nonlocal started
        sp = loop.feed(msg)
        if not started and loop.last_meas is not None and loop.last_meas.have[loop.mask].all():
            loop.start_control()
            started = True
        return sp
    return loop, feed


def run_stages(args, names) -> int:
    rows = [measure_stages(n, args.controller, args.vehicle, args.rate, args.seconds) for n in names]
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"CPU us per frame in-process (no UDP) at {args.rate:g} Hz, controller {args.controller}, "
          f"{args.seconds:g} s of frames each (stages timed in a second pass)")
    print(f"{'observer':<10} {'total':>7} " + " ".join(f"{k:>10}" for k in STAGES))
    for r in rows:
        print(f"{r['name']:<10} {r['total_us']:7.1f} " + " ".join(f"{r[k + '_us']:10.1f}" for k in STAGES))
    return 0


def run(args) -> int:
    from mavobs.observers import OBSERVERS

    if not (math.isfinite(args.rate) and 1 <= args.rate <= 1000):
        raise UserError(f"--rate {args.rate}: choose 1..1000 Hz")
    if not (math.isfinite(args.seconds) and 0 < args.seconds <= MAX_SECONDS):
        raise UserError(f"--seconds must be > 0 and <= {MAX_SECONDS:g} s, got {args.seconds}")
    names = [n.strip() for n in args.observers.split(",") if n.strip()] if args.observers else list(OBSERVERS)
    if not names:
        raise UserError("--observers: give at least one observer name")
    for n in names:
        if n not in OBSERVERS:
            raise UserError(f"unknown observer '{n}': choose one of {', '.join(OBSERVERS)}")
    if getattr(args, "stages", False):
        return run_stages(args, names)
    rt = getattr(args, "realtime", False)
    echo = not getattr(args, "no_echo", False)
    if rt:
        try:
            _set_realtime(True)
            _set_realtime(False)
        except (PermissionError, OSError, AttributeError) as exc:
            raise UserError(f"--realtime: cannot use SCHED_FIFO here ({exc}); run without it "
                            "or give the process CAP_SYS_NICE") from None
    rows = []
    for n in names:
        if echo:
            base = measure_echo(args.rate, args.seconds, rt)
            rows.append(base)
        r = measure(n, args.controller, args.vehicle, args.rate, args.seconds, rt)
        if echo:
            r["p99_over_echo"] = r["p99_ms"] / base["p99_ms"] if base["p99_ms"] > 0 else math.nan
        rows.append(r)
    if args.json:
        # a figure that could not be measured (no frame answered in the window: a loaded
        # machine) is null, not NaN, which is no JSON (jq and JSON.parse refuse it)
        print(json.dumps([{k: (None if isinstance(r[k], float) and not math.isfinite(r[k]) else r[k])
                           for k in ("name", "p50_ms", "p99_ms", "cpu_percent")} for r in rows]))
        return 0
    print(f"telemetry -> setpoint over UDP loopback at {args.rate:g} Hz, controller {args.controller}, "
          f"{args.seconds:g} s each{', SCHED_FIFO' if rt else ''} "
          f"(goal: p99 < 1 ms, CPU < 25 % of a core)")
    print(f"{'observer':<10} {'p50 ms':>7} {'p99 ms':>7} {'p99/echo':>8} {'CPU %':>6} {'answered':>10} "
          f"{'compute p99':>11} {'late p99':>8} {'gc n/max ms':>12}")
    for r in rows:
        ratio = f"{r['p99_over_echo']:8.2f}" if "p99_over_echo" in r else f"{'':>8}"
        print(f"{r['name']:<10} {r['p50_ms']:7.3f} {r['p99_ms']:7.3f} {ratio} {r['cpu_percent']:6.1f} "
              f"{r['answered']:>5}/{r['frames']:<4} {r['compute_p99_ms']:11.3f} {r['late_p99_ms']:8.3f} "
              f"{r['gc_count']:>5}/{r['gc_max_ms']:<6.2f}")
    obs = [r for r in rows if r["name"] != "echo"]
    n_lat = sum(r["p99_ms"] < 1.0 for r in obs)
    n_cpu = sum(r["cpu_percent"] < 25.0 for r in obs)
    print(f"goal p99 < 1 ms: met by {n_lat}/{len(obs)}; CPU < 25 %: met by {n_cpu}/{len(obs)}")
    print("compute = ATTITUDE in -> setpoint out inside the companion (builder, observer, controller, "
          "packing); p50/p99 include both processes' UDP and scheduling; late = the stand-in's sends "
          "behind schedule; echo = same link answering with a constant setpoint (the machine's floor)")
    return 0
