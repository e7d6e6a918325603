"""``mavobs bench observers``: per-step cost of every observer and controller, in
microseconds, with filterpy's ExtendedKalmanFilter as the baseline, measured in one run.

Each observer steps on its paper's vehicle with its default mask and shipped config, dt =
20 ms, over a precomputed, slowly varying measurement stream near hover (the inputs are built
before the clock starts). Each figure is the best of ``--repeat`` runs of ``--steps`` steps
(after a warm-up that also loads the numba cache), timed by this process's CPU time by
default (``--clock wall`` for elapsed time), so it is the cost on one core even while other
processes load the machine.

Baseline ``filterpy_ekf``: filterpy.kalman.ExtendedKalmanFilter on the same 12-state model,
one predict (F_d = I + F dt + F^2 dt^2/2 from the compiled true Jacobian, x by one compiled
RK4 step) and one update (H = I12, R = paper 2's) per step; the ratio ekbf / filterpy_ekf is
printed (goal <= 1.0, although the EKBF integrates its Riccati ODE in 4 sub-steps).
Baseline ``filterpy_ukf``: filterpy.kalman.UnscentedKalmanFilter itself on the same model and
config (mavobs.observers.ukf.FilterpyReferenceUKF, the reference the vectorised ``ukf`` is
tested equal to); the ratio ukf / filterpy_ukf is printed.
``smfo`` runs with its shipped 1000-sample memory. Goals (one core): hgo, smo, backstepping,
smc <= 30 us; ekbf ratio <= 1.0; smfo <= 50 us. ``--json`` prints rows {name, us_per_step}
(the ekbf row also carries ratio_to_filterpy_ekf, the ukf row ratio_to_filterpy_ukf).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

GOALS_US = {"hgo": 30.0, "smo": 30.0, "smfo": 50.0, "backstepping": 30.0, "smc": 30.0}
PAPER_VEHICLE = {"hgo": "ireaco2013", "smo": "ireaco2013", "ekbf": "ekbf_smc",
                 "ekf": "ekbf_smc", "ukf": "ekbf_smc", "iecon2006": "iecon2006",
                 "smco": "smfo2023", "smfo": "smfo2023"}
DT = 0.02


def add_arguments(p) -> None:
    p.add_argument("--steps", type=int, default=500, help="steps per timed run (default 500)")
    p.add_argument("--repeat", type=int, default=15,
                   help="timed runs; the best is reported (default 15: the minimum filters out "
                        "other processes' load)")
    p.add_argument("--only", default=None, help="comma-separated row names to run")
    p.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    p.add_argument("--clock", choices=sorted(CLOCK), default="cpu",
                   help="cpu: this process's CPU time (default; robust to other processes' "
                        "load), wall: elapsed time")
    p.add_argument("--json", action="store_true", help="print rows as JSON")


def _stream(vehicle, n: int):
    from mavobs.model import dynamics, state as S
    k = np.arange(n)[:, None]
    y = np.zeros((n, S.N_STATE)) + S.hover_state((0.0, 0.0, 1.0))
    y = y + 0.01 * np.sin(0.05 * k + np.arange(S.N_STATE))
    u = np.tile(dynamics.hover_input(vehicle), (n, 1))
    u[:, 1:4] += 1e-4 * np.sin(0.03 * k + np.arange(3))
    return y, u


CLOCK = {"cpu": time.process_time, "wall": time.perf_counter}
_clock = CLOCK["cpu"]


def _time(fn, n: int, repeat: int) -> float:
    fn(min(n, 300))                                   # warm-up (numba cache, allocations)
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = _clock()
        fn(n)
        best = min(best, (_clock() - t0) / n)
    return best * 1e6


def bench_observer(name: str, steps: int, repeat: int) -> float:
    from mavobs.model import state as S
    from mavobs.model.params import load_vehicle
    from mavobs.observers import make_observer
    veh = load_vehicle(PAPER_VEHICLE.get(name, "ekbf_smc"))
    if name == "filterpy_ukf":
        from mavobs.observers.ukf import FilterpyReferenceUKF
        obs = FilterpyReferenceUKF(vehicle=veh)
    else:
        obs = make_observer(name, veh)
    y, u = _stream(veh, steps)
    obs.reset(S.hover_state((0.0, 0.0, 1.0)))
    # fill any memory (smfo: 1000 samples) before the clock starts, then keep stepping
    memory = getattr(obs.config, "memory", 0)
    for i in range(memory + 10):
        obs.step(y[i % steps], u[i % steps], DT)

    def run(n):
        step = obs.step
        for i in range(n):
            step(y[i], u[i], DT)
    return _time(run, steps, repeat)


def bench_filterpy_ekf(steps: int, repeat: int) -> float:
    from filterpy.kalman import ExtendedKalmanFilter

    from mavobs.model import kernels, state as S
    from mavobs.model.params import load_vehicle
    from mavobs.observers.ekbf import EKBFConfig
    veh = load_vehicle("ekbf_smc")
    pv = veh.vector()
    q, r = EKBFConfig().matrices()
    y, u = _stream(veh, steps)
    H = np.eye(S.N_STATE)
    eye = np.eye(S.N_STATE)
    scratch = [np.zeros(S.N_STATE) for _ in range(5)]
    dist0 = np.zeros(6)
    jac = np.zeros((S.N_STATE, S.N_STATE))

    class EKF(ExtendedKalmanFilter):
        def predict_x(self, uu=0):
            kernels.rk4_into(self.x, uu, pv, dist0, DT, *scratch, self.x)

    def hjac(x):
        return H

    def hx(x):
        return x

    def run(n):
        f = EKF(dim_x=S.N_STATE, dim_z=S.N_STATE)
        f.x = S.hover_state((0.0, 0.0, 1.0))
        f.P = np.diag(f.x**2 + 1.0)
        f.Q = q * DT
        f.R = r / DT
        for i in range(n):
            kernels.jac_x_into(f.x, u[i], pv, jac)
            f.F = eye + jac * DT + (jac @ jac) * (0.5 * DT * DT)
            f.predict(u[i])
            f.update(y[i], hjac, hx)
    return _time(run, steps, repeat)


def bench_controller(name: str, steps: int, repeat: int) -> float:
    from mavobs.controllers import PAPER_VEHICLE as CV, Reference, make_controller
    from mavobs.model.params import load_vehicle
    veh = load_vehicle(CV[name])
    ctrl = make_controller(name, veh)
    y, _ = _stream(veh, steps)
    z3 = np.zeros(3)
    ref = Reference(pos_m=np.array([0.0, 0.0, 1.0]), vel_m_s=z3, acc_m_s2=z3, jerk_m_s3=z3,
                    snap_m_s4=z3)

    def run(n):
        ctrl.reset()
        up = ctrl.update
        for i in range(n):
            up(i * DT, y[i], ref, DT)
    return _time(run, steps, repeat)


def _controller_names() -> list[str]:
    try:
        from mavobs.controllers import CONTROLLERS
    except ImportError:
        return []
    return list(CONTROLLERS)


def measure(steps: int, repeat: int, only=None) -> list[dict]:
    from mavobs.observers import OBSERVERS
    rows = []
    want = None if only is None else set(only)
    base = None
    if want is None or want & {"filterpy_ekf", "ekbf"}:
        base = bench_filterpy_ekf(steps, repeat)
        rows.append({"name": "filterpy_ekf", "us_per_step": round(base, 2)})
    ukf_base = None
    if want is None or want & {"filterpy_ukf", "ukf"}:
        ukf_base = bench_observer("filterpy_ukf", steps, repeat)
        rows.append({"name": "filterpy_ukf", "us_per_step": round(ukf_base, 2)})
    for name in OBSERVERS:
        if want is not None and name not in want:
            continue
        row = {"name": name, "us_per_step": round(bench_observer(name, steps, repeat), 2)}
        if name == "ekbf" and base:
            row["ratio_to_filterpy_ekf"] = round(row["us_per_step"] / base, 3)
        if name == "ukf" and ukf_base:
            row["ratio_to_filterpy_ukf"] = round(row["us_per_step"] / ukf_base, 3)
        rows.append(row)
    for name in _controller_names():
        if want is not None and name not in want:
            continue
        try:
            us = bench_controller(name, steps, repeat)
        except Exception as exc:   # a half-finished controller must not hide the others
            rows.append({"name": f"controller:{name}", "us_per_step": None, "error": str(exc)})
            continue
        rows.append({"name": f"controller:{name}", "us_per_step": round(us, 2)})
    return rows


#: flag bounds (--steps 0 was a ZeroDivisionError)
MAX_STEPS = 1_000_000
MAX_REPEAT = 1000


def row_names() -> list[str]:
    """The names ``--only`` accepts: the baseline, every observer, every controller (also as
    ``controller:NAME``, as the table prints it)."""
    from mavobs.observers import OBSERVERS
    ctrl = _controller_names()
    return list(dict.fromkeys(["filterpy_ekf", "filterpy_ukf", *OBSERVERS, *ctrl, *(f"controller:{c}" for c in ctrl)]))


def parse_only(text: str | None) -> list[str] | None:
    """``--only`` as row names (``controller:NAME`` -> ``NAME``); UserError for an unknown one
    (it printed an empty table with exit 0)."""
    from mavobs.errors import UserError
    if text is None:
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise UserError("--only: give at least one row name")
    known = row_names()
    for n in names:
        if n not in known:
            raise UserError(f"unknown observer '{n}' for --only: choose among {', '.join(known)}")
    return [n.split(":", 1)[1] if n.startswith("controller:") else n for n in names]


def run(args) -> int:
    global _clock
    from mavobs.bench import check_range
    check_range("--steps", args.steps, 1, MAX_STEPS)
    check_range("--repeat", args.repeat, 1, MAX_REPEAT)
    only = parse_only(args.only)
    _clock = CLOCK[args.clock]
    pinned = None
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        cpu = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {cpu})
        pinned = cpu
    rows = measure(args.steps, args.repeat, only)
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"per-step cost ({args.clock} time), dt = {DT * 1e3:.0f} ms, best of {args.repeat} x "
          f"{args.steps} steps"
          + (f", pinned to CPU {pinned}" if pinned is not None else ""))
    print(f"{'name':<26}{'us/step':>10}  goal")
    for r in rows:
        key = r["name"].split(":")[-1]
        us = r["us_per_step"]
        if us is None:
            print(f"{r['name']:<26}{'error':>10}  {r['error']}")
            continue
        goal = GOALS_US.get(key)
        note = ""
        if goal is not None:
            note = f"<= {goal:.0f} us: {'met' if us <= goal else 'NOT met'}"
        if "ratio_to_filterpy_ekf" in r:
            ratio = r["ratio_to_filterpy_ekf"]
            note = f"ratio to filterpy_ekf {ratio:.2f} (<= 1.0: {'met' if ratio <= 1.0 else 'NOT met'})"
        if "ratio_to_filterpy_ukf" in r:
            note = f"ratio to filterpy_ukf {r['ratio_to_filterpy_ukf']:.2f}"
        print(f"{r['name']:<26}{us:>10.1f}  {note}")
    return 0
