"""Paper 2's claims (configs/experiments/ekbf_smc.toml, 10 s at 1 kHz, 3 seeds here): one row per
claim of the paper with its words, the declared readings, the seed interval, and the physics the
rows rest on checked against closed forms from Table 1 / Table 2."""

import json
import math
import re

import numpy as np
import pytest

from mavobs import cli, config
from mavobs.config import CONFIG_DIR
from mavobs.controllers import load_controller_config
from mavobs.experiments import claims, ekbf_smc
from mavobs.experiments import ekbf_smc_cost as jcost
from mavobs.model.params import load_vehicle

PAPER_KEYS = {"roll-settles-2s", "pitch-settles-2s", "yaw-settles-2s", "position-stabilised",
              "ekbf-estimation", "rotor-speeds-hover", "tracking-under-aero",
              "table2-ga-optimum"}
SEEDS = 3


@pytest.fixture(scope="module")
def out():
    o = ekbf_smc.run(seed=0, seeds=SEEDS)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims
                                            if c.measured.startswith("blocked")))
    return o


def _row(out, key):
    return next(c for c in out.claims if c.key == key)


def test_readings_load_and_set_the_scenario():
    rd = ekbf_smc.readings()
    assert set(rd) == {"rate_start_rad_s", "settle_band", "j_effort_weight"}
    sc = ekbf_smc.load()
    for name, r in rd.items():
        assert getattr(sc, name) == r.value
        assert r.lo <= r.value <= r.hi and len(r.grid()) <= 9 and r.value in r.grid()
        assert len(r.justification) > 100
    x0 = ekbf_smc.initial_state(sc)
    assert np.allclose(x0[6:9], sc.rotational_start) and np.allclose(x0[9:12], sc.rate_start_rad_s)
    assert np.allclose(x0[:6], 0.0)


def test_bad_overrides_are_config_errors():
    with pytest.raises(config.ConfigError, match="unknown reading 'nope'"):
        ekbf_smc.run(quick=True, seeds=1, overrides={"nope": 1.0})
    with pytest.raises(config.ConfigError, match="settle_band"):
        ekbf_smc.run(quick=True, seeds=1, overrides={"settle_band": 2.0})


def test_one_row_per_claim_with_the_papers_words(out):
    own = out.paper_claims()
    assert {c.key for c in own} == PAPER_KEYS and len(own) == len(PAPER_KEYS)
    for c in own:
        assert c.quote and c.where and c.condition, c.key
        if not c.holds:
            assert c.why.startswith(claims.WHY_KINDS), (c.key, c.why)
    assert {c.key for c in out.extra_rows()} == {"inner-loop-roll", "inner-loop-pitch",
                                                 "j-project-weights"}
    rd = ekbf_smc.readings()
    assert _row(out, "yaw-settles-2s").reading == {"rate_start_rad_s": rd["rate_start_rad_s"].value,
                                                   "settle_band": rd["settle_band"].value}


def test_settling_rows_hold_on_their_seed_interval(out):
    sc = ekbf_smc.load()
    for a in ("roll", "pitch", "yaw"):
        vals = out.numbers[f"settle_{a}_s_all"]
        assert len(vals) == SEEDS and all(math.isfinite(v) for v in vals)
        row = _row(out, f"{a}-settles-2s")
        lo, hi = row.ci95
        assert lo <= np.mean(vals) <= hi
        assert row.holds == (hi < sc.settle_limit_s)


def test_yaw_time_is_above_its_reaching_bound(out):
    # yaw, which no other loop drives (its command is the constant 0): the surface starts at
    # |s0| = alpha psi0 + dpsi0 and the switching term closes it at K rad/s^2 down to the
    # boundary layer w, so the angle cannot be in the band before (|s0| - w) / K
    sc = ekbf_smc.load()
    g = load_controller_config("smc")
    s0 = g.alpha[2] * sc.rotational_start + sc.rate_start_rad_s
    reach = (s0 - g.boundary_layer[2]) / g.k[2]
    assert out.numbers["settle_yaw_s"] > reach
    # and it settles in a handful of the sliding time constants 1/alpha after reaching
    assert out.numbers["settle_yaw_s"] < reach + 5.0 / g.alpha[2]


def test_rotor_speeds_settle_at_the_closed_form_hover_speed(out):
    # Table 1: m = 0.723 kg, b = 5.324e-5 N s^2, g = 9.81: U1 = b sum w^2 = m g at hover
    w_hover = math.sqrt(0.723 * 9.81 / (4 * 5.324e-5))
    sc = ekbf_smc.load()
    for w in out.numbers["final_rotor_rad_s"]:
        assert abs(w - w_hover) < sc.settle_band * w_hover
    row = _row(out, "rotor-speeds-hover")
    assert f"{w_hover:.1f}" in row.claim
    assert row.holds == all(math.isfinite(t) for t in out.numbers["settle_rotor_s"])


def test_position_and_estimation_rows(out):
    sc = ekbf_smc.load()
    ts = out.numbers["settle_pos_s"]
    assert _row(out, "position-stabilised").holds == (max(ts) < sc.duration_s)
    assert out.numbers["final_pos_error_m"] < sc.settle_band * 2.0 or not \
        _row(out, "position-stabilised").holds
    # the EKBF filters: its error is well below the noise it is fed (R = 1e-4 .. 1e-3)
    assert out.numbers["est_over_meas_rms_max"] < 0.5
    assert _row(out, "ekbf-estimation").holds


