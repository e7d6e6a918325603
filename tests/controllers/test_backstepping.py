"""Paper 1's backstepping (eq. 16-21) on its vehicle, true state: point-to-point tracking, the
Lyapunov decrease of each channel, and the steady z error under a constant z force, which the
design predicts exactly: z1 = -d / (1 + a7 a8) with d = F / m."""

import math

import numpy as np
import pytest

from mavobs.controllers import make_controller
from mavobs.controllers.backstepping import _channel
from mavobs.model import state as S
from mavobs.trajectories import make_trajectory

from ctrl_sim import settling_time  # noqa: E402  (tests/controllers/conftest.py)


@pytest.fixture(scope="module")
def ctrl():
    return make_controller("backstepping", "ireaco2013")


def test_channel_law_makes_lyapunov_derivative_negative():
    """For the double integrator ddq = u, the law gives dV = -a1 z1^2 - a2 z2^2 exactly."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        q_d, dq_d, ddq_d, q, dq = rng.normal(size=5)
        a1, a2 = rng.uniform(0.5, 10, size=2)
        u, _ = _channel(q_d, dq_d, ddq_d, q, dq, a1, a2)
        z1 = q_d - q
        z2 = dq - dq_d - a1 * z1
        dz1 = dq_d - dq
        dz2 = u - ddq_d - a1 * dz1
        assert z1 * dz1 + z2 * dz2 == pytest.approx(-a1 * z1**2 - a2 * z2**2, abs=1e-9)


def test_point_to_point_mission_is_tracked(ctrl, simulate):
    # from rest at the origin: up to the first waypoint first, then on (no step in the reference)
    tr = make_trajectory("waypoints:ireaco2013_p2p", start_m=(0.0, 0.0, 0.0))
    assert tr.sample(0.0).pos_m == pytest.approx([0, 0, 0])
    r = simulate(ctrl, tr, np.zeros(12), tr.duration_s, 0.002)
    err = np.linalg.norm(r["x"][:, S.POS] - r["ref"], axis=1)
    assert err.max() < 0.03           # follows the smooth reference closely all the way
    assert err[-1] < 1e-3              # and ends on the target
    np.testing.assert_allclose(r["x"][-1, S.POS], [1, 1, 1], atol=1e-3)


def test_z_gust_leaves_the_predicted_small_steady_error(ctrl, simulate):
    """A constant -6 N z force (paper 1's 6 N gust, pointing down: an upward 6 N exceeds this
    vehicle's 4.77 N weight, which no non-negative thrust can reject) from t = 10 s."""
    p = ctrl.vehicle
    a7, a8 = ctrl.config.alpha_z
    tr = make_trajectory("hold:0,0,1")
    x0 = S.hover_state((0, 0, 1))
    r = simulate(ctrl, tr, x0, 16.0, 0.002, force_n=(0, 0, -6.0), t_force_s=10.0)
    z = r["x"][:, S.Z]
    predicted = -6.0 / p.mass_kg / (1 + a7 * a8)
    assert abs(z[r["t"] < 10].max() - 1.0) < 1e-6
    assert z[-1] - 1.0 == pytest.approx(predicted, rel=0.02)
    assert abs(z[-1] - 1.0) < 0.25                       # "small"
    # x, y untouched, tracking errors vanish elsewhere
    np.testing.assert_allclose(r["x"][-1, [S.X, S.Y]], 0, atol=1e-6)


def test_attitude_recovers_from_tilted_start(ctrl, simulate):
    x0 = S.hover_state((0, 0, 2))
    x0[S.ATT] = [0.5, -0.4, 0.3]
    r = simulate(ctrl, make_trajectory("hold:0,0,2"), x0, 6.0, 0.002)
    err = r["att"] - r["x"][:, S.ATT]
    for j in range(3):
        assert settling_time(r["t"], err[:, j], 0.01) < 2.5
    np.testing.assert_allclose(r["x"][-1, S.POS], [0, 0, 2], atol=0.02)


def test_outputs_respect_limits(ctrl, simulate):
    """A far target: the tilt asked for stays within max_tilt, thrust within its bounds."""
    r = simulate(ctrl, make_trajectory("hold:30,-30,10"), np.zeros(12), 3.0, 0.002)
    tilt = math.radians(ctrl.config.limits.max_tilt_deg)
    assert np.abs(r["att"][:, :2]).max() <= tilt + 1e-9
    tmax = ctrl.vehicle.max_thrust_n * ctrl.config.limits.thrust_max_frac
    assert r["wrench"][:, 0].max() <= tmax + 1e-9
    assert r["wrench"][:, 0].min() >= 0
