"""Paper 1 (ireaco2013): the claims rows (paper's words, keys, why), the readings, and the
closed forms the steady errors follow, on --quick runs (8 s, gust at 5 s, 1 kHz).

The expectations are computed here from the configs and the closed forms of
mavobs/experiments/ireaco2013_analysis.py, never copied from a run: a row that holds must hold
because its measured number is inside its stated band, and that number must be the one the
closed form predicts."""

import json
import math

import numpy as np
import pytest

from mavobs import cli, config
from mavobs.experiments import claims, ireaco2013
from mavobs.experiments import ireaco2013_analysis as an
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer

KEYS = {"hgo-converge", "hgo-gust-xy-vanish", "hgo-gust-z-constant", "hgo-gust-z-near-zero",
        "hgo-angles-zero", "hgo-gust-obs-error-zero", "hgo-smaller-eps", "smo-no-wind-converge",
        "smo-gust-robust", "smo-finite-time-reaching", "smo-step2-finite-time",
        "no-wind-smo-better", "gust-smo-better", "gust-smo-better-attitude"}
BEYOND = {"upward-gust", "hgo-closed-form", "smo-closed-form", "after-gust-smo-better"}


@pytest.fixture(scope="module")
def out():
    return ireaco2013.run(quick=True)


def row(out, key):
    r = [c for c in out.claims if c.key == key]
    assert len(r) == 1, f"no single row {key!r}"
    return r[0]


def _gain(v, c=5):
    return float(np.broadcast_to(np.asarray(v, dtype=float), (6,))[c])


def _predicted(sc, name):
    """(vz bias m/s, z error m) of observer ``name`` from the closed forms and the configs."""
    veh = load_vehicle(sc.vehicle)
    d = abs(sc.gust_force_n[2]) / veh.mass_kg
    if name == "hgo":
        h = make_observer("hgo", veh).config
        b, p = _gain(h.a1) * sc.hgo_eps / _gain(h.a2), sc.hgo_eps ** 2 / _gain(h.a2)
    else:
        s = make_observer("smo", veh).config
        b, p = _gain(s.lambda1) / _gain(s.lambda2), 0.0
    a = sc.alpha_z
    return b * d, d * (1 + 2 * a * b) / (1 + a * a) + d * p


def test_rows_carry_the_papers_words_and_why(out):
    keys = {c.key for c in out.paper_claims()}
    assert keys == KEYS
    assert {c.key for c in out.extra_rows()} == BEYOND
    for c in out.claims:
        assert not c.measured.startswith("blocked:"), c
    for c in out.paper_claims():
        assert c.quote and c.where and c.condition, c.key
        if not c.holds:
            assert c.why.startswith(claims.WHY_KINDS), (c.key, c.why)
        else:
            assert c.why == ""
    # the upward gust (6 N > the 4.77 N weight) is not a claim of the paper, and cannot hold
    up = row(out, "upward-gust")
    assert up.beyond and not up.holds and out.numbers["upward_z_error_m"] < -1.0


def test_readings_declared_and_applied():
    rd = ireaco2013.readings()
    assert set(rd) == {"hgo_eps", "alpha_z", "near_zero_frac"}
    sc = ireaco2013.load()
    for name, r in rd.items():
        assert getattr(sc, name) == r.value and r.lo <= r.value <= r.hi
        assert len(r.justification) > 100 and len(r.grid()) <= 9
    # the readings reach the observer and the controller
    obs, ctl, _ = ireaco2013._parts(sc, "hgo", load_vehicle(sc.vehicle), None)
    assert obs.config.eps == sc.hgo_eps and ctl.config.alpha_z == (sc.alpha_z, sc.alpha_z)
    with pytest.raises(config.ConfigError, match="unknown reading"):
        ireaco2013.run(quick=True, overrides={"eps": 0.1})


