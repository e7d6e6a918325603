"""Paper 4's observers (smfo2023 eq. 9-40): the discretised hover model against the printed
entries, the Lyapunov Q2, convergence and disturbance reconstruction, alpha = 1 == SMCO."""

import numpy as np
import pytest

from mavobs.model import dynamics, state as S
from mavobs.model.integrators import rk4_step
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from mavobs.observers.linear_hover import hover_model_discrete
from mavobs.observers.smco import SMCOConfig, lyapunov_q2
from obsplant import offset_start

P = load_vehicle("smfo2023")
X0 = S.hover_state((0.0, 0.0, 1.0))
I = S.STATE_NAMES.index


def test_discrete_hover_model_matches_printed_entries_of_eq9():
    ak, bk = hover_model_discrete(P, 0.025)
    for q, dq in S.CHANNELS:
        assert ak[q, dq] == pytest.approx(0.025, abs=1e-12)          # A1.., printed 0.025
    g = P.g_m_s2
    assert ak[I("x"), I("theta")] == pytest.approx(30.66e-4, abs=5e-7)   # g Ts^2 / 2
    assert ak[I("vx"), I("dtheta")] == pytest.approx(30.66e-4, abs=5e-7)
    assert ak[I("y"), I("phi")] == pytest.approx(-30.66e-4, abs=5e-7)
    assert ak[I("vy"), I("dphi")] == pytest.approx(-30.66e-4, abs=5e-7)
    assert ak[I("vx"), I("theta")] == pytest.approx(0.2453, abs=5e-5)     # g Ts
    assert ak[I("vy"), I("phi")] == pytest.approx(-0.2453, abs=5e-5)
    assert ak[I("x"), I("dtheta")] == pytest.approx(2.5e-5, abs=1e-6)     # g Ts^3 / 6
    assert ak[I("x"), I("dtheta")] == pytest.approx(g * 0.025**3 / 6, rel=1e-9)
    np.testing.assert_allclose(np.diag(ak), 1.0)


def test_q2_is_the_lyapunov_solution_printed_in_eq30():
    printed = [0.25, 0.1667, 0.125, 0.1, 0.0833, 0.0714, 0.0625, 0.0556, 0.05, 0.0455,
               0.1667, 0.1]                    # the text's 0.455 is a typo for 0.0455
    q2 = lyapunov_q2(SMCOConfig().f22s_diag)
    np.testing.assert_allclose(np.diag(q2), printed, atol=6e-5)
    assert np.allclose(q2, np.diag(np.diag(q2)))


def test_gains_follow_eq20_and_printed_gl_diagonal():
    obs = make_observer("smco", P)
    np.testing.assert_allclose(obs.A - obs.Gl, obs.F22s)
    # the printed Gl (eq. 28) has diagonal 1 - F22s: the discrete Ak's diagonal minus F22s
    printed = [3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 4, 6]
    f = np.asarray(SMCOConfig().f22s_diag)
    np.testing.assert_allclose(1.0 - f, printed)
    np.testing.assert_allclose(obs.Gnl, np.eye(12))


