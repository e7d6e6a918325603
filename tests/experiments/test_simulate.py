"""mavobs.simulate: the closed-loop runner, checked with test doubles against closed forms."""


import numpy as np
import pytest

from mavobs.controllers.base import Command
from mavobs.model.disturbances import Gust, InputDisturbance
from mavobs.model.params import load_vehicle
from mavobs.model.state import MASK_FULL, VZ, Z, hover_state
from mavobs.observers.base import Estimate, check_step_args
from mavobs.simulate import hold_reference, simulate


class PassThrough:
    """Test double: the estimate is the last measurement (all states measured)."""

    mask = MASK_FULL

    def __init__(self):
        self.steps = []

    def reset(self, x0, P0=None):
        self.x = np.array(x0, dtype=float)

    def step(self, y, u, dt):
        y, u, dt = check_step_args(y, u, dt, self.mask)
        self.steps.append((u.copy(), dt))
        self.x = y.copy()
        return Estimate(self.x.copy(), None, np.zeros(12), None)


class AltitudePD:
    """Test double: hover thrust plus a PD on z (no attitude control needed when level)."""

    def __init__(self, p):
        self.p = p

    def reset(self):
        pass

    def update(self, t, x, ref, dt):
        m, g = self.p.mass_kg, self.p.g_m_s2
        u1 = m * (g + 4.0 * (ref.pos_m[2] - x[Z]) - 4.0 * x[VZ])
        w = np.array([u1, 0.0, 0.0, 0.0])
        return Command(w, np.zeros(3), np.zeros(3), u1)


P = load_vehicle("ireaco2013")


def test_open_loop_hover_stays_at_rest():
    x0 = hover_state((1.0, 2.0, 3.0))
    res = simulate(P, PassThrough(), None, None, x0, x0, 1.0, observer_dt=0.01)
    assert res.t.shape == (101,) and res.x.shape == (101, 12)
    assert np.allclose(res.t[1] - res.t[0], 0.01)
    np.testing.assert_allclose(res.x, np.tile(x0, (101, 1)), atol=1e-9)
    assert not res.diverged


def test_gust_open_loop_matches_closed_form():
    # hover thrust cancels gravity; a 6 N z gust from t = 0.5 s: z = 1/2 (F/m) (t - 0.5)^2
    x0 = hover_state()
    res = simulate(P, PassThrough(), None, None, x0, x0, 1.5, observer_dt=0.01,
                   gusts=[Gust((0.0, 0.0, 6.0), start_s=0.5)])
    tt = np.clip(res.t - 0.5, 0.0, None)
    # drag Kdt*v is tiny (6e-4 N s/m): 1e-3 relative tolerance
    np.testing.assert_allclose(res.x[:, Z], 0.5 * 6.0 / P.mass_kg * tt**2, rtol=2e-3, atol=1e-9)
    assert res.dist[-1, 2] == 6.0 and res.dist[0, 2] == 0.0


def test_input_disturbance_reaches_plant_not_observer():
    x0 = hover_state()
    obs = PassThrough()
    xi = InputDisturbance(channel=0, shape="square", amplitude=1.0, period_s=10.0)
    res = simulate(P, obs, None, None, x0, x0, 1.0, observer_dt=0.01, input_disturbances=[xi])
    # +1 N for 1 s on U1: z = t^2 / (2 m)
    assert res.x[-1, Z] == pytest.approx(1.0 / (2 * P.mass_kg), rel=2e-3)
    np.testing.assert_allclose(res.xi[:, 0], 1.0)
    # the observer saw the commanded hover input, never the disturbance
    assert all(u[0] == pytest.approx(P.hover_thrust_n) for u, _ in obs.steps)
    assert all(dt == pytest.approx(0.01) for _, dt in obs.steps)


def test_closed_loop_rates_and_seeded_noise():
    x0 = hover_state()
    ref = hold_reference((0.0, 0.0, 1.0))
    run = lambda seed: simulate(P, PassThrough(), AltitudePD(P), ref, x0, x0, 5.0,
                                observer_dt=0.005, control_dt=0.01, noise_std=0.01, seed=seed)
    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)
    assert np.std(a.y[:, 0] - a.x[:, 0]) == pytest.approx(0.01, rel=0.1)
    assert abs(a.x[-1, Z] - 1.0) < 0.05   # PD on the noisy measurement reaches the set point
    # commanded input changes only on control ticks (every second observer row)
    du = np.diff(a.u[:, 0])
    assert np.all(du[0::2] == 0.0)


def test_rotor_actuator_hover_and_bad_rates():
    x0 = hover_state()
    res = simulate(P, PassThrough(), AltitudePD(P), hold_reference(), x0, x0, 0.5,
                   observer_dt=0.01, actuator="rotors")
    assert np.max(np.abs(res.x)) < 1e-6
    with pytest.raises(ValueError):
        simulate(P, PassThrough(), None, None, x0, x0, 0.1, observer_dt=0.0015)


def test_divergence_is_reported_not_raised():
    class Bad(PassThrough):
        def step(self, y, u, dt):
            return Estimate(np.full(12, np.nan), None, np.zeros(12), None)

    x0 = hover_state()
    res = simulate(P, Bad(), None, None, x0, x0, 1.0, observer_dt=0.01)
    assert res.diverged and "diverged" in res.reason
    assert res.t.size == 1


def test_no_observer_feeds_the_measurement_through():
    x0 = hover_state()
    res = simulate(P, None, AltitudePD(P), hold_reference((0.0, 0.0, 0.5)), x0, x0, 3.0,
                   observer_dt=0.01, noise_std=0.001, seed=3)
    np.testing.assert_array_equal(res.x_hat[1:], res.y[1:])
    assert res.d_hat is None
    assert abs(res.x[-1, Z] - 0.5) < 0.02
