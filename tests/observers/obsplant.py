"""Test helper: simulate the nominal plant (mavobs.model, RK4) and produce the measurement
stream an observer sees. Every random generator is seeded."""

from __future__ import annotations

import numpy as np

from mavobs.model import dynamics, state as S
from mavobs.model.integrators import rk4_step


def excitation(p, t: float) -> np.ndarray:
    """A gentle, bounded manoeuvre around hover: small sinusoidal torques and thrust."""
    u = dynamics.hover_input(p)
    u[S.U_THRUST] *= 1.0 + 0.05 * np.sin(1.3 * t)
    u[S.U_TAU_X] = 0.02 * p.ixx * np.sin(2.0 * t)
    u[S.U_TAU_Y] = 0.02 * p.iyy * np.cos(1.7 * t)
    u[S.U_TAU_Z] = 0.01 * p.izz * np.sin(0.9 * t)
    return u


def simulate(p, x0, t_end: float, dt: float = 0.02, jitter: float = 0.0, seed: int = 0,
             dist=None, substeps: int = 4, excite: bool = True):
    """Yield (t, dt_k, x_true, u) at each measurement instant; ``jitter`` is the relative
    uniform jitter of dt; ``dist`` (6,) a constant plant disturbance (force N, torque N m)."""
    rng = np.random.default_rng(seed)
    x = np.array(x0, dtype=float)
    t = 0.0
    while t < t_end - 1e-12:
        dtk = dt * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        u = excitation(p, t) if excite else dynamics.hover_input(p)
        h = dtk / substeps
        for _ in range(substeps):
            x = rk4_step(dynamics.f, t, x, h, u, p, dist)
        t += dtk
        yield t, dtk, x.copy(), u


def run(obs, p, x_true0, x_hat0, t_end: float, **kw):
    """Run ``obs`` on the plant; returns (times, true states, estimates), arrays."""
    obs.reset(x_hat0)
    ts, xs, es = [], [], []
    for t, dtk, x, u in simulate(p, x_true0, t_end, **kw):
        est = obs.step(x, u, dtk)
        ts.append(t)
        xs.append(x)
        es.append(est.x)
    return np.array(ts), np.array(xs), np.array(es)


def offset_start(x_true0, pos=0.3, vel=0.2, att=0.05, rate=0.1):
    xh = np.array(x_true0, dtype=float)
    xh[S.POS] += pos
    xh[S.VEL] -= vel
    xh[S.ATT] += att
    xh[S.RATE] -= rate
    return xh
