"""Paper 2's claims on the real scenario (configs/experiments/ekbf_smc.toml, 10 s, 1 kHz)."""

import math

import pytest

from mavobs.experiments import ekbf_smc


@pytest.fixture(scope="module")
def out():
    o = ekbf_smc.run(seed=0)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def test_position_reaches_target(out):
    sc = ekbf_smc.load()
    assert out.numbers["final_pos_error_m"] < sc.pos_tol_m
    assert all(math.isfinite(t) for t in out.numbers["settle_pos_s"])


def test_attitude_settling(out):
    # The paper: roll, pitch, yaw stabilised in under 2 s. NOT reproduced: with Table 2 gains the
    # yaw surface decays at alpha6 = 1.68 1/s (2 % of a step needs ln(50)/1.68 = 2.3 s) and
    # roll/pitch are pulled off zero by the position loop while it flies to (2, 2, 2). We assert
    # that each angle does settle, within 2x the paper's bound, and that the rows say NO where
    # the measured time exceeds 2 s.
    sc = ekbf_smc.load()
    for a in ("roll", "pitch", "yaw"):
        ts = out.numbers[f"settle_{a}_s"]
        assert ts < 2 * sc.settle_limit_s, (a, ts)
        row = next(c for c in out.claims if c.claim.startswith(a))
        assert row.holds == (ts < sc.settle_limit_s)
    assert out.numbers["settle_yaw_s"] >= math.log(50) / 1.68 - 0.2


def test_ekbf_beats_the_noise(out):
    assert out.numbers["est_over_meas_rms_max"] < 0.5
