"""The sweep's in-process case (kind "simulate") of paper 1's SMO with paper 2's SMC under the
spec's measurement noise (configs/sweeps/observers_vs_controllers.toml) tracks like the other
observer/controller pairs, and a case that loses control is counted as a fault."""

from __future__ import annotations

import numpy as np
import pytest

from mavobs.sweep import simcase

# the fields of configs/sweeps/observers_vs_controllers.toml's [base], shortened to 4 s
BASE = dict(vehicle="ekbf_smc", flight_configs=True, mission="p2p:1,1,1,3", gust_start_s=5.0,
            noise_pos_m=0.01, noise_att_rad=0.002, settle_tol_m=0.1, duration_s=4.0, seed=0)


def _run(observer, controller, **extra):
    return simcase.run(simcase.SimCase(observer=observer, controller=controller,
                                       **{**BASE, **extra}))


def test_smo_with_smc_tracks_like_the_other_pairs():
    others = [_run("hgo", "smc"), _run("ekbf", "smc"), _run("smo", "backstepping")]
    for m in others:
        assert m["n_faults"] == 0, m["faults"]
    # measured (seed 0, 4 s): the others 0.019..0.053 m, smo + smc 0.041 m (with smc.toml's
    # 40 rad/s attitude command filter instead of smc_flight's: 12.9 m)
    bound = 3.0 * max(m["tracking_rms_m"] for m in others)
    m = _run("smo", "smc")
    assert m["n_faults"] == 0, m["faults"]
    assert m["tracking_rms_m"] < bound, (m["tracking_rms_m"], bound)
    assert m["track_max_m"] < 0.5


def test_a_case_that_loses_control_is_a_fault():
    # smc.toml's command filter (40 rad/s) with the SMO under this noise: the vehicle rolls
    # over within a second and ends metres away without any state becoming non-finite
    m = _run("smo", "smc", controller_gains={"att_filter_rad_s": 40.0})
    assert m["track_max_m"] > simcase.LOST_TRACK_M
    assert m["n_faults"] == 1 and m["faults"].startswith("control lost"), m["faults"]
    assert np.isfinite(m["tracking_rms_m"])      # its metrics are still reported


def test_lost_track_counts_time_above_the_bound():
    t = np.arange(0, 5.0, 0.01)
    err = np.zeros((len(t), 3))
    assert simcase.lost_track(t, err) == ""
    err[(t >= 1.0) & (t < 2.5), 1] = 2.0           # 1.5 s above: not yet lost
    assert simcase.lost_track(t, err) == ""
    err[(t >= 3.0) & (t < 3.6), 1] = -3.0          # 2.1 s in all: lost
    msg = simcase.lost_track(t, err)
    assert msg.startswith("control lost") and "t=1.00 s" in msg and "peak 3.0 m" in msg
    err[0, 0] = np.nan                              # a non-finite error counts as far
    assert simcase.lost_track(t, err) != ""