def test_steady_errors_follow_the_closed_forms(out):
    sc = ireaco2013.load()
    for name in ("hgo", "smo"):
        pv, pz = _predicted(sc, name)
        assert abs(out.numbers[f"{name}_vz_bias_end"]) == pytest.approx(pv, rel=0.05), name
        assert out.numbers[f"{name}_z_end"] == pytest.approx(pz, rel=0.05), name
        # the downward gust holds the vehicle below its reference
        assert out.numbers[f"{name}_z_end"] > 0


def test_near_zero_rows_follow_their_band(out):
    sc = ireaco2013.load()
    f = sc.near_zero_frac
    for name in ("hgo", "smo"):
        assert out.numbers[f"{name}_z_step_m"] == pytest.approx(2.0)     # the mission's z step
    ez = out.numbers["hgo_z_end"]
    assert row(out, "hgo-gust-z-near-zero").holds == (abs(ez) <= f * 2.0)
    assert row(out, "hgo-gust-z-constant").holds
    pb = f * out.numbers["hgo_move_m"]
    vb = f * out.numbers["hgo_peak_speed_m_s"]
    assert row(out, "hgo-gust-obs-error-zero").holds == (
        out.numbers["hgo_est_pos_end"] <= pb and out.numbers["hgo_est_vel_end"] <= vb)


def test_wider_band_and_stiffer_z_loop_move_the_rows_as_the_closed_form_says():
    import dataclasses

    sc = ireaco2013.load()
    bar = sc.near_zero_frac * 2.0                      # the 5 % band of the 2 m z step
    a = 20.0
    o = ireaco2013.run(quick=True, overrides={"alpha_z": a})
    sc_a = dataclasses.replace(sc, alpha_z=a)
    for name, key in (("hgo", "hgo-gust-z-near-zero"), ("smo", "smo-gust-robust")):
        _, pz = _predicted(sc_a, name)
        ez = o.numbers[f"{name}_z_end"]
        assert ez == pytest.approx(pz, rel=0.05)
        assert row(o, key).holds == (abs(ez) <= bar and o.numbers[f"{name}_xy_end"] <= bar)
        if abs(pz - bar) > 0.05 * bar:                 # the closed form alone decides it
            assert row(o, key).holds == (pz <= bar), (name, pz)
    wide = ireaco2013.run(quick=True, overrides={"near_zero_frac": 0.25})
    assert row(wide, "hgo-gust-z-near-zero").holds == (
        abs(wide.numbers["hgo_z_end"]) <= 0.25 * 2.0)


def test_smo_beats_hgo_under_the_gust_only_above_the_tie_eps():
    sc = ireaco2013.load()
    veh = load_vehicle(sc.vehicle)
    h, s = make_observer("hgo", veh).config, make_observer("smo", veh).config
    tie = _gain(s.lambda1) / _gain(s.lambda2) * _gain(h.a2) / _gain(h.a1)
    for eps in (tie / 2.5, tie * 2):
        o = ireaco2013.run(quick=True, overrides={"hgo_eps": eps})
        after = row(o, "after-gust-smo-better")
        assert after.holds == (eps > tie), (eps, tie, after.measured)
        assert row(o, "gust-smo-better").reading == {"hgo_eps": eps}


def test_replay_reproduces_the_closed_loop_estimate(out):
    res = out.runs["hgo"]
    sc = ireaco2013.load()
    obs, _, _ = ireaco2013._parts(sc, "hgo", load_vehicle(sc.vehicle), None)
    xh = an.replay(obs, res, res.x_hat[0], sc.observer_dt_s)
    assert np.max(np.abs(xh - res.x_hat)) < 1e-9
    # halving eps halves the steady vz bias (a1 eps d / a2)
    assert out.numbers["hgo_half_eps_steady"] == pytest.approx(
        out.numbers["hgo_steady"] / 2, rel=0.05)


