"""The SMFO's order alpha over the range paper 4's Definition 3 allows (alpha >= 0), with the
bound the finite memory needs (alpha < 2): the observer's own GL weights integrate to the
closed form, alpha = 0 is eq. 35's I^0 f = f, alpha slightly above 1 converges and
reconstructs, and values outside 0..2 are one-line config errors (also through the CLI)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from obsplant import offset_start

from mavobs import cli
from mavobs.config import CONFIG_DIR, ConfigError
from mavobs.model import dynamics
from mavobs.model import state as S
from mavobs.model.integrators import rk4_step
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from mavobs.observers.fractional import ring_weighted_sum
from mavobs.observers.smfo import ALPHA_MAX, SMFOConfig

P = load_vehicle("smfo2023")
X0 = S.hover_state((0.0, 0.0, 1.0))


def _smfo(alpha, memory=1000, **kw):
    return make_observer("smfo", P, config=dict(SMFOConfig().__dict__, alpha=alpha,
                                                memory=memory, **kw))


def _integrate_with_observer_weights(obs, beta, h, t_end):
    """x_n = x_{n-1} + h^alpha sum_k c_k g_{n-1-k} with the observer's own weights and ring
    buffer kernel (the SMFO's update), g(t) = t^beta."""
    a = obs.config.alpha
    L = obs._weights.size
    buf, out = np.zeros((L, 1)), np.zeros(1)
    n = round(t_end / h)
    x, head, count = 0.0, -1, 0
    for k in range(n):
        head = (head + 1) % L
        buf[head, 0] = (k * h) ** beta
        count = min(count + 1, L)
        ring_weighted_sum(buf, head, count, obs._weights, out)
        x += h**a * out[0]
    return x


@pytest.mark.parametrize("alpha", [1.001, 1.01, 1.3, 1.7])
@pytest.mark.parametrize("beta", [0.0, 1.0])
def test_order_above_one_integrates_to_the_closed_form(alpha, beta):
    # RL integral of t^beta: Gamma(beta + 1)/Gamma(beta + alpha + 1) t^(beta + alpha), first
    # order in h (left-point samples), memory holding the whole run
    t = 1.0
    exact = math.gamma(beta + 1) / math.gamma(beta + alpha + 1) * t ** (beta + alpha)
    obs = _smfo(alpha, memory=1001)
    e1 = abs(_integrate_with_observer_weights(obs, beta, 2e-3, t) - exact)
    e2 = abs(_integrate_with_observer_weights(obs, beta, 1e-3, t) - exact)
    assert e2 <= 3e-3 * exact
    assert e1 / e2 == pytest.approx(2.0, rel=0.15)


def test_order_zero_is_the_identity_of_eq35():
    # I^0 f = f: x_n = g_{n-1} (the newest sample), for any memory >= 2
    obs = _smfo(0.0, memory=5)
    assert obs._weights[:3].tolist() == [1.0, -1.0, 0.0]
    for beta in (0.0, 1.0, 2.0):
        x = _integrate_with_observer_weights(obs, beta, 0.01, 1.0)
        assert x == pytest.approx(0.99 ** beta, rel=1e-9)
    assert obs.truncation_bound(0.025) == 0.0


def test_truncation_bound_above_one_needs_the_run_length():
    obs = _smfo(1.01, memory=100)
    h = 0.025
    assert math.isinf(obs.truncation_bound(h))
    assert obs.truncation_bound(h, steps=100) == 0.0
    b = obs.truncation_bound(h, steps=2000)
    # the bound holds: full memory vs 100 samples on g = 1 over 2000 steps
    full, short = _smfo(1.01, memory=2001), obs
    xf = _integrate_with_observer_weights(full, 0.0, h, 2000 * h)
    xs = _integrate_with_observer_weights(short, 0.0, h, 2000 * h)
    per_step = abs(xf - xs) / 2000
    assert 0.0 < per_step <= b
    assert obs.truncation_bound(h, steps=4000) > b      # it grows with the run (not summable)


def _run(obs, t_end, amp_n):
    obs.reset(offset_start(X0, 0.1, 0.05, 0.02, 0.01))
    x, t, dt, out = X0.copy(), 0.0, 0.025, []
    u = dynamics.hover_input(P)
    while t < t_end:
        f = amp_n * np.sin(2 * np.pi * t / 4)
        for _ in range(5):
            dist = np.zeros(6)
            dist[2] = amp_n * np.sin(2 * np.pi * t / 4)
            x = rk4_step(dynamics.f, t, x, dt / 5, u, P, dist)
            t += dt / 5
        est = obs.step(x, u, dt)
        out.append((t, np.abs(est.x - x).max(), est.disturbance[S.VZ], f / P.mass_kg))
    return np.array(out)


@pytest.mark.parametrize("alpha", [1.001, 1.01])
def test_order_slightly_above_one_converges_and_reconstructs(alpha):
    r = _run(_smfo(alpha), 8.0, 1.0)
    late = r[r[:, 0] > 4.0]
    assert late[:, 1].max() < _smfo(alpha).config.rho * 0.025 * 1.2
    assert np.corrcoef(late[:, 2], late[:, 3])[0, 1] > 0.97


def test_alpha_one_still_the_smco_and_default_unchanged():
    assert SMFOConfig().alpha == 0.95
    a, b = make_observer("smco", P), _smfo(1.0, memory=50)
    for o in (a, b):
        o.reset(offset_start(X0, 0.1, 0.05, 0.02, 0.01))
    u = dynamics.hover_input(P)
    for _ in range(100):
        ea, eb = a.step(X0, u, 0.025), b.step(X0, u, 0.025)
        np.testing.assert_allclose(eb.x, ea.x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("alpha", [-0.1, ALPHA_MAX, 2.5, float("nan"), float("inf")])
def test_alpha_outside_zero_to_two_is_a_config_error(alpha):
    with pytest.raises(ConfigError, match=r"smfo\.alpha: must be in 0\.\.2"):
        SMFOConfig(alpha=alpha)


@pytest.mark.parametrize("value", ["2.0", "-0.5"])
def test_alpha_out_of_range_is_one_line_exit_2_through_the_cli(tmp_path, capsys, value):
    text = (CONFIG_DIR / "observers" / "smfo.toml").read_text()
    path = tmp_path / "smfo_bad.toml"
    path.write_text(re.sub(r"(?m)^alpha\s*=.*$", f"alpha = {value}", text))
    rc = cli.main(["run", "--connect", "udpin:127.0.0.1:0", "--observer", "smfo",
                   "--observer-config", str(path), "--heartbeat-timeout", "0.2", "--quiet"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert str(path) in lines[0] and "alpha" in lines[0] and "0..2" in lines[0], lines[0]
