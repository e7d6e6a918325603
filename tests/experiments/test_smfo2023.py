"""Paper 4's claims on the real scenario (configs/experiments/smfo2023.toml: U1 disturbances of
2 N, period 4 s, 20 s, observers at Ts = 25 ms)."""

import math

import pytest

from mavobs import metrics
from mavobs.experiments import smfo2023


@pytest.fixture(scope="module")
def out():
    o = smfo2023.run(seed=0)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def test_indices_consistent(out):
    for shape in smfo2023.SHAPES:
        for name in ("smco", "smfo"):
            r = out.numbers["indices"][shape][name]
            assert all(math.isfinite(r[k]) for k in ("mse", "fpm", "spm"))
            # our definitions: MSE = SPM + FPM^2 exactly (mavobs.metrics docstring)
            assert r["mse"] == pytest.approx(r["spm"] + r["fpm"] ** 2, rel=1e-9, abs=1e-12)


def test_both_observers_reconstruct_the_disturbance(out):
    # each reconstruction explains most of the disturbance: its MSE is below 30 % of the MSE of
    # the zero estimate (the disturbance's own mean square: A^2/2 sine, A^2 square, A^2/3 saw)
    for shape in smfo2023.SHAPES:
        for name in ("smco", "smfo"):
            r = out.numbers["indices"][shape][name]
            assert r["mse"] < 0.3 * r["mse_zero_estimate"], (shape, name, r)


def test_bqr_as_measured(out):
    # The paper's BQR = SMFO for all three is NOT reproduced: with the shipped configs (SMFO
    # alpha = 0.95) the SMFO's RL integral makes its reconstruction follow D^alpha of the state
    # (lag, gain < 1, slow tail after steps) and its MSE and SPM are the larger for every
    # disturbance, so BQR = SMCO. Asserted as measured.
    for i, shape in enumerate(smfo2023.SHAPES, start=1):
        r = out.numbers["indices"][shape]
        expect = metrics.bqr({"SMCO": (r["smco"]["mse"], r["smco"]["spm"]),
                              "SMFO": (r["smfo"]["mse"], r["smfo"]["spm"])})
        assert r["bqr"] == expect == "SMCO"
        row = next(c for c in out.claims if c.claim.startswith(f"xi_{i} (") and "BQR" in c.claim)
        assert row.holds is False


def test_table3_printed_beside_ours(out):
    t = out.tables[0]
    assert "paper" in t and "ours" in t and "2.669" in t and "5.396" in t


def test_convergence_as_measured(out):
    # The transient is far shorter than the paper's "about 5 s" (the estimate starts 10 cm /
    # 0.05 m/s off and slides within a few samples); the SMFO's power-law memory gives the
    # square a slow tail (about 2.3 s). Steady RMS errors: SMCO 0-6 %, SMFO 5-12 % (its
    # RL integral reconstructs D^alpha, a 4.5 deg lag on the sine). Asserted as measured.
    for shape in smfo2023.SHAPES:
        r = out.numbers["indices"][shape]
        for name in ("smco", "smfo"):
            assert r[name]["settle_s"] < 3.0
            assert r[name]["steady_rel"] < 0.15
        assert r["smco"]["steady_rel"] < r["smfo"]["steady_rel"]


def test_smco_recovers_the_full_sine(out):
    # regression of the biased estimate (filtered v alone: gain 0.86, steady error 11 %):
    # the error-equation reconstruction v + F22s e recovers the sine's amplitude
    r = out.numbers["indices"]["sine"]["smco"]
    assert r["gain"] == pytest.approx(1.0, abs=0.02)
    assert r["steady_rel"] < 0.08