def _run(obs, t_end, force_z=lambda t: 0.0, dt=0.025, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    x = X0.copy()
    obs.reset(offset_start(X0, 0.1, 0.05, 0.02, 0.01))
    t = 0.0
    out = []
    u = dynamics.hover_input(P)
    while t < t_end:
        dtk = dt * (1 + jitter * rng.uniform(-1, 1))
        for _ in range(5):
            dist = np.zeros(6)
            dist[2] = force_z(t)
            x = rk4_step(dynamics.f, t, x, dtk / 5, u, P, dist)
            t += dtk / 5
        est = obs.step(x, u, dtk)
        out.append((t, np.abs(est.x - x).max(), est.disturbance[S.VZ], force_z(t) / P.mass_kg))
    return np.array(out)


@pytest.mark.parametrize("name", ["smco", "smfo"])
def test_converges_and_reconstructs_a_thrust_disturbance(name):
    # the paper's setting: uniform Ts = 25 ms
    obs = make_observer(name, P)
    r = _run(obs, 8.0, force_z=lambda t: 1.0 * np.sin(2 * np.pi * t / 4))
    late = r[r[:, 0] > 4.0]
    # discrete unit-vector injection: state error within the chattering band ~ rho h
    band = obs.config.rho * 0.025 * 1.2
    assert late[:, 1].max() < band
    amp = 1.0 / P.mass_kg
    rms = np.sqrt(np.mean((late[:, 2] - late[:, 3]) ** 2))
    assert rms < 0.25 * amp
    assert np.corrcoef(late[:, 2], late[:, 3])[0, 1] > 0.97


@pytest.mark.parametrize("name", ["smco", "smfo"])
def test_jittered_dt_keeps_sliding_but_wants_a_slower_filter(name):
    # tau = 0.02 s < Ts hardly filters v; with 20 % dt jitter the discrete chattering is
    # irregular and the reconstruction gets noisy (measured, documented); tau = 0.1 s fixes it
    for tau, min_corr in ((0.02, 0.7), (0.1, 0.95)):
        obs = make_observer(name, P, config=dict(SMCOConfig().__dict__, tau_s=tau)
                            if name == "smco" else {"tau_s": tau})
        r = _run(obs, 8.0, force_z=lambda t: 1.0 * np.sin(2 * np.pi * t / 4), jitter=0.2,
                 seed=4)
        late = r[r[:, 0] > 4.0]
        assert late[:, 1].max() < obs.config.rho * 0.025 * 1.5 * 1.2
        assert np.corrcoef(late[:, 2], late[:, 3])[0, 1] > min_corr


def test_alpha_one_reproduces_smco_to_numerical_precision():
    smco = make_observer("smco", P)
    cfg = dict(SMCOConfig().__dict__, alpha=1.0, memory=50)
    smfo = make_observer("smfo", P, config=cfg)
    rng = np.random.default_rng(11)
    for o in (smco, smfo):
        o.reset(offset_start(X0, 0.1, 0.05, 0.02, 0.01))
    u = dynamics.hover_input(P)
    for k in range(300):
        y = X0 + 0.01 * rng.standard_normal(12)
        dt = 0.025 * (1 + 0.5 * rng.uniform(-1, 1)) * (3 if k == 100 else 1)
        a, b = smco.step(y, u, dt), smfo.step(y, u, dt)
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.disturbance, a.disturbance, rtol=0, atol=1e-12)


def test_smfo_rejects_partial_masks():
    from mavobs.config import ConfigError
    with pytest.raises(ConfigError):
        make_observer("smfo", P, mask=S.MASK_POSE)


def test_error_equation_reconstruction_is_unbiased_for_a_constant_disturbance():
    # Euler at 25 ms: e(k+1) = (I + h F22s) e(k) + h (v(k) - w(k)). With e bounded, averaging
    # over the chattering gives mean(v) + F22s mean(e) = mean(w) = D xi exactly: the filtered
    # v + F22s e is unbiased, the filtered v alone (eq. 24 literally) is not (e is not centred).
    f_n = 1.0
    want = f_n / P.mass_kg
    means = {}
    for mode in ("error_equation", "v"):
        obs = make_observer("smco", P, config=dict(SMCOConfig().__dict__, reconstruction=mode))
        r = _run(obs, 6.0, force_z=lambda t: f_n)
        means[mode] = r[r[:, 0] > 3.0, 2].mean()
    assert means["error_equation"] == pytest.approx(want, rel=1e-4)   # measured: 1e-15
    assert means["v"] < 0.95 * want


def test_error_equation_reconstruction_tracks_a_sine_at_unit_gain():
    # least-squares gain of the estimate on the truth (sine, 25 ms): about 1 for v + F22s e,
    # clearly below 1 for v alone (the discrete chattering's offset grows with the disturbance)
    gains = {}
    for mode in ("error_equation", "v"):
        obs = make_observer("smco", P, config=dict(SMCOConfig().__dict__, reconstruction=mode))
        r = _run(obs, 8.0, force_z=lambda t: 2.0 * np.sin(2 * np.pi * t / 4))
        late = r[r[:, 0] > 2.0]
        gains[mode] = np.polyfit(late[:, 3], late[:, 2], 1)[0]
    assert gains["error_equation"] == pytest.approx(1.0, abs=0.03)
    assert gains["v"] < 0.92


def test_reconstruction_mode_is_checked():
    from mavobs.config import ConfigError
    with pytest.raises(ConfigError):
        SMCOConfig(reconstruction="bogus")
