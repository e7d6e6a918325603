"""Closed-loop helpers for the controller tests (imported by name: `from ctrl_sim import ...`;
a module named conftest cannot be imported by name when several test folders have one)."""


import numpy as np

from mavobs.model import dynamics, mixing
from mavobs.model.integrators import rk4_step


def closed_loop(ctrl, traj, x0, duration_s, dt, force_n=None, t_force_s=0.0, plant=None):
    """Run ``duration_s`` of closed loop; returns dict of arrays t (N,), x (N, 12), cmd
    attitude targets (N, 3), wrench (N, 4), ref positions (N, 3). ``force_n`` (3,) world
    force applied from ``t_force_s`` (a gust)."""
    p = plant or ctrl.vehicle
    x = np.array(x0, dtype=float)
    n = int(round(duration_s / dt))
    out = {k: [] for k in ("t", "x", "att", "wrench", "ref", "rate_ff")}
    dist = np.zeros(6)
    ctrl.reset()
    for k in range(n):
        t = k * dt
        ref = traj.sample(t)
        cmd = ctrl.update(t, x, ref, dt)
        w = mixing.rotor_speeds_from_inputs(cmd.wrench, p)
        u = np.append(cmd.wrench, mixing.rotor_residual(w))
        dist[:3] = force_n if (force_n is not None and t >= t_force_s) else 0.0
        x = rk4_step(dynamics.f, t, x, dt, u, p, dist)
        out["t"].append(t + dt)
        out["x"].append(x.copy())
        out["att"].append(cmd.att_target_rad)
        out["rate_ff"].append(cmd.rate_ff_rad_s)
        out["wrench"].append(cmd.wrench)
        out["ref"].append(traj.sample(t + dt).pos_m)
    return {k: np.array(v) for k, v in out.items()}


def settling_time(t, err, band):
    """Last time |err| is outside ``band`` (0 if never)."""
    out = np.flatnonzero(np.abs(err) > band)
    return 0.0 if out.size == 0 else float(t[out[-1]])