def test_aerodynamic_drag_moves_the_path_a_little(out):
    dev = np.asarray(out.numbers["aero_path_dev_m"])
    assert np.all(dev > 0.0)                      # the drag is in the plant and acts
    res, res0 = out.runs["ekbf_smc"], out.runs["ekbf_smc_noaero"]
    assert np.allclose(res.x[0], res0.x[0])       # same start, same first noise draw
    assert np.allclose(res.y[0], res0.y[0])
    sc = ekbf_smc.load()
    assert _row(out, "tracking-under-aero").holds == bool(
        dev.max() < sc.settle_band * 2.0 and _row(out, "position-stabilised").holds)


def test_j_rows_are_consistent(out):
    jp = out.numbers["J"]
    assert jp["n_perturbed"] == 24 and len(jp["J_perturbed"]) == 24
    assert jp["best_perturbed"] == min(jp["J_perturbed"])
    assert jp["n_lower"] == sum(j < jp["J_base"] for j in jp["J_perturbed"])
    assert _row(out, "table2-ga-optimum").holds == (jp["J_base"] <= min(jp["best_perturbed"],
                                                                        jp["J_ga"]))


def test_perturbed_candidates_move_one_gain_each():
    base = load_controller_config("smc").params
    P, names = jcost.candidates(base, 0.1)
    assert P.shape == (25, 12) and np.array_equal(P[0], base) and len(set(names)) == 25
    for row in P[1:]:
        moved = np.flatnonzero(~np.isclose(row, base))
        assert len(moved) == 1
        assert row[moved[0]] / base[moved[0]] == pytest.approx(1.0 + 0.1 * np.sign(
            row[moved[0]] - base[moved[0]]))


def test_cost_reproduces_the_recorded_ga_run():
    # smc_ga.toml records J of its own result and of Table 2 on the project's weights, rates
    # starting at pi/4 (tune/cost.py's scenario): the experiment's J path must give the same
    text = (CONFIG_DIR / "controllers" / "smc_ga.toml").read_text()
    j_ga, j_base = map(float, re.search(r"J = ([\d.]+) \(base gains: ([\d.]+)\)", text).groups())
    veh = load_vehicle("ekbf_smc")
    js = jcost.JScenario(rate_start=math.pi / 4)
    got = jcost.project_weights(veh, None, js)
    assert got["J_ga"] == pytest.approx(j_ga, rel=1e-3)
    assert got["J_base"] == pytest.approx(j_base, rel=1e-3)


def test_literal_initial_rates_slow_yaw_down():
    # the other end of the rate reading (rates at pi/4 rad/s, the literal col(pi/4 x 6)): the
    # yaw surface starts further out, so yaw settles later; the row carries that reading
    lit = ekbf_smc.run(seed=0, quick=True, seeds=1, overrides={"rate_start_rad_s": math.pi / 4})
    rest = ekbf_smc.run(seed=0, quick=True, seeds=1)
    row = _row(lit, "yaw-settles-2s")
    assert row.reading["rate_start_rad_s"] == pytest.approx(math.pi / 4)
    assert row.ci95 is None                       # one seed: no interval
    assert lit.numbers["settle_yaw_s"] > rest.numbers["settle_yaw_s"]


def test_json_rows_carry_the_keys(capsys, tmp_path):
    rc = cli.main(["experiment", "ekbf_smc", "--quick", "--json", "--seeds", "2",
                   "--plot", str(tmp_path)])
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)
    need = {"experiment", "key", "claim", "quote", "where", "paper", "measured", "holds",
            "reading", "envelope", "ci95", "condition", "why", "beyond"}
    assert all(need <= set(r) for r in rows)
    own = [r for r in rows if not r["beyond"]]
    assert {r["key"] for r in own} == PAPER_KEYS
    noisy = [r for r in own if r["key"].endswith("settles-2s")]
    assert all(r["ci95"] is None or len(r["ci95"]) == 2 for r in noisy)
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert any("fig6_rotors" in n for n in names) and any("fig7_trajectory_3d" in n for n in names)
    assert len(names) == 6


def test_band_reading_changes_the_numbers_not_the_run():
    # the settling band is read off the run (no run depends on it): a narrower band gives
    # later settling on the very same trajectory (the envelope reuses the cached run)
    wide = ekbf_smc.run(seed=0, quick=True, seeds=1)
    narrow = ekbf_smc.run(seed=0, quick=True, seeds=1, overrides={"settle_band": 0.01})
    assert np.array_equal(wide.runs["ekbf_smc"].x, narrow.runs["ekbf_smc"].x)
    assert narrow.numbers["settle_yaw_s"] > wide.numbers["settle_yaw_s"]
    assert _row(narrow, "yaw-settles-2s").reading["settle_band"] == 0.01
    # a reading the run does depend on is not served from the cache
    other = ekbf_smc.run(seed=0, quick=True, seeds=1, overrides={"rate_start_rad_s": 0.2})
    assert not np.array_equal(other.runs["ekbf_smc"].x, wide.runs["ekbf_smc"].x)