def test_smo_reaching_and_step2_follow_the_derivation(out):
    sc = ireaco2013.load()
    s = make_observer("smo", load_vehicle(sc.vehicle)).config
    for r in out.numbers["smo_reaching"]:
        assert math.isfinite(r["t1"]) and 0 < r["t1"] < sc.quick_gust_start_s
        assert r["ok"] == (r["t1"] <= r["bound"] + sc.observer_dt_s)
    assert row(out, "smo-finite-time-reaching").holds == all(
        r["ok"] for r in out.numbers["smo_reaching"])
    # on the surface the velocity error decays exponentially at lambda2/lambda1 (equivalent
    # injection), so the "finite time" row does not hold
    for c, early, late, k in out.numbers["smo_step2_rates"]:
        assert k == pytest.approx(_gain(s.lambda2, c) / _gain(s.lambda1, c))
        assert early == pytest.approx(k, rel=0.3) and late == pytest.approx(k, rel=0.3)
    assert not row(out, "smo-step2-finite-time").holds


def test_decay_rates_tell_finite_time_from_exponential():
    t = np.linspace(0.0, 2.0, 20001)
    expo = np.exp(-5.0 * t)
    early, late = an.decay_rates(t, expo, 0.0, 2.0, 0.5, 1e-3)
    assert early == pytest.approx(5.0, rel=0.02) and late == pytest.approx(5.0, rel=0.02)
    finite = np.clip(1.0 - t, 0.0, None) ** 2          # reaches zero at t = 1 s
    early, late = an.decay_rates(t, finite, 0.0, 2.0, 0.5, 1e-3)
    assert late > 2.0 * early


def test_json_rows_carry_the_keys(capsys):
    assert cli.main(["experiment", "ireaco2013", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    need = {"experiment", "key", "claim", "quote", "where", "paper", "measured", "holds",
            "reading", "envelope", "ci95", "condition", "why", "beyond"}
    assert rows and all(need <= set(r) for r in rows)
    assert {r["key"] for r in rows if not r["beyond"]} == KEYS
    assert all(r["reading"] is None or isinstance(r["reading"], dict) for r in rows)
    z = next(r for r in rows if r["key"] == "hgo-gust-z-near-zero")
    assert z["reading"] == {"hgo_eps": 0.05, "alpha_z": 10.0, "near_zero_frac": 0.05}


def test_a_bad_reading_in_a_scenario_is_one_line(tmp_path, capsys):
    from mavobs.config import CONFIG_DIR

    text = (CONFIG_DIR / "experiments" / "ireaco2013.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("value = 10.0", "value = 99.0"))
    assert cli.main(["experiment", "ireaco2013", "--quick", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "readings.alpha_z" in err[0] and "Traceback" not in err[0]


def test_figures_like_the_papers(out, tmp_path):
    paths = ireaco2013.plot(out, tmp_path)
    names = {p.name for p in paths}
    for obs in ("hgo", "smo"):
        for fig in ("control", "tracking", "angles", "velocity", "tracking_errors",
                    "obs_errors", "3d"):
            assert f"ireaco2013_{obs}_{fig}.png" in names
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


def test_a_gains_file_keeps_its_own_z_gains(tmp_path):
    from mavobs.config import CONFIG_DIR

    g = tmp_path / "bs.toml"
    g.write_text((CONFIG_DIR / "controllers" / "backstepping.toml").read_text())
    sc = ireaco2013.load()
    veh = load_vehicle(sc.vehicle)
    _, ctl, _ = ireaco2013._parts(sc, "smo", veh, str(g))
    a7, a8 = ctl.config.alpha_z
    assert (a7, a8) != (sc.alpha_z, sc.alpha_z)        # the file's, not the reading's
    o = ireaco2013.run(quick=True, gains=str(g))
    assert all("alpha_z" not in (c.reading or {}) for c in o.claims)
    # the SMO's z error follows the closed form with the file's (a7, a8)
    d = abs(sc.gust_force_n[2]) / veh.mass_kg
    s = make_observer("smo", veh).config
    b = _gain(s.lambda1) / _gain(s.lambda2)
    assert o.numbers["smo_z_end"] == pytest.approx(an.z_closed_form(d, a7, a8, b, 0.0), rel=0.05)
