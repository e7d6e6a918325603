"""Regression: every observer with its flight config (mavobs.observers.flight_config) and each
controller with its flight gains (mavobs.controllers.flight_gains) holds a hover under paper
1's 6 N downward gust on the ekbf_smc vehicle (8.3 m/s^2, 85 % of its weight), in-process
(mavobs.simulate: rotor limits and motor lag, 100 Hz observer, 50 Hz control, seeded noise).

Before the flight configs: SMC with Table 2 (K_z 0.43 m/s^2) fell 84 m even on the true
state, EKBF/EKF/UKF (paper 2's Q) + backstepping tilted past 90 deg and crashed, and the
paper's gains still do (checked below, so the test can tell the two apart)."""

import numpy as np
import pytest

from mavobs.controllers import flight_gains, make_controller
from mavobs.model import state as S
from mavobs.model.disturbances import Gust
from mavobs.model.params import load_vehicle
from mavobs.observers import OBSERVERS, flight_config, make_observer
from mavobs.simulate import hold_reference, simulate

Z0 = 4.0
GUST = Gust((0.0, 0.0, -6.0), 1.0, 5.0)


def _fly(observer, controller, obs_cfg, gains, duration_s=6.0):
    veh = load_vehicle("ekbf_smc")
    obs = make_observer(observer, veh, config=obs_cfg)
    ctl = make_controller(controller, veh, gains)
    x0 = S.hover_state((0.0, 0.0, Z0))
    r = simulate(veh, obs, ctl, hold_reference((0.0, 0.0, Z0)), x0, x0.copy(), duration_s,
                 observer_dt=0.01, control_dt=0.02, gusts=[GUST], actuator="rotors",
                 noise_std=1e-3, seed=3)
    g = (r.t >= GUST.start_s) & (r.t < GUST.start_s + GUST.duration_s)
    ez = r.x[g, S.Z] - Z0
    tilt = np.degrees(np.max(np.abs(r.x[:, S.PHI:S.THETA + 1])))
    return r, float(ez.min()), tilt


@pytest.mark.parametrize("controller", ["smc", "backstepping"])
@pytest.mark.parametrize("observer", OBSERVERS)
def test_flight_configs_reject_the_gust(observer, controller):
    r, ez_min, tilt = _fly(observer, controller, flight_config(observer), flight_gains(controller))
    assert not r.diverged, r.reason
    # bounded: the observer's velocity bias under the unmodelled force leaves a steady error
    # (paper 1's "small constant z error"); the worst pair (SMCO/SMFO + SMC) about 0.4 m
    assert ez_min > -0.8, f"{observer}+{controller}: z fell {ez_min:.2f} m under the gust"
    assert tilt < 10.0, f"{observer}+{controller}: tilted {tilt:.0f} deg"
    assert abs(r.x[-1, S.Z] - Z0) < 0.8


def test_paper_gains_do_not_reject_the_gust():
    """The failures the flight configs fix: Table 2's K_z is below the gust (SMC falls),
    paper 2's Q explains the gust with a biased attitude (EKBF + backstepping crashes)."""
    _, ez_min, _ = _fly("hgo", "smc", None, None, duration_s=4.0)
    assert ez_min < -3.0
    _, ez_min, _ = _fly("ekbf", "backstepping", None, None, duration_s=4.0)
    assert ez_min < -1.0
