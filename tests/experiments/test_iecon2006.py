"""Paper 3's claims on the real scenario (configs/experiments/iecon2006.toml: helix, Ts = 1/14 s,
20 s, the paper's initial observer error, then 5 % noise), on the paper's Euler plant (eq. 11)
and on the continuous plant."""

import math

import numpy as np
import pytest

from mavobs.experiments import iecon2006
from mavobs.model.params import load_vehicle


@pytest.fixture(scope="module")
def out():
    o = iecon2006.run(seed=0)
    if any(c.measured.startswith("blocked:") for c in o.claims):
        pytest.skip("blocked: " + "; ".join(c.measured for c in o.claims if c.measured.startswith("blocked")))
    return o


def row(out, start, plant):
    label = iecon2006.PLANTS[plant][0]
    return next(c for c in out.claims if c.claim.startswith(start) and label in c.claim)


@pytest.mark.parametrize("plant", ["paper", "continuous"])
def test_rows_agree_with_their_numbers(out, plant):
    sc = iecon2006.load()
    n = out.numbers
    t_est, t_trk = n[f"{plant}_t_est_s"], n[f"{plant}_t_track_s"]
    assert row(out, "estimation error converges faster", plant).holds == (
        math.isfinite(t_trk) and t_est < t_trk)
    assert row(out, "helix tracked", plant).holds == (n[f"{plant}_rms_track_clean_m"] < sc.track_tol_m)
    assert row(out, "still tracking", plant).holds == (n[f"{plant}_rms_track_noisy_m"] < sc.noisy_track_tol_m)


def test_paper_plant_reproduces_fig3(out):
    # on the system of Theorem 1 (Euler model) the loop from the paper's offset start converges:
    # estimation (about 1 s) before tracking (about 2 s), then sub-millimetre tracking
    n = out.numbers
    assert n["paper_t_est_s"] < 1.5 < n["paper_t_track_s"] < 3.0
    assert n["paper_rms_track_clean_m"] < 2e-3
    assert n["paper_max_track_clean_m"] < 0.5      # transient from the 22 cm start, no swing


def test_continuous_plant_from_paper_start_is_not_thrown(out):
    # regression of the lost first measurement (observer's first step was a pure prediction):
    # the vehicle used to be thrown ~35 m (RMS 11 m); now the start costs nothing in steady state
    n = out.numbers
    assert n["continuous_max_track_clean_m"] < 0.6
    assert n["continuous_rms_track_clean_m"] < 0.03
    assert abs(n["continuous_rms_track_clean_m"] - n["continuous_rms_track_matched_m"]) < 2e-3
    assert n["continuous_t_est_s"] < 2.0


def test_noise_runs_as_measured(out):
    # 5 % relative noise: the tracking error stays below the measurement noise's own RMS
    for plant in ("paper", "continuous"):
        rms, meas = out.numbers[f"{plant}_rms_track_noisy_m"], out.numbers[f"{plant}_rms_meas_noise_m"]
        assert rms < meas and rms < 0.1


def test_paper_plant_loop_is_the_euler_model():
    # _run_paper_plant's plant step is x + Ts f(x, u): with the observer started on the truth
    # and no noise, the observer (the same Euler model, eq. 10) never leaves the truth
    sc = iecon2006.load()
    veh = load_vehicle(sc.vehicle)
    r = iecon2006._run_paper_plant(sc, veh, 2.0, 0.0, 0, x_hat0=np.zeros(12))
    assert not r.diverged
    np.testing.assert_allclose(r.x_hat, r.x, atol=1e-9)
