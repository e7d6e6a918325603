"""The GA's batched plant and batched SMC equal the scalar originals member by member."""

import numpy as np
import pytest

from mavobs.controllers import make_controller
from mavobs.model import dynamics
from mavobs.model.params import load_vehicle
from mavobs.trajectories import make_trajectory
from mavobs.tune.batched_dynamics import deriv_batch, rk4_batch
from mavobs.tune.batched_smc import BatchSmc
from mavobs.model.integrators import rk4_step


def test_batched_dynamics_equals_model_row_by_row():
    rng = np.random.default_rng(0)
    for name in ("ekbf_smc", "ireaco2013"):      # with quadratic drag, with linear drag
        p = load_vehicle(name)
        X = rng.normal(size=(7, 12))
        U = rng.normal(size=(7, 5)) + [p.hover_thrust_n, 0, 0, 0, 0]
        D = rng.normal(size=(7, 6))
        out = deriv_batch(X, U, p.vector(), D)
        step = rk4_batch(X, U, p.vector(), 0.01, D)
        for i in range(7):
            np.testing.assert_allclose(out[i], dynamics.f(0, X[i], U[i], p, D[i]), rtol=1e-13,
                                       atol=1e-13)
            np.testing.assert_allclose(step[i], rk4_step(dynamics.f, 0, X[i], 0.01, U[i], p, D[i]),
                                       rtol=1e-12, atol=1e-13)


def test_batched_smc_equals_scalar_controller_in_closed_loop():
    rng = np.random.default_rng(1)
    base = make_controller("smc", "ekbf_smc")
    p = base.vehicle
    n = 5
    P = base.config.params * rng.uniform(0.5, 1.5, size=(n, 12))
    for cfg in (base.config, make_controller("smc", p, "smc_sign").config):
        batch = BatchSmc(cfg, p, P)
        scalar = [make_controller("smc", p, cfg.with_params(P[i])) for i in range(n)]
        X = rng.normal(scale=0.3, size=(n, 12))
        traj = make_trajectory("hold:2,2,2")
        for k in range(60):
            t = k * 0.005
            ref = traj.sample(t)
            W, om = batch.update(t, X, ref, 0.005)
            for i in range(n):
                c = scalar[i].update(t, X[i], ref, 0.005)
                np.testing.assert_allclose(W[i], c.wrench, rtol=1e-9, atol=1e-12)
            X = rk4_batch(X, np.c_[W, om], p.vector(), 0.005)


def test_batched_allocation_with_zero_torque_components_matches_scalar():
    """Pure roll torque (tau_y = tau_z = 0) leaves two rotors' deltas exactly zero: they must
    not constrain the scaling (a zero delta once made the batched allocator drop the torque)."""
    base = make_controller("smc", "ekbf_smc")
    p = base.vehicle
    b = BatchSmc(base.config, p, base.config.params[None, :])
    for tx in (0.0, 0.05, 5.0):
        base_w2 = np.full((1, 4), 0.25 * p.hover_thrust_n / p.thrust_coeff_n_s2)
        drp = tx * b.minv[:, 1][None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = b._scale(base_w2, drp)[0]
        wrench, _ = base.alloc.allocate(p.hover_thrust_n, tx, 0.0, 0.0)
        assert wrench[1] == pytest.approx(s * tx, rel=1e-9, abs=1e-12)
