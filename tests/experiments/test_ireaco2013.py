"""Paper 1's claims on the real scenario (configs/experiments/ireaco2013.toml, 25 s, 1 kHz).

Tolerances are the scenario's (stated in the table's "paper" column). Where our implementation
does not reproduce the paper, the test asserts what we measure, with the reason."""

import numpy as np
import pytest

from mavobs.experiments import ireaco2013


@pytest.fixture(scope="module")
def out():
    o = ireaco2013.run(seed=0)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def rows(out, text):
    r = [c for c in out.claims if text in c.claim]
    assert r, f"no claim row containing {text!r}"
    return r


def test_both_observers_converge_before_the_gust(out):
    for c in rows(out, "+ backstepping converge"):
        assert c.holds, c
    sc = ireaco2013.load()
    for name in ("hgo", "smo"):
        assert out.numbers[f"{name}_est_before_gust"] < sc.converge_est_tol
        assert out.numbers[f"{name}_track_before_gust"] < sc.converge_track_tol_m


def test_gust_xy_vanish_z_steady(out):
    sc = ireaco2013.load()
    for name in ("hgo", "smo"):
        assert out.numbers[f"{name}_xy_after_gust"] < sc.xy_tol_m
        # steady: the z error is constant over the last window ...
        assert out.numbers[f"{name}_z_drift_after_gust"] < sc.z_steady_drift_m
        # ... and positive (the downward gust holds the vehicle below its reference). The paper
        # calls it "near zero"; with the shipped backstepping gains we measure about 0.5 m
        # (the estimate's own velocity bias under the unknown 12.3 m/s^2 adds to it), above
        # our 0.25 m "small" tolerance: that row reports NO, and we assert the measured range.
        ez = out.numbers[f"{name}_z_after_gust"]
        assert 0.0 < ez < 1.0
    for c in rows(out, "errors vanish and the z error is constant"):
        assert c.holds, c
    for c in rows(out, "that steady z error is small"):
        assert c.holds == (0 < abs(float(c.measured.split()[2])) <= sc.z_steady_max_m)


def test_upward_gust_cannot_be_held(out):
    # +6 N > weight 4.77 N: the rotors cannot pull down, the vehicle climbs away
    assert out.numbers["upward_z_error_m"] < -10.0
    assert not rows(out, "pointing UP")[0].holds


def _z(v):
    a = np.atleast_1d(np.asarray(v, dtype=float))   # channel order phi, theta, psi, x, y, z
    return float(a[5] if a.size == 6 else a[0])


def test_velocity_biases_follow_the_observer_formulas(out):
    # Under the gust the model copy misses d = F_z/m; the steady vz estimation bias is
    # a1 eps / a2 |d| for the HGO and lambda1 / lambda2 |d| for the SMO on its sliding surface
    # (see mavobs/experiments/ireaco2013.py). Checked within 10 % against the shipped configs.
    from mavobs.model.params import load_vehicle
    from mavobs.observers import make_observer

    sc = ireaco2013.load()
    veh = load_vehicle(sc.vehicle)
    d = abs(sc.gust_force_n[2]) / veh.mass_kg
    h = make_observer("hgo", veh).config
    s = make_observer("smo", veh).config
    pred = {"hgo": _z(h.a1) * h.eps / _z(h.a2) * d, "smo": _z(s.lambda1) / _z(s.lambda2) * d}
    for name, p in pred.items():
        assert abs(out.numbers[f"{name}_vz_bias_after_gust"]) == pytest.approx(p, rel=0.1), name
    out.numbers["predicted_vz_bias"] = pred


def test_smo_vs_hgo_rms(out):
    # The paper: the SMO estimates better than the HGO. Reproduced with the shipped gains, where
    # the SMO's bias factor lambda1/lambda2 is below the HGO's a1 eps/a2 (the test above): the
    # claim rows must say so, and the RMS ratio must follow the bias ratio (the bias under the
    # gust dominates the RMS), within 10 %.
    sc = ireaco2013.load()
    for key in ("run", "after"):
        rel = out.numbers[f"rms_rel_{key}"]
        c = next(c for c in rows(out, "SMO estimation error smaller")
                 if ("over the run" in c.claim) == (key == "run"))
        assert c.holds == (rel < -sc.better_margin)
    b = out.numbers["smo_vz_bias_after_gust"] / out.numbers["hgo_vz_bias_after_gust"]
    assert 1 + out.numbers["rms_rel_after"] == pytest.approx(abs(b), rel=0.1)
