"""``mavobs bench link``: telemetry-to-setpoint latency over UDP loopback and companion CPU, for
each observer (with the backstepping controller), at 250 Hz by default.

A small autopilot stand-in runs as a child process (so the companion's CPU is its own): it sends
LOCAL_POSITION_NED + ATTITUDE frames at the rate on the wall clock and timestamps each; the
companion here runs the real chain (pymavlink link -> MeasurementBuilder -> observer.step ->
controller -> SET_ATTITUDE_TARGET) answering every frame; the stand-in matches each setpoint's
time_boot_ms to its frame and records the latency on its own monotonic clock. Companion CPU is
this process's CPU time over the measured wall time. Goal (issue 4): p99 < 1 ms and < 25 % of a
core at 250 Hz.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np

from mavobs.errors import UserError


def add_arguments(p) -> None:
    p.add_argument("--rate", type=float, default=250.0, metavar="HZ", help="telemetry = setpoint rate (default 250)")
    p.add_argument("--seconds", type=float, default=4.0, metavar="S", help="measured seconds per observer (default 4)")
    p.add_argument("--observers", metavar="A,B", help="comma-separated observers (default: every one)")
    p.add_argument("--controller", default="backstepping", help="controller (default backstepping)")
    p.add_argument("--vehicle", default="ekbf_smc")
    p.add_argument("--json", action="store_true", help="rows {name, p50_ms, p99_ms, cpu_percent}")


#: the longest measurement per observer (wall seconds)
MAX_SECONDS = 3600.0


# --- the autopilot stand-in (child process) ---------------------------------------------
def autopilot_main(argv=None) -> None:
    """``python -c 'from mavobs.bench.link import autopilot_main; autopilot_main()' PORT HZ SECONDS WARMUP``"""
    from mavobs.mavlink.link import open_link
    from pymavlink.dialects.v20 import ardupilotmega as m2

    port, hz, secs, warm = sys.argv[1:5] if argv is None else argv
    hz, secs, warm = float(hz), float(secs), float(warm)
    link = open_link(f"udpout:127.0.0.1:{int(port)}", source_system=1, source_component=1,
                     heartbeat_hz=0)
    mav = link.mav
    period = 1.0 / hz
    sent: dict[int, float] = {}
    lat: list[float] = []
    t0 = time.monotonic()
    n = 0
    t_ms0 = 1000
    while True:
        now = time.monotonic()
        el = now - t0
        if el > warm + secs:
            break
        if n % int(hz) == 0:
            mav.heartbeat_send(m2.MAV_TYPE_QUADROTOR, m2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                               m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m2.MAV_MODE_FLAG_SAFETY_ARMED, 4, 4)
        t_ms = t_ms0 + int(round(n * period * 1000))
        s = 0.05 * math.sin(0.5 * n * period)
        mav.local_position_ned_send(t_ms, s, -s, -2.0, 0.0, 0.0, 0.0)
        ts = time.monotonic()
        mav.attitude_send(t_ms, 0.01 * s, -0.01 * s, 0.0, 0.0, 0.0, 0.0)
        if el >= warm:
            sent[t_ms] = ts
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
    link.close()
    print(json.dumps({"latency_s": lat, "frames": int(secs * hz)}))


# --- the companion side -----------------------------------------------------------------
def measure(observer: str, controller: str, vehicle: str, rate: float, seconds: float) -> dict:
    from mavobs.companion.loop import CompanionLoop, LoopConfig
    from mavobs.companion.mission import MissionRunner, parse_mission
    from mavobs.companion.simproc import free_udp_port
    from mavobs.controllers import make_controller
    from mavobs.mavlink.link import open_link
    from mavobs.mavlink.measurement import MeasurementBuilder
    from mavobs.mavlink.setpoint import ThrustModel, send_setpoint
    from mavobs.model.params import load_vehicle
    from mavobs.observers import make_observer

    veh = load_vehicle(vehicle)
    loop = CompanionLoop(make_observer(observer, veh), veh, controller=make_controller(controller, veh),
                         mission=MissionRunner(parse_mission("hold@86400")),
                         thrust=ThrustModel(veh.hover_throttle, veh.hover_thrust_n, True),
                         config=LoopConfig(rate_hz=rate, inputs="command", settle_s=0.0),
                         builder=MeasurementBuilder(sysid=1, compid=1))
    loop.warm_up()
    port = free_udp_port()
    link = open_link(f"udpin:127.0.0.1:{port}", heartbeat_hz=0)
    warm = 1.0
    code = "from mavobs.bench.link import autopilot_main; autopilot_main()"
    proc = subprocess.Popen([sys.executable, "-c", code, str(port), str(rate), str(seconds), str(warm)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        link.wait_heartbeat(timeout_s=20.0)
        started = False
        compute: list[float] = []
        cpu0 = wall0 = None
        t_end = time.monotonic() + warm + seconds + 20.0
        while proc.poll() is None and time.monotonic() < t_end:
            msg = link.recv(timeout_s=0.05)
            if msg is None:
                continue
            c0 = time.perf_counter()
            sp = loop.feed(msg)
            if sp is not None:
                send_setpoint(link, sp)
                if wall0 is not None:
                    compute.append(time.perf_counter() - c0)
            if not started and loop.last_meas is not None and loop.last_meas.have[loop.mask].all():
                loop.start_control()
                started = True
            if wall0 is None and loop.last_meas is not None and loop.last_meas.t_us >= (1000 + warm * 1000) * 1000:
                cpu0, wall0 = time.process_time(), time.monotonic()
        cpu1, wall1 = time.process_time(), time.monotonic()
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        link.close()
    try:
        res = json.loads(out.strip().splitlines()[-1])
    except (ValueError, IndexError):
        raise UserError(f"bench link: the autopilot stand-in failed: {err.strip()[-200:]}") from None
    lat = np.array(res["latency_s"]) * 1e3
    cpu = 100.0 * (cpu1 - cpu0) / (wall1 - wall0) if wall0 is not None and wall1 > wall0 else math.nan
    return {"name": observer, "p50_ms": float(np.percentile(lat, 50)) if lat.size else math.nan,
            "p99_ms": float(np.percentile(lat, 99)) if lat.size else math.nan,
            "cpu_percent": cpu, "answered": int(lat.size), "frames": int(res["frames"]),
            "compute_p99_ms": float(np.percentile(compute, 99) * 1e3) if compute else math.nan}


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
    rows = [measure(n, args.controller, args.vehicle, args.rate, args.seconds) for n in names]
    if args.json:
        print(json.dumps([{k: r[k] for k in ("name", "p50_ms", "p99_ms", "cpu_percent")} for r in rows]))
        return 0
    print(f"telemetry -> setpoint over UDP loopback at {args.rate:g} Hz, controller {args.controller}, "
          f"{args.seconds:g} s each (goal: p99 < 1 ms, CPU < 25 % of a core)")
    print(f"{'observer':<10} {'p50 ms':>8} {'p99 ms':>8} {'CPU %':>7} {'answered':>10} "
          f"{'compute p99 ms':>15}")
    for r in rows:
        print(f"{r['name']:<10} {r['p50_ms']:8.3f} {r['p99_ms']:8.3f} {r['cpu_percent']:7.1f} "
              f"{r['answered']:>5}/{r['frames']} {r['compute_p99_ms']:15.3f}")
    print("compute = ATTITUDE in -> setpoint out inside the companion (builder, observer, "
          "controller, packing); p50/p99 include both processes' UDP and scheduling")
    return 0
