"""Control lost, end to end: a controller that cannot follow the mission through the
autopilot's attitude loop (paper 3's, which commands the attitude two samples ahead as if it
applied the torques itself, on the helix) is caught by the tracking watchdog
(--max-track-error): a flight fault, and the vehicle is landed, instead of swinging through
the whole mission and reporting 'faults none'."""

import re

import numpy as np
import pytest

pytestmark = pytest.mark.e2e


def test_a_controller_that_loses_the_vehicle_is_stopped_and_landed(fly):
    f = fly("hgo", "iecon2006", mission="hold@3+helix@15", telemetry_hz=50.0)
    ev = " | ".join(f.events)
    assert f.result.exit_code == 4, ev                       # a flight fault
    assert "control lost: the vehicle was more than 1 m from the reference" in ev, ev
    assert "landed and disarmed after a flight fault" in ev, ev
    assert "mission stopped at" in ev and "mission done" not in ev, ev
    # it was stopped early: well before the helix's 15 s were flown (counted from the helix's
    # start: the controlled hover before the mission lasts as long as the telemetry takes to
    # come up to rate, which is wall-paced; 16 s of it once at load 10)
    assert np.any(f.score.controlled)
    m_helix = re.search(r"mission phase helix \(helix\) at t=([\d.]+) s", ev)
    m_stop = re.search(r"mission stopped at t=([\d.]+) s", ev)
    assert m_helix and m_stop, ev
    t_helix, t_stop = float(m_helix.group(1)), float(m_stop.group(1))
    assert 0.0 < t_stop - t_helix < 12.0, (t_helix, t_stop)


def test_the_watchdog_stays_quiet_on_a_good_flight_and_can_be_turned_off(fly):
    f = fly("hgo", "backstepping", mission="hold@2+helix@5", telemetry_hz=50.0)
    assert f.result.exit_code == 0 and "control lost" not in " | ".join(f.events), f.events
    g = fly("hgo", "iecon2006", mission="hold@2+helix@8", telemetry_hz=50.0,
            max_track_error_m=0.0)
    assert "control lost" not in " | ".join(g.events), g.events
