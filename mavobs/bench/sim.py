"""``mavobs bench sim``: lock-step emulator speed, in simulated seconds per wall second.

Three figures, measured side by side in one run:

1. in-process: the Simulator in lock-step, 1 kHz physics, 400 Hz inner loop, default telemetry
   (every stream at 4 Hz + HEARTBEAT) packed by pymavlink and sent over a real UDP socket to a
   local sink; the vehicle flies (GUIDED, armed, position hold at 5 m);
2. kernel only: the compiled physics + inner loop without telemetry (the ceiling);
3. start-up included: ``sim-vehicle --lockstep --duration S`` as a subprocess, wall time;
4. closed loop: sim-vehicle in a subprocess, a pymavlink client answering every 20 ms frame
   with SET_ATTITUDE_TARGET (ATTITUDE + LOCAL_POSITION_NED at 50 Hz) over UDP, per docs/lockstep.md;
5. json: ``sim-vehicle --physics json`` (ArduPilot SITL's JSON physics backend, docs/json_backend.md)
   in a subprocess, a test client playing the firmware's side (400 Hz servo packets, each waiting
   for its JSON line over loopback UDP): physics steps per wall second, goal >= 2000 (5x real
   time at 400 Hz); and the same steps in process without sockets (the ceiling).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

GOAL_X = 100.0
#: --physics json: physics steps (one per servo packet) per wall second
GOAL_JSON_STEPS_S = 2000.0


def add_arguments(p) -> None:
    p.add_argument("--sim-seconds", type=float, default=300.0, help="simulated seconds per run (default 300)")
    p.add_argument("--repeat", type=int, default=3, help="in-process runs; the best is reported (default 3)")
    p.add_argument("--no-subprocess", action="store_true", help="skip the start-up-included subprocess run")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--json-steps", type=int, default=20000, metavar="N",
                   help="servo packets sent to sim-vehicle --physics json (default 20000 = 50 s at 400 Hz)")
    p.add_argument("--only-json", action="store_true", help="only the --physics json figure")


def _build(duration_s: float, sink_port: int):
    from mavobs.model.params import load_vehicle
    from sim_vehicle.links import UdpLink
    from sim_vehicle.simulator import SimConfig, Simulator

    # ready from boot (no EKF warm-up): the bench measures the flight, not the wait to arm
    cfg = SimConfig(vehicle=load_vehicle("ekbf_smc"), lockstep=True, duration_s=duration_s, quiet=True,
                    ekf_warmup_s=0.0)
    link = UdpLink(1, out=("127.0.0.1", sink_port))
    return Simulator(cfg, links=[link])


def _fly(sim) -> None:
    from sim_vehicle import autopilot as AP

    sim.ap.set_mode(AP.GUIDED, 0)
    sim.ap.arm(True, False, 0)
    sim.ap.takeoff(5.0, 0)


def bench_in_process(sim_seconds: float, repeat: int) -> dict:
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    port = sink.getsockname()[1]
    warm = _build(1.0, port)   # compile / load the numba cache outside the timing
    warm.run()
    best = None
    for _ in range(max(1, repeat)):
        sim = _build(sim_seconds, port)
        _fly(sim)
        t0 = time.perf_counter()
        sim.run()
        wall = time.perf_counter() - t0
        z = float(sim.plant.x[2])
        sent = sim.stats["sent"]
        if best is None or wall < best[0]:
            best = (wall, z, sent, int(sim.plant.cst[37]))
    sink.close()
    wall, z, sent, loops = best
    return {"sim_s": sim_seconds, "wall_s": wall, "speed_x": sim_seconds / wall, "messages": sent,
            "inner_loop_hz": loops / sim_seconds, "final_alt_m": z}


def bench_kernel(sim_seconds: float) -> dict:
    from mavobs.model.params import load_vehicle
    from sim_vehicle.simulator import SimConfig, Simulator

    sim = Simulator(SimConfig(vehicle=load_vehicle("ekbf_smc"), lockstep=True, quiet=True, ekf_warmup_s=0.0))
    _fly(sim)
    sim.plant.advance_to(1000)
    t0 = time.perf_counter()
    sim.plant.advance_to(int(sim_seconds * 1e6))
    wall = time.perf_counter() - t0
    steps = sim_seconds * 1000
    return {"sim_s": sim_seconds, "wall_s": wall, "speed_x": sim_seconds / wall,
            "us_per_physics_step": wall / steps * 1e6}


def bench_subprocess(sim_seconds: float) -> dict:
    cmd = [sys.executable, "-m", "sim_vehicle", "--lockstep", "--duration", f"{sim_seconds:g}", "--quiet"]
    subprocess.run(cmd[:4] + ["--duration", "1", "--quiet"], capture_output=True, timeout=120)  # warm cache
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, timeout=600)
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import sim_vehicle.simulator"], capture_output=True, timeout=120)
    startup = time.perf_counter() - t1
    return {"command": "sim-vehicle --lockstep --duration %g" % sim_seconds, "wall_s": wall,
            "rc": r.returncode, "import_startup_s": startup, "under_3s": wall < 3.0}


def bench_closed_loop(sim_seconds: float) -> dict:
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    cmd = [sys.executable, "-m", "sim_vehicle", "--lockstep", "--lockstep-start-wait", "30", "--quiet", "--ekf-warmup", "0",
           "--out", f"127.0.0.1:{port}", "--stream-rate", "0", "--duration", f"{sim_seconds + 5:g}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=60) is None:
            raise RuntimeError("sim-vehicle sent no HEARTBEAT")
        for mid in (mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
            conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, 20000, 0, 0, 0, 0, 0)
            conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 20, 0, 0, 0, 0, 0)
        conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
        mask = 7  # body rates ignored
        conn.mav.set_attitude_target_send(0, 1, 1, mask, [1, 0, 0, 0], 0, 0, 0, 0.5)
        t0 = time.perf_counter()
        nxt, frames, tb = 20, 0, 0
        while tb < sim_seconds * 1000:
            m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=5)
            if m is None:
                raise RuntimeError("lock-step stalled")
            tb = m.time_boot_ms
            if tb >= nxt:
                conn.mav.set_attitude_target_send(tb, 1, 1, mask, [1, 0, 0, 0], 0, 0, 0, 0.5)
                frames += 1
                nxt = tb + 20
        wall = time.perf_counter() - t0
    finally:
        proc.kill()
        proc.wait(timeout=10)
        conn.close()
    return {"sim_s": sim_seconds, "wall_s": wall, "speed_x": sim_seconds / wall, "setpoints": frames}


def _json_profile(n: int):
    """The servo PWM of packet k: 1 s on the ground, a climb at 10 % over the hover PWM, then the
    hover PWM with a +-20 us wobble on motor 1 (the plant flies, not rests)."""
    from mavobs.model import mixing
    from mavobs.model.params import load_vehicle

    v = load_vehicle("ekbf_smc")
    hover = 1000.0 + 1000.0 * float(mixing.actuator_from_thrust_fraction(v.hover_throttle,
                                                                         mixing.ARDUCOPTER_THST_EXPO))
    for k in range(n):
        if k < 400:
            pwm = [1000.0] * 4
        elif k < 800:
            pwm = [hover * 1.1] * 4
        else:
            pwm = [hover] * 4
            pwm[0] += 20.0 if (k // 200) % 2 else -20.0
            pwm[1] -= 20.0 if (k // 200) % 2 else -20.0
        yield [int(round(p)) for p in pwm] + [0] * 12


def bench_json(steps: int) -> dict:
    import struct

    from sim_vehicle.json_backend import JsonPlant

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    cmd = [sys.executable, "-m", "sim_vehicle", "--physics", "json", "--json-port", str(port), "--json-wait", "60",
           "--frame", "plus_ardupilot"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    cli = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cli.bind(("127.0.0.1", 0))
    cli.settimeout(5.0)
    pkts = [struct.pack("<HHI16H", 18458, 400, k, *pwm) for k, pwm in enumerate(_json_profile(steps))]
    try:
        while "listening on udp" not in (proc.stdout.readline() or "listening on udp"):
            pass
        if proc.poll() is not None:
            raise RuntimeError("sim-vehicle --physics json exited before listening")
        cli.sendto(pkts[0], ("127.0.0.1", port))
        cli.recvfrom(4096)
        t0 = time.perf_counter()
        for pk in pkts[1:]:
            cli.sendto(pk, ("127.0.0.1", port))
            reply, _ = cli.recvfrom(4096)
        wall = time.perf_counter() - t0
        alt = -json.loads(reply)["position"][2]
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        cli.close()
    from mavobs.model.params import load_vehicle
    jp = JsonPlant(load_vehicle("ekbf_smc").replace(frame="plus_ardupilot"))
    prof = list(_json_profile(steps))
    t1 = time.perf_counter()
    for pwm in prof:
        jp.step(pwm, 2500)
        jp.reply()
    wall_ip = time.perf_counter() - t1
    n = steps - 1
    return {"command": " ".join(cmd[1:3] + cmd[3:5]), "steps": n, "wall_s": wall, "steps_per_s": n / wall,
            "speed_x_at_400hz": n / wall / 400.0, "final_alt_m": alt, "in_process_steps_per_s": steps / wall_ip,
            "goal_steps_per_s": GOAL_JSON_STEPS_S, "goal_met": n / wall >= GOAL_JSON_STEPS_S}


def _print_json_figure(j: dict) -> None:
    print(f"  --physics json, a test client as the firmware (400 Hz servo packets, lock-step over UDP): "
          f"{j['steps_per_s']:7.0f} steps/s = {j['speed_x_at_400hz']:.1f}x real time at 400 Hz "
          f"({j['steps']} steps in {j['wall_s']:.2f} s; in process without sockets {j['in_process_steps_per_s']:.0f} "
          f"steps/s); goal >= {j['goal_steps_per_s']:.0f}: {'met' if j['goal_met'] else 'NOT met'}")


#: flag bounds: a run is at least the 1 s warm-up (NaN was a traceback, -5 printed "-4848 x real
#: time") and at most a simulated day
SIM_SECONDS_RANGE = (1.0, 86400.0)
MAX_REPEAT = 1000


def check_args(args) -> None:
    from mavobs.bench import check_range
    check_range("--sim-seconds", args.sim_seconds, *SIM_SECONDS_RANGE, "simulated s")
    check_range("--repeat", args.repeat, 1, MAX_REPEAT)
    check_range("--json-steps", args.json_steps, 100, 10_000_000)


def run(args) -> int:
    check_args(args)
    if args.only_json:
        res = {"json_backend": bench_json(args.json_steps)}
        if args.json:
            print(json.dumps(res, indent=2))
        else:
            print("mavobs bench sim: sim-vehicle --physics json (ArduPilot SITL's JSON physics backend)")
            _print_json_figure(res["json_backend"])
        return 0
    res = {"in_process": bench_in_process(args.sim_seconds, args.repeat),
           "kernel_only": bench_kernel(args.sim_seconds)}
    if not args.no_subprocess:
        res["subprocess"] = bench_subprocess(args.sim_seconds)
        res["closed_loop"] = bench_closed_loop(min(args.sim_seconds, 60.0))
        res["json_backend"] = bench_json(args.json_steps)
    res["goal_x"] = GOAL_X
    res["goal_met"] = res["in_process"]["speed_x"] >= GOAL_X and \
        (args.no_subprocess or res["subprocess"]["under_3s"])
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    ip, k = res["in_process"], res["kernel_only"]
    print("mavobs bench sim: lock-step emulator, 1 kHz RK4 physics, 400 Hz inner loop")
    print(f"  with default telemetry (4 Hz streams over UDP): {ip['speed_x']:8.0f} x real time "
          f"({ip['sim_s']:g} sim s in {ip['wall_s']:.3f} s wall, {ip['messages']} messages, "
          f"inner loop {ip['inner_loop_hz']:.0f} Hz)")
    print(f"  kernel only (physics + inner loop):              {k['speed_x']:8.0f} x real time "
          f"({k['us_per_physics_step']:.2f} us per physics step incl. controller)")
    if "subprocess" in res:
        s = res["subprocess"]
        print(f"  `{s['command']}` incl. start-up: {s['wall_s']:.2f} s wall "
              f"({'under' if s['under_3s'] else 'OVER'} 3 s; imports alone {s['import_startup_s']:.2f} s)")
    if "closed_loop" in res:
        c = res["closed_loop"]
        print(f"  closed loop, pymavlink client answering every 20 ms frame: {c['speed_x']:6.1f} x real time "
              f"({c['sim_s']:g} sim s in {c['wall_s']:.2f} s wall, {c['setpoints']} setpoints)")
    if "json_backend" in res:
        _print_json_figure(res["json_backend"])
    print(f"  goal >= {GOAL_X:.0f}x and < 3 s: {'met' if res['goal_met'] else 'NOT met'}")
    return 0
