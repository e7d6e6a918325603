"""Paper 2's tuning cost (eq. 29), J = sum_k (x_k' R x_k + u_k' Q u_k) dt, over a simulated
closed-loop run of its experiment, for a whole population at once.

x is the error to the target state (target position, level, at rest); u the wrench minus the
hover wrench [U1 - m g, tau_x, tau_y, tau_z]. The paper says only that R and Q are "square
matrices ... adjusted to provide the most efficient values"; ours are diagonal, in
:class:`Scenario` (R on mavobs-ordered state errors, Q on the wrench), and the sum is scaled by
dt so J does not depend on the step. A candidate whose run diverges (non-finite state or more
than ``diverge_m`` off target) stops there and gets ``fail_cost`` plus the cost it had so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.controllers.smc import SmcConfig
from mavobs.model.params import VehicleParams
from mavobs.trajectories.hold import Hold
from mavobs.tune.batched_dynamics import rk4_t
from mavobs.tune.batched_smc import BatchSmc

Six = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Scenario:
    """Paper 2's experiment: at rest at the origin, every rotational state (angles and their
    rates) at ``start_rot``, to ``target_m`` level; ``duration_s`` simulated at ``dt_s``."""

    target_m: tuple[float, float, float] = (2.0, 2.0, 2.0)
    start_rot: float = math.pi / 4
    duration_s: float = 6.0
    dt_s: float = 0.005
    # R: weights on [x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi] errors
    r_diag: tuple[float, ...] = (1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1)
    # Q: weights on [U1 - m g (N), tau_x, tau_y, tau_z (N m)]
    q_diag: tuple[float, float, float, float] = (0.01, 1.0, 1.0, 1.0)
    diverge_m: float = 20.0
    fail_cost: float = 1.0e4

    def __post_init__(self):
        if len(self.r_diag) != 12 or len(self.q_diag) != 4:
            raise ValueError("r_diag needs 12 weights and q_diag 4")
        if min(self.r_diag) < 0 or min(self.q_diag) < 0:
            raise ValueError("weights must be >= 0")
        if not (self.dt_s > 0 and self.duration_s > self.dt_s):
            raise ValueError("need 0 < dt_s < duration_s")

    def x0(self) -> np.ndarray:
        x = np.zeros(12)
        x[6:12] = self.start_rot
        return x

    def x_target(self) -> np.ndarray:
        x = np.zeros(12)
        x[0:3] = self.target_m
        return x


def population_cost(params: np.ndarray, base: SmcConfig, vehicle: VehicleParams,
                    scenario: Scenario) -> np.ndarray:
    """J (N,) for every row of ``params`` (N, 12) (alpha, k as :attr:`SmcConfig.params`)."""
    params = np.atleast_2d(np.asarray(params, dtype=float))
    n = params.shape[0]
    ctrl = BatchSmc(base, vehicle, params)
    pv = vehicle.vector()
    traj = Hold(scenario.target_m)
    dt = scenario.dt_s
    X = np.tile(scenario.x0(), (n, 1))
    xt = scenario.x_target()
    R = np.asarray(scenario.r_diag)
    Q = np.asarray(scenario.q_diag)
    hover = np.array([vehicle.hover_thrust_n, 0.0, 0.0, 0.0])
    J = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    ref = traj.sample(0.0)
    XT = np.ascontiguousarray(X.T)
    xtc = xt[:, None]
    UT = np.zeros((5, n))
    hov = hover[:, None]
    for k in range(int(round(scenario.duration_s / dt))):
        WT, om = ctrl.update_t(k * dt, XT, ref, dt)
        UT[:4] = WT
        UT[4] = om
        XT = rk4_t(XT, UT, pv, dt)
        E = XT - xtc
        DW = WT - hov
        step = (R @ (E * E) + Q @ (DW * DW)) * dt
        bad = alive & ~(np.isfinite(step) & (np.abs(E[:3]).max(axis=0) < scenario.diverge_m))
        if bad.any():
            J[bad] += scenario.fail_cost
            alive &= ~bad
            XT[:, bad] = xtc     # parked: finite, no further cost
        J[alive] += step[alive]
    return J
