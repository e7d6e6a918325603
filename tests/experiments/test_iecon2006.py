"""Paper 3's claims on the real scenario (configs/experiments/iecon2006.toml: helix, Ts = 1/14 s,
20 s, the paper's initial observer error, then 5 % noise)."""

import math

import pytest

from mavobs.experiments import iecon2006


@pytest.fixture(scope="module")
def out():
    o = iecon2006.run(seed=0)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def row(out, start):
    return next(c for c in out.claims if c.claim.startswith(start))


def test_loop_tracks_from_a_matched_start(out):
    # the coupled controller-observer tracks the helix when the observer starts on the truth:
    # RMS within 3 cm of the 20 cm-radius helix over the second half (our "tracked" tolerance
    # is 2 cm; we measure about 2.2 cm, so that row says NO and we assert the measured band)
    assert out.numbers["rms_track_matched_m"] < 0.03
    assert out.numbers["max_track_matched_m"] < 0.05


def test_paper_start_as_measured(out):
    # NOT reproduced: from the paper's initial estimation error (10 deg angles, 0.48 rad/s rates)
    # the loop at Ts = 1/14 s does not converge quickly: the attitude oscillation grows, the
    # thrust saturates and the vehicle is thrown metres off the helix before it comes back
    # (the observer's Euler model and its one-sample prediction lag the fast attitude motion).
    # The claim rows report NO with the numbers; we assert the measured failure.
    assert out.numbers["rms_track_clean_m"] > 0.2
    assert not row(out, "helix tracked").holds
    c = row(out, "estimation error converges faster")
    t_est, t_trk = out.numbers["t_est_s"], out.numbers["t_track_s"]
    assert c.holds == (math.isfinite(t_trk) and t_est < t_trk)


def test_noise_run_as_measured(out):
    sc = iecon2006.load()
    rms = out.numbers["rms_track_noisy_m"]
    assert row(out, "still tracking").holds == (rms < sc.noisy_track_tol_m)
    assert rms < 0.2  # bounded: it follows the helix within the noise's own size
