"""A sweep's in-process case (kind "simulate") that loses control without diverging numerically
is counted as a fault: paper 1's SMO with paper 2's SMC (flight gains) under the measurement
noise of configs/sweeps/observers_vs_controllers.toml."""

from __future__ import annotations

import numpy as np

from mavobs.sweep import simcase

# the fields of configs/sweeps/observers_vs_controllers.toml's [base], shortened to 4 s
BASE = dict(vehicle="ekbf_smc", flight_configs=True, mission="p2p:1,1,1,3", gust_start_s=5.0,
            noise_pos_m=0.01, noise_att_rad=0.002, settle_tol_m=0.1, duration_s=4.0, seed=0)


def _run(observer, controller, **extra):
    return simcase.run(simcase.SimCase(observer=observer, controller=controller,
                                       **{**BASE, **extra}))


def test_a_case_that_loses_control_is_a_fault():
    # the SMO's sign injection on 1 cm position noise, through the SMC's 40 rad/s attitude
    # command filter: the vehicle rolls over within a second and ends metres away (measured
    # 12.9 m RMS, 22 m peak in 4 s) without any state becoming non-finite
    m = _run("smo", "smc")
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
