"""Paper 4's claims (smfo2023): one row per claim with the paper's words, the declared readings
(alpha, amplitude, period, channel, initial error) loaded and applied, the definitions of
convergence and oscillation on synthetic errors, and the rows following the indices."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mavobs import cli, metrics
from mavobs.config import ConfigError
from mavobs.experiments import claims, smfo2023

PAPER_KEYS = (["table3-mse-lower", "table3-spm-lower"]
              + [f"xi{i}-{k}" for i in (1, 2, 3) for k in
                 ("bqr", "table3-values", "convergence-5s", "same-convergence")]
              + ["xi1-smco-oscillation", "xi2-smco-oscillation"]
              + [f"xi{i}-smfo-no-oscillation" for i in (1, 2, 3)])
READINGS = {"alpha", "amplitude", "period_s", "channel", "offset_scale"}


@pytest.fixture(scope="module")
def out():
    return smfo2023.run(seed=0)


@pytest.fixture(scope="module")
def quick():
    return smfo2023.run(seed=0, quick=True)


def test_readings_load_with_justification_and_set_the_scenario():
    rd = smfo2023.readings()
    assert set(rd) == READINGS
    sc = smfo2023.load()
    for name, r in rd.items():
        assert getattr(sc, name) == r.value
        assert len(r.justification) > 100 and r.lo <= r.value <= r.hi
        assert 2 <= len(r.grid()) <= 9 and r.value in r.grid()
    assert rd["channel"].grid() == [0, 1, 2, 3]
    # alpha's grid reaches above 1, where Definition 3 allows it (the observer accepts it)
    assert max(rd["alpha"].grid()) > 1.0 > min(rd["alpha"].grid())


def test_every_paper_row_quoted_keyed_and_explained(out):
    rows = out.paper_claims()
    assert sorted(c.key for c in rows) == sorted(PAPER_KEYS)
    for c in rows:
        assert c.quote and c.where and c.condition, c.key
        assert c.reading and set(c.reading) <= READINGS, c.key
        assert not c.measured.startswith("blocked:"), c
        if not c.holds:
            assert c.why.startswith(claims.WHY_KINDS), c
    # rows that involve the SMFO depend on alpha; the SMCO-only rows do not
    by = {c.key: c for c in rows}
    assert "alpha" in by["xi1-bqr"].reading and "alpha" not in by["xi1-convergence-5s"].reading
    assert all(c.beyond for c in out.extra_rows())


def test_indices_consistent_and_both_reconstruct(out):
    for shape in smfo2023.SHAPES:
        for name in ("smco", "smfo"):
            r = out.numbers["indices"][shape][name]
            assert all(math.isfinite(r[k]) for k in ("mse", "fpm", "spm"))
            # our reading of the moments: MSE = SPM + FPM^2 exactly (so SPM <= MSE, which
            # Table 3 contradicts)
            assert r["mse"] == pytest.approx(r["spm"] + r["fpm"] ** 2, rel=1e-9, abs=1e-12)
            assert r["spm"] <= r["mse"] * (1 + 1e-12)
            # each reconstruction explains most of the disturbance
            assert r["mse"] < 0.3 * r["mse_zero_estimate"], (shape, name, r)


def test_table3_rows_follow_the_indices(out):
    idx = out.numbers["indices"]
    by = {c.key: c for c in out.claims}
    for i, shape in enumerate(smfo2023.SHAPES, start=1):
        c, f = idx[shape]["smco"], idx[shape]["smfo"]
        best = metrics.bqr({"SMCO": (c["mse"], c["spm"]), "SMFO": (f["mse"], f["spm"])})
        assert idx[shape]["bqr"] == best
        assert by[f"xi{i}-bqr"].holds is (best == "SMFO")
        assert by[f"xi{i}-same-convergence"].holds is (abs(c["t_c"] - f["t_c"]) <= 0.5)
        assert by[f"xi{i}-convergence-5s"].holds is (abs(c["t_c"] - 5.0) <= 0.5)
        assert by[f"xi{i}-smfo-no-oscillation"].holds is (not f["later"])
    assert by["table3-mse-lower"].holds is all(
        idx[s]["smfo"]["mse"] < idx[s]["smco"]["mse"] for s in smfo2023.SHAPES)
    t = out.tables[0]
    assert "paper" in t and "ours" in t and "2.669" in t and "5.396" in t


def test_alpha_one_makes_the_smfo_the_smco():
    o = smfo2023.run(seed=0, quick=True, overrides={"alpha": 1.0})
    for shape in smfo2023.SHAPES:
        r = o.numbers["indices"][shape]
        assert r["smfo"]["mse"] == pytest.approx(r["smco"]["mse"], rel=1e-9)
        assert r["bqr"] == "none"
    assert not any(c.holds for c in o.claims if c.key.endswith("-bqr"))
    assert all(c.reading["alpha"] == 1.0 for c in o.claims if c.key.endswith("-bqr"))


def test_alpha_below_one_lags_the_sine_in_closed_form():
    # D^alpha reconstruction: gain w^(alpha - 1) and phase (1 - alpha) 90 deg: at alpha = 0.9 the
    # SMFO's sine error is the larger
    o = smfo2023.run(seed=0, quick=True, overrides={"alpha": 0.9})
    r = o.numbers["indices"]["sine"]
    assert r["smfo"]["mse"] > r["smco"]["mse"]


def test_out_of_range_reading_is_a_config_error():
    with pytest.raises(ConfigError, match="alpha"):
        smfo2023.run(quick=True, overrides={"alpha": 2.5})
    with pytest.raises(ConfigError, match="unknown reading"):
        smfo2023.run(quick=True, overrides={"rho": 3.0})


def _sc():
    return smfo2023.load()


def test_convergence_and_oscillation_definitions_on_synthetic_errors():
    sc = _sc()
    t = np.arange(0.0, 20.0, 0.025)
    xi = 2.0 * np.sin(2 * np.pi * t / sc.period_s)
    steady = 0.05 * np.sin(2 * np.pi * t / 0.05 + 0.3)          # chattering-like, in the band
    e = steady + 2.0 * np.exp(-t / 0.5)                          # initial transient
    c = smfo2023.convergence(t, e, xi, sc)
    assert 1.5 < c["t_c"] < 3.0 and c["later"] == []
    assert smfo2023.oscillation_in(c, (5.0, 7.0))[0] is False
    burst = np.where((t > 5.5) & (t < 6.5), 0.5 * np.sin(2 * np.pi * t), 0.0)
    c2 = smfo2023.convergence(t, e + burst, xi, sc)
    assert c2["t_c"] == pytest.approx(c["t_c"])
    assert len(c2["later"]) == 1 and 5.5 <= c2["later"][0][0] < 6.5   # merged into one
    assert smfo2023.oscillation_in(c2, (5.0, 7.0))[0] is True
    assert smfo2023.oscillation_in(c2, (7.0, 11.0))[0] is False      # it starts before 7 s
    late = np.where((t > 12.0) & (t < 12.5), 0.5, 0.0)
    assert smfo2023.oscillation_in(smfo2023.convergence(t, e + burst + late, xi, sc),
                                   (5.0, 7.0))[0] is False          # one after the window
    # a departure below 2 % of the amplitude is not an excursion
    tiny = np.where((t > 8.0) & (t < 9.0), 0.03, 0.0)
    assert smfo2023.convergence(t, e + tiny, xi, sc)["later"] == []


def test_a_run_shorter_than_a_window_says_so(tmp_path):
    from mavobs.config import CONFIG_DIR

    text = (CONFIG_DIR / "experiments" / "smfo2023.toml").read_text()
    cfg = tmp_path / "short.toml"
    cfg.write_text(text.replace("quick_duration_s = 12.0", "quick_duration_s = 6.0"))
    o = smfo2023.run(seed=0, quick=True, config=cfg)
    by = {c.key: c for c in o.claims}
    for key in ("xi1-smco-oscillation", "xi2-smco-oscillation"):      # 6 s < 7 s, 11 s
        assert by[key].measured.startswith("not measured:") and by[key].holds is False
        assert by[key].why.startswith("our deviation")


def test_quick_run_measures_every_row(quick):
    assert not [c for c in quick.claims if c.measured.startswith(("blocked:", "not measured:"))]


def test_json_rows_carry_the_keys(capsys):
    assert cli.main(["experiment", "smfo2023", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    need = {"experiment", "key", "claim", "quote", "where", "paper", "measured", "holds",
            "reading", "envelope", "ci95", "condition", "why", "beyond"}
    assert rows and all(need <= set(r) for r in rows)
    assert sorted(r["key"] for r in rows if not r["beyond"]) == sorted(PAPER_KEYS)
    assert all(r["experiment"] == "smfo2023" and r["ci95"] is None for r in rows)
    assert all(set(r["reading"]) <= READINGS for r in rows if r["reading"])


def test_figures_like_the_papers(quick, tmp_path):
    paths = smfo2023.plot(quick, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["smfo2023_fpm_spm.png", "smfo2023_mse.png", "smfo2023_reconstruction.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_reading_value_out_of_the_scenario_range_is_one_line_exit_2(tmp_path, capsys):
    from mavobs.config import CONFIG_DIR

    text = (CONFIG_DIR / "experiments" / "smfo2023.toml").read_text()
    bad = text.replace("[readings.channel]\nvalue = 0\nrange = [0, 3]",
                       "[readings.channel]\nvalue = 7\nrange = [0, 7]")
    assert bad != text
    cfg = tmp_path / "bad.toml"
    cfg.write_text(bad)
    assert cli.main(["experiment", "smfo2023", "--quick", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "channel" in err and "0..3" in err, err


def test_runs_are_reused_only_where_the_reading_does_not_reach():
    # the SMCO does not depend on alpha: the envelope's alpha grid reuses its runs, never the
    # SMFO's (a deterministic, noise-free experiment)
    a = smfo2023.run(seed=0, quick=True, overrides={"alpha": 0.95})
    b = smfo2023.run(seed=0, quick=True, overrides={"alpha": 1.005})
    assert a.runs["sine_smco"][0] is b.runs["sine_smco"][0]
    assert a.runs["sine_smfo"][0] is not b.runs["sine_smfo"][0]
    assert a.numbers["indices"]["sine"]["smfo"]["mse"] != b.numbers["indices"]["sine"]["smfo"]["mse"]
    c = smfo2023.run(seed=0, quick=True, overrides={"amplitude": 1.0})
    assert c.runs["sine_smco"][0] is not a.runs["sine_smco"][0]
