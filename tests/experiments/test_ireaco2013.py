"""Paper 1's claims on the real scenario (configs/experiments/ireaco2013.toml, 25 s, 1 kHz).

Tolerances are the scenario's (stated in the table's "paper" column). Where our implementation
does not reproduce the paper, the test asserts what we measure, with the reason."""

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


def test_upward_gust_cannot_be_held(out):
    # +6 N > weight 4.77 N: the rotors cannot pull down, the vehicle climbs away
    assert out.numbers["upward_z_error_m"] < -10.0
    assert not rows(out, "pointing UP")[0].holds


def test_smo_vs_hgo_rms(out):
    # The paper's "SMO estimates better than HGO" is NOT reproduced with the shipped gains: under
    # a constant unknown acceleration d, the velocity estimate's steady bias is a1*eps/a2 * d for
    # the HGO and lambda1/lambda2 * d for the SMO on its sliding surface, 0.1 d for both
    # (configs/observers/hgo.toml, smo.toml), and that bias dominates the RMS. We assert the tie.
    for key in ("run", "after"):
        rel = out.numbers[f"rms_rel_{key}"]
        assert abs(rel) < 0.05, rel
    for c in rows(out, "SMO estimation error smaller"):
        assert c.holds == (out.numbers[f"rms_rel_{'run' if 'over the run' in c.claim else 'after'}"]
                           < -ireaco2013.load().better_margin)
