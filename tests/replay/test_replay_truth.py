"""Replay of logs recorded from sim_vehicle (tests/data/record_sim.py), where the true state is
known: the measurement path and the observers are checked against the truth CSV."""

from pathlib import Path

import numpy as np
import pytest

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.session import replay_file
from mavobs.data import SAMPLE_DIR, SAMPLE_TLOG

DATA = Path(__file__).resolve().parents[1] / "data"

VEHICLE = load_vehicle("ekbf_smc")     # the vehicle sim_vehicle flew


def _truth_at(name, t_s):
    folder = SAMPLE_DIR if (SAMPLE_DIR / f"{name}-truth.csv").exists() else DATA
    tr = np.genfromtxt(folder / f"{name}-truth.csv", delimiter=",", names=True)
    return np.column_stack([np.interp(t_s, tr["t_s"], tr[n]) for n in S.STATE_NAMES])


def _rms(a):
    return np.sqrt(np.mean(a * a, axis=0))


@pytest.fixture(scope="module")
def sim20():
    res = replay_file(SAMPLE_TLOG, ["hgo", "smo"], VEHICLE, progress=False)
    rep = res.replay
    truth = _truth_at("sim-guided-20hz", rep.track.t_us[rep.idx] / 1e6)
    return res, truth


def test_measurement_path_matches_the_truth(sim20):
    res, truth = sim20
    rep = res.replay
    assert rep.idx.size > 550 and res.damage.bad == 0
    # NED/FRD -> NWU/FLU conversion, time_boot_ms timing: the sensors' noise is about 1 cm
    assert np.all(_rms(rep.y[:, S.POS] - truth[:, S.POS]) < 0.05)
    assert np.all(_rms(rep.y[:, S.ATT] - truth[:, S.ATT]) < 0.01)
    # the reference (the autopilot's own estimate) is close to the truth too
    assert np.all(_rms(rep.reference[:, S.VEL] - truth[:, S.VEL]) < 0.05)
    assert np.all(_rms(rep.reference[:, S.RATE] - truth[:, S.RATE]) < 0.05)


@pytest.mark.parametrize("k", [0, 1])
def test_observers_estimate_velocities_and_rates_against_truth(sim20, k):
    res, truth = sim20
    run = res.replay.runs[k]
    ok = run.scored
    assert ok.sum() > 550 and run.errors == 0 and run.diverged == 0
    vel = _rms(run.x[ok][:, S.VEL] - truth[ok][:, S.VEL])
    rates = _rms(run.x[ok][:, S.RATE] - truth[ok][:, S.RATE])
    # flight speeds up to 5 m/s and rates up to 2 rad/s; measured 0.07-0.15 m/s, 0.01-0.17 rad/s
    assert np.all(vel < 0.25), vel
    assert np.all(rates < 0.3), rates
    # and the table against the autopilot tells the same story
    s = res.scores[k]
    assert np.all(s.rms[:3] < 0.25) and np.all(s.rms[3:] < 0.3)
    np.testing.assert_allclose(s.mse, s.spm + s.fpm ** 2, rtol=1e-9, atol=1e-15)


def test_low_rate_log_of_another_system_id_still_converges():
    res = replay_file(DATA / "sim-guided-4hz-sysid7.tlog", ["hgo"], VEHICLE, progress=False)
    assert res.track.sysid == 7
    rep = res.replay
    truth = _truth_at("sim-guided-4hz-sysid7", rep.track.t_us[rep.idx] / 1e6)
    ok = rep.runs[0].scored
    assert ok.sum() > 70
    assert np.all(_rms(rep.runs[0].x[ok][:, S.VEL] - truth[ok][:, S.VEL]) < 0.35)


def test_inputs_come_from_the_servo_outputs_in_auto(sim20):
    res, _ = sim20
    rep = res.replay
    # sim_vehicle's SERVO_OUTPUT_RAW and replay share mixing's motor law: the fit check keeps them
    assert rep.input_mode == "servo"
    air = rep.u[:, S.U_THRUST] != VEHICLE.hover_thrust_n
    assert np.median(rep.u[air, S.U_THRUST]) == pytest.approx(VEHICLE.hover_thrust_n, rel=0.1)


def test_attitude_target_thrust_can_be_chosen_and_says_so():
    res = replay_file(SAMPLE_TLOG, ["hgo"], VEHICLE, input_mode="target", progress=False)
    rep = res.replay
    assert rep.input_mode == "target"
    air = rep.u[:, S.U_THRUST] != VEHICLE.hover_thrust_n
    assert np.median(rep.u[air, S.U_THRUST]) == pytest.approx(VEHICLE.hover_thrust_n, rel=0.1)
