"""Paper 3's claims on the real scenario (configs/experiments/iecon2006.toml: helix, Ts = 1/14 s,
the paper's 10 s, the paper's initial observer error, then 5 % noise over seeds), on the paper's
Euler plant (eq. 11), and beyond the paper on the continuous plant; the readings, the rows'
keys in --json, the seeds on the Dask engine, the figures."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mavobs import cli, config
from mavobs.experiments import claims, iecon2006, iecon2006_loop
from mavobs.model.params import load_vehicle

SEEDS = 4
PAPERS = Path(__file__).resolve().parents[3] / "shared" / "papers"
PAPER_KEYS = {"estimation-before-tracking", "helix-tracked", "velocity-estimates",
              "noise-tracking", "noise-convergence", "theorem1-exponential"}
BEYOND_KEYS = ({f"continuous-{k}" for k in PAPER_KEYS} | {"continuous-observer-on-truth"}
               | {"paper-zoh-noise-tracking", "paper-zoh-noise-convergence"})


@pytest.fixture(scope="module")
def out():
    o = iecon2006.run(seed=0, seeds=SEEDS)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def row(out, key):
    return next(c for c in out.claims if c.key == key)


def test_every_row_has_an_explicit_distinct_key(out):
    keys = [c.key for c in out.claims]
    assert len(keys) == len(set(keys))
    assert {c.key for c in out.paper_claims()} == PAPER_KEYS
    assert {c.key for c in out.extra_rows()} == BEYOND_KEYS
    assert len({c.claim for c in out.claims}) == len(out.claims)     # no two rows share a text


def test_rows_carry_the_papers_words_and_readings(out):
    text = Path(config.resolve("experiments", "iecon2006")).read_text(encoding="utf-8")
    src = PAPERS / "iecon2006-discrete-controller-observer.txt"
    paper = src.read_text(encoding="utf-8") if src.is_file() else None     # beside the checkout
    rd = iecon2006.readings()
    for c in out.paper_claims():
        assert c.quote and c.where.startswith("Sec. ") and c.condition
        assert c.reading and set(c.reading) <= set(rd)
        assert all(c.reading[n] == rd[n].value for n in c.reading)
        if paper is not None:
            assert " ".join(c.quote.split()) in " ".join(paper.split())
    assert "[readings.duration_s]" in text


def test_why_of_every_row_that_does_not_hold(out):
    for c in out.claims:
        if c.holds:
            assert c.why == ""
        else:
            assert c.why.startswith(claims.WHY_KINDS) and "\n" not in c.why, c
        if c.beyond:
            assert not c.holds or c.why == ""
            assert not c.why or c.why.startswith("our deviation")


@pytest.mark.parametrize("plant", ["paper", "continuous"])
def test_rows_agree_with_their_numbers(out, plant):
    sc = iecon2006.load()
    n = out.numbers
    pre = "" if plant == "paper" else "continuous-"
    t_est, t_trk = n[f"{plant}_t_est_s"], n[f"{plant}_t_track_s"]
    assert row(out, pre + "estimation-before-tracking").holds == (
        math.isfinite(t_trk) and t_est < t_trk)
    assert row(out, pre + "helix-tracked").holds == (n[f"{plant}_rms_track_clean_m"] < sc.track_tol_m)
    assert row(out, pre + "velocity-estimates").holds == (
        math.isfinite(n[f"{plant}_t_vel_s"]) and math.isfinite(n[f"{plant}_t_rate_s"]))
    ci = n[f"{plant}_rms_track_noisy_ci95"]
    assert row(out, pre + "noise-tracking").holds == (ci[1] < sc.noisy_track_tol_m)
    ci = n[f"{plant}_noise_conv_ratio_ci95"]
    assert row(out, pre + "noise-convergence").holds == (ci[1] < sc.conv_frac)
    q = (round(sc.duration_s / sc.ts_s) + 1) // 4
    bound = n["slowest_pole"] ** (q / 2)
    decays = [n[f"{plant}_{e}_decay_ratio"] < bound
              or n[f"{plant}_{e}_last_quarter"] <= 1e-9 * n[f"{plant}_{e}_start"]
              for e in ("tracking", "estimation")]
    assert row(out, pre + "theorem1-exponential").holds == all(decays)


def test_noise_rows_carry_a_95_interval_over_the_seeds(out):
    for key in ("noise-tracking", "noise-convergence", "continuous-noise-tracking"):
        c = row(out, key)
        lo, hi = c.ci95
        assert lo < hi and f"({SEEDS})" in c.condition
    n = out.numbers
    lo, hi = n["paper_rms_track_noisy_ci95"]
    assert lo <= n["paper_rms_track_noisy_m"] <= hi
    assert n["paper_noise_seeds"] == SEEDS
    for tag in ("paper", "paper-zoh", "continuous"):
        # where it keeps the helix the loop filters the noise: its median tracking error stays
        # below the position noise it is fed
        assert n[f"{tag}_rms_track_noisy_median_m"] < n[f"{tag}_rms_meas_noise_m"] < 0.1
        assert 0 <= n[f"{tag}_noise_lost_seeds"] <= SEEDS
    for c in out.claims:
        if "noise" not in c.key:
            assert c.ci95 is None


def test_paper_plant_reproduces_figs_3_and_4(out):
    # on the system of Theorem 1 (Euler model) the loop from the paper's offset start converges:
    # estimation (about 1 s) before tracking (about 2 s), then sub-centimetre tracking; the
    # velocity estimation error goes to zero (the observer's error dynamics are exact there)
    n = out.numbers
    assert n["paper_t_est_s"] < 1.5 < n["paper_t_track_s"] < 3.0
    assert n["paper_rms_track_clean_m"] < 2e-3
    assert n["paper_max_track_clean_m"] < 0.5      # transient from the 22 cm start, no swing
    assert n["paper_vel_err_end_m_s"] < 1e-6 and n["paper_rate_err_end_rad_s"] < 1e-6
    assert max(n["paper_t_vel_s"], n["paper_t_rate_s"]) < 3.0


def test_continuous_plant_from_paper_start_is_not_thrown(out):
    # the paper's 10 deg / 0.48 rad/s initial error must not throw the vehicle on the continuous
    # plant: the start costs nothing in steady state (same error as the observer on the truth)
    n = out.numbers
    assert n["continuous_max_track_clean_m"] < 0.6
    assert n["continuous_rms_track_clean_m"] < 0.03
    assert abs(n["continuous_rms_track_clean_m"] - n["continuous_rms_track_matched_m"]) < 2e-3
    assert n["continuous_t_est_s"] < 2.0


def test_theorem1_on_the_paper_plant(out):
    # the observer's error dynamics are exact on the Euler model: the estimation error reaches
    # numerical zero; with y_ref(k + i) the helix's own samples (eq. 7) the tracking error
    # decays from 22 cm to below 1e-6 m (with the Taylor expansion it stopped at 0.06 cm)
    n = out.numbers
    assert n["paper_estimation_last_quarter"] < 1e-9
    assert n["paper_tracking_last_quarter"] < 1e-6
    assert row(out, "theorem1-exponential").holds
    assert n["continuous_estimation_last_quarter"] > 1e-4       # the continuous plant: a floor


def test_slowest_pole_is_the_papers_design():
    # the paper's L1..L4 (companion matrices of eq. 8) and H's poles 0.70..0.75: slowest 0.80
    from mavobs.experiments import common

    sc = iecon2006.load()
    veh = load_vehicle(sc.vehicle)
    rho = iecon2006.slowest_pole(common.observer(sc.observer, veh),
                                 common.controller(sc.controller, veh))
    assert rho == pytest.approx(0.80, abs=0.005)


def test_paper_plant_loop_is_the_euler_model():
    # run_paper_plant's plant step is x + Ts f(x, u): with the observer started on the truth
    # and no noise, the observer (the same Euler model, eq. 10) never leaves the truth
    sc = iecon2006.load()
    veh = load_vehicle(sc.vehicle)
    r = iecon2006_loop.run_paper_plant(sc, veh, 2.0, 0.0, 0, x_hat0=np.zeros(12))
    assert not r.diverged
    np.testing.assert_allclose(r.x_hat, r.x, atol=1e-9)


def test_paper_form_under_noise_can_lose_the_helix_where_the_held_torque_form_does_not():
    # seed 5 at 5 % noise: the paper's Euler attitude form (eq. 5-7) on its own plant swings
    # from the 10 deg start and loses the helix; the held-torque form keeps it (the rows'
    # 'lost' count and the paper-zoh diagnostic rest on this)
    sc = iecon2006.load()
    paper = iecon2006.controller_config(sc, None, "paper")
    assert paper.attitude_prediction == "euler"
    assert iecon2006.controller_config(sc, None, "continuous").attitude_prediction == "zoh"
    lost, _ = iecon2006_loop.noisy_seed((sc, "paper", 10.0, 0.05, 5, paper, False))
    kept, _ = iecon2006_loop.noisy_seed((sc, "paper", 10.0, 0.05, 5,
                                         iecon2006.controller_config(sc, None, "continuous"),
                                         False))
    assert lost["rms_track"] > iecon2006.HELIX_RADIUS_M > 0.05 > kept["rms_track"]


@pytest.mark.parametrize("sigmas", [1.0, 2.0])
def test_noise_std_is_the_read_fraction_of_each_measure(sigmas):
    # the noise reading: std = noise_rel / noise_amplitude_sigmas of each measured value
    sc = iecon2006.load()
    nrel = sc.noise_rel / sigmas
    _, res = iecon2006_loop.noisy_seed((sc, "paper", 10.0, nrel, 3, None, True))
    x, y = res.x[1:, :3], res.y[1:, :3]
    ok = np.abs(x) > 0.05
    z = ((y - x)[ok] / np.abs(x[ok]))
    assert z.size > 200
    assert abs(np.std(z) / nrel - 1.0) < 0.15 and abs(np.mean(z)) < 0.2 * nrel


def test_readings_load_and_overrides_apply():
    rd = iecon2006.readings()
    assert set(rd) == {"duration_s", "noise_amplitude_sigmas", "conv_frac", "track_tol_m",
                       "noisy_track_tol_m"}
    sc = iecon2006.load()
    for name, r in rd.items():
        assert getattr(sc, name) == r.value and r.lo <= r.value <= r.hi
        assert len(r.grid()) <= 9 and len(r.justification) > 80
    # an override is applied (a pass mark no run can meet fails the row) and named in the row
    o = iecon2006.run(quick=True, seeds=2, overrides={"noisy_track_tol_m": 1e-4})
    c = row(o, "noise-tracking")
    assert not c.holds and c.reading["noisy_track_tol_m"] == 1e-4
    assert c.why.startswith(claims.WHY_KINDS)
    with pytest.raises(config.ConfigError, match="unknown reading 'bogus'"):
        iecon2006.run(quick=True, seeds=1, overrides={"bogus": 1.0})


def test_seeds_on_the_dask_engine_match_in_process():
    from mavobs.sweep.engine import Engine

    local = iecon2006.run(quick=True, seeds=3)
    with Engine(workers=2) as eng:
        remote = iecon2006.run(quick=True, seeds=3, engine=eng)
    for k in ("paper_rms_track_noisy_m", "paper_noise_conv_ratio", "continuous_rms_track_noisy_m"):
        assert remote.numbers[k] == pytest.approx(local.numbers[k], rel=1e-12)
    assert [c.as_dict() for c in remote.claims] == [c.as_dict() for c in local.claims]


def test_json_rows_carry_keys_and_figures_include_the_xy_view(tmp_path, capsys):
    rc = cli.main(["experiment", "iecon2006", "--quick", "--json", "--seeds", "2",
                   "--plot", str(tmp_path)])
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["key"] for r in rows} == PAPER_KEYS | BEYOND_KEYS - {"continuous-observer-on-truth"}
    need = {"experiment", "key", "claim", "quote", "where", "paper", "measured", "holds",
            "reading", "envelope", "ci95", "condition", "why", "beyond"}
    assert all(need <= set(r) for r in rows)
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {"iecon2006_paper_helix.png", "iecon2006_paper_clean.png",
            "iecon2006_paper_clean_velocities.png", "iecon2006_paper_noisy.png"} <= names
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in tmp_path.glob("*.png"))


def test_bad_seeds_and_scenario_values_are_config_errors(tmp_path):
    with pytest.raises(ValueError, match="seeds"):
        iecon2006.run(quick=True, seeds=0)
    bad = tmp_path / "bad.toml"
    text = Path(config.resolve("experiments", "iecon2006")).read_text(encoding="utf-8")
    bad.write_text(text.replace("ci_seeds = 30", "ci_seeds = 0"))
    with pytest.raises(config.ConfigError, match="ci_seeds"):
        iecon2006.load(bad)
