"""Paper 1's observers against their design theory (ireaco2013 eq. 22-33)."""

import numpy as np
import pytest

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from obsplant import offset_start, run

P = load_vehicle("ireaco2013")
X0 = S.hover_state((0.0, 0.0, 1.0))


@pytest.mark.parametrize("name", ["hgo", "smo"])
def test_converges_from_offset_start_on_nominal_plant(name):
    obs = make_observer(name, P)
    t, xs, es = run(obs, P, X0, offset_start(X0), 3.0, jitter=0.3, seed=1)
    err = np.abs(es - xs)
    e0 = np.abs(offset_start(X0) - X0).max()
    late = err[t > 2.0].max()
    assert late < (2e-4 if name == "hgo" else 2e-2) * max(1.0, e0 / 0.3)


def test_hgo_decays_at_the_designed_rate():
    # a1 = 2, a2 = 1: double pole at -1/eps; |e(t)| ~ (1 + t/eps) e^{-t/eps} after peaking
    eps = 0.05
    obs = make_observer("hgo", P, config={"eps": eps})
    t, xs, es = run(obs, P, X0, offset_start(X0), 1.0, dt=0.01, excite=False)
    err = np.linalg.norm(es - xs, axis=1)
    i1, i2 = np.searchsorted(t, 0.3), np.searchsorted(t, 0.6)
    rate = -np.log(err[i2] / err[i1]) / (t[i2] - t[i1])
    predicted = 1.0 / eps - np.log((1 + t[i2] / eps) / (1 + t[i1] / eps)) / (t[i2] - t[i1])
    assert rate == pytest.approx(predicted, rel=0.15)


def test_hgo_steady_error_shrinks_with_eps_as_theory_predicts():
    # unknown constant force d on z: steady e_z = d eps^2 / a2, e_vz = a1 d eps / a2
    force = np.zeros(6)
    force[2] = 0.2
    d = force[2] / P.mass_kg
    errs = []
    for eps in (0.1, 0.05, 0.025):
        obs = make_observer("hgo", P, config={"eps": eps})
        t, xs, es = run(obs, P, X0, X0, 2.0, dist=force, excite=False)
        e = xs[-1] - es[-1]              # paper 1's e = x - x^
        # (position: 10 %, the O(eps^2) error meets the FOH interpolation error at small eps)
        assert e[S.Z] == pytest.approx(d * eps**2 / 1.0, rel=0.10)
        assert e[S.VZ] == pytest.approx(2.0 * d * eps / 1.0, rel=0.05)
        errs.append(abs(e[S.VZ]))
    assert errs[0] > errs[1] > errs[2]


def test_smo_reaches_the_sliding_surface_within_its_bound():
    obs = make_observer("smo", P)
    lam1 = 2.0
    xh = X0.copy()
    eq0 = {S.X: 0.3, S.Y: -0.25, S.Z: 0.2, S.PHI: 0.05, S.THETA: -0.04, S.PSI: 0.06}
    edq0 = 0.3                      # same sign as e_q: the hard case of eq. 32
    for (q, dq) in S.CHANNELS:
        xh[q] -= eq0[q]                               # e = x - x^ = eq0
        xh[dq] -= edq0 * np.sign(eq0[q])
    dt = 0.01
    t, xs, es = run(obs, P, X0, xh, 2.0, dt=dt, excite=False)
    e = xs - es
    band = 2.0 * lam1 * obs.config.max_substep_s
    for c, (q, dq) in enumerate(S.CHANNELS):
        bound = obs.reaching_time_bound(eq0[q], edq0, c)
        inside = np.abs(e[:, q]) <= band
        k = int(np.argmax(inside))
        assert inside[k], f"{S.STATE_NAMES[q]} never reached the surface"
        assert t[k] <= bound + dt, (S.STATE_NAMES[q], t[k], bound)
        # once on the surface with lambda1 > |e_dq| (eq. 32's condition) it stays there
        ok = inside & (np.abs(e[:, dq]) < 0.8 * lam1)
        j = int(np.argmax(ok))
        assert ok[j] and t[j] < 1.0
        assert np.all(np.abs(e[j:, q]) <= band)
        # on the surface e_dq decays at lambda2/lambda1 = 10 1/s
        assert abs(e[-1, dq]) < 0.05 * edq0


def test_smo_boundary_layer_option_removes_chattering():
    cfg = {"boundary_layer": 0.01}
    sign, sat = make_observer("smo", P), make_observer("smo", P, config=cfg)
    chat = []
    for obs in (sign, sat):
        t, xs, es = run(obs, P, X0, offset_start(X0), 3.0, excite=False)
        chat.append(np.abs(np.diff(es[t > 2.0][:, S.VX])).max())
    assert chat[1] < chat[0]
