"""Every observer through the contract of mavobs.observers.base: shapes, NaN / shape / dt
rejection leaving the state unchanged, variable dt, reset, registry errors."""

import copy

import numpy as np
import pytest

from mavobs import config
from mavobs.model import dynamics, state as S
from mavobs.model.params import load_vehicle
from mavobs.observers import OBSERVERS, make_observer
from mavobs.observers.base import Estimate, ObserverInputError

VEHICLE = load_vehicle("ekbf_smc")


def _inputs(k):
    u = dynamics.hover_input(VEHICLE)
    u[S.U_TAU_X] = 1e-4 * np.sin(k)
    y = S.hover_state((0.1 * k, 0.0, 1.0))
    y[S.PHI] = 0.01 * np.sin(k)
    return y, u


def test_registry_lists_every_observer():
    assert set(OBSERVERS) >= {"hgo", "smo", "ekbf"}


def test_unknown_name_is_one_line_config_error():
    with pytest.raises(config.ConfigError) as exc:
        make_observer("kalman9000", VEHICLE)
    msg = str(exc.value)
    assert "\n" not in msg and all(n in msg for n in OBSERVERS)


@pytest.mark.parametrize("name", OBSERVERS)
def test_contract(name):
    obs = make_observer(name, VEHICLE)
    assert obs.mask.shape == (12,) and obs.mask.dtype == bool
    x0 = S.hover_state((0.0, 0.0, 1.0))
    obs.reset(x0)
    rng = np.random.default_rng(3)
    ests = []
    for k in range(30):
        y, u = _inputs(k)
        y = np.where(obs.mask, y, np.nan)          # unmeasured entries may be NaN
        dt = 0.02 * (1.0 + 0.5 * rng.uniform(-1, 1))   # variable dt
        est = obs.step(y, u, dt)
        assert isinstance(est, Estimate)
        assert est.x.shape == (12,) and np.all(np.isfinite(est.x))
        assert est.innovation.shape == (12,)
        assert np.all(est.innovation[~obs.mask] == 0.0)
        assert est.P is None or (est.P.shape == (12, 12) and np.allclose(est.P, est.P.T))
        assert est.disturbance is None or np.all(np.isfinite(est.disturbance))
        ests.append(est.x)
    # a long step (5x nominal) and a tiny one both work
    obs.step(*_inputs(31), 0.1)
    obs.step(*_inputs(32), 1e-4)

    # bad inputs are rejected and leave the state unchanged
    y, u = _inputs(40)
    ref = copy.deepcopy(obs)
    y_nan = y.copy()
    y_nan[np.flatnonzero(obs.mask)[0]] = np.nan
    bad = [(y_nan, u, 0.02), (y, np.full(5, np.nan), 0.02), (y[:6], u, 0.02),
           (y, u[:4], 0.02), (y, u, 0.0), (y, u, -0.01), (y, u, float("nan")), (y, u, "x")]
    for args in bad:
        with pytest.raises(ObserverInputError) as exc:
            obs.step(*args)
        assert "\n" not in str(exc.value)
    a = obs.step(y, u, 0.02)
    b = ref.step(y, u, 0.02)
    np.testing.assert_array_equal(a.x, b.x)

    # reset starts over: same first estimate as a fresh observer
    fresh = make_observer(name, VEHICLE)
    for o in (obs, fresh):
        o.reset(x0)
    y, u = _inputs(0)
    np.testing.assert_allclose(obs.step(y, u, 0.02).x, fresh.step(y, u, 0.02).x, atol=1e-12)
    with pytest.raises(ObserverInputError):
        obs.reset(np.full(12, np.nan))


@pytest.mark.parametrize("name", OBSERVERS)
def test_shipped_config_loads_and_unknown_keys_fail(name):
    obs = make_observer(name, VEHICLE)
    cls = type(obs.config)
    assert config.load(cls, "observers", name) == obs.config
    with pytest.raises(config.ConfigError):
        make_observer(name, VEHICLE, config={"no_such_key": 1})


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_keeps_no_reference_to_callers_arrays(name):
    a, b = make_observer(name, VEHICLE), make_observer(name, VEHICLE)
    x0 = S.hover_state((0.0, 0.0, 1.0))
    a.reset(x0)
    b.reset(x0)
    for k in range(5):
        y, u = _inputs(k)
        ya, ua = y.copy(), u.copy()
        ea = a.step(ya, ua, 0.02)
        b.step(y, u, 0.02)
        ya[:] = 99.0                       # the caller reuses its buffers
        ua[:] = 0.0
        ea.x[:] = -5.0                     # and scribbles on the estimate
        np.testing.assert_array_equal(a.x, b.x)
        assert np.all(np.isfinite(a.x))
