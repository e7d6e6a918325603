"""End-to-end regression: observer/controller pairs hold under paper 1's 6 N downward gust
against a lock-stepped sim_vehicle (subprocess, UDP loopback), scored against its truth.

Before the flight configs (configs/controllers/smc_flight.toml, configs/observers/*_flight.toml)
`mavobs demo --observer ekbf --controller smc` hit the ground 1 s into the gust (SMC's Table 2
K_z 0.43 m/s^2 is below the gust's 8.3 m/s^2; EKBF's paper Q explains the force with a biased
attitude), five observer faults, "control given up", and yet exit 0. The last test flies that
failure on purpose (paper gains): it must be a reported crash and a non-zero exit."""

import numpy as np
import pytest

from mavobs.companion.session import EXIT_FLIGHT_FAULT

pytestmark = pytest.mark.e2e

GUST_N = 6.0
# a train of gusts on the emulator's clock (it free-runs until the companion locks it): the
# companion holds first so that its 'gust' phase meets the next one 2 s in (as mavobs demo)
WINDOWS = tuple((20.0 + 20.0 * k, 6.0) for k in range(10))
SIM_ARGS = [a for g0, gd in WINDOWS for a in ("--gust", f"0,0,{GUST_N:g},{g0:g},{gd:g}")]


def _fly_gust(fly, observer, controller, **kw):
    return fly(observer, controller, mission="gust@8", sim_args=SIM_ARGS, gust_windows=WINDOWS,
               gust_n=GUST_N, **kw)


@pytest.mark.parametrize("observer,controller", [("ekbf", "smc"), ("smo", "backstepping"),
                                                 ("hgo", "smc"), ("ekf", "backstepping")])
def test_pair_rejects_the_gust(fly, observer, controller):
    f = _fly_gust(fly, observer, controller)
    g = f.score.gust
    print(f"GUST {observer}+{controller}: {g}")
    assert f.result.exit_code == 0, f.events
    assert "landed and disarmed" in f.events
    assert g is not None, f.events
    assert f.session.loop.stats.control_faults == 0, f.events
    # (not asserted: no "telemetry stale". A lock-step stall of 1 s right after the telemetry
    # rate change at control start still shows up in about 1 run in 5; see the report.)
    assert not any("crash" in e for e in f.events), "\n".join(f.events)
    # bounded and small: the observer's velocity bias under the unmodelled force leaves a
    # steady offset (paper 1's "small constant z error"); x, y barely move
    assert -0.5 < g["z_err_peak_m"] < 0.0, g
    assert abs(g["z_err_end_m"]) < 0.4, g
    assert g["xy_err_during_m"] < 0.2, g
    # level flight, not a limit cycle (hgo + smc used to swing +-35 deg)
    tilt = np.degrees(np.nanmax(np.abs(f.score.truth[f.score.controlled][:, 6:8])))
    assert tilt < 20.0, tilt


def test_crash_is_a_fault_and_a_failing_exit(fly):
    # the control-lost watchdog (--max-track-error) is off: with paper gains it may land the
    # vehicle for drifting before the gust comes (CI saw 1.2 m at t=16 s), and this test is about
    # the crash path; the watchdog has its own tests (test_e2e_control_lost.py)
    f = _fly_gust(fly, "ekbf", "smc", gains="smc", observer_config="ekbf", max_track_error_m=0.0)
    assert f.result.exit_code == EXIT_FLIGHT_FAULT, f.events
    crash = [e for e in f.events if e.startswith("crash: ground contact")]
    assert crash, f.events
    assert "faults" in f.session.summary() and crash[0] in f.session.summary()
    assert "landed and disarmed after a crash" in f.events
