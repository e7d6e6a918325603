"""The auto input checks (run.thrust_fit_dynamic, run.torque_fit) at a high telemetry rate.

tests/data/companion-hover-100hz.tlog: recorded by ``mavobs run`` against sim_vehicle (QA, 194 kB):
take-off at 4 Hz, then 100 Hz telemetry in a hover at 2 m, landing. Its servo outputs are the
simulator's own, so they are right; differenced sample to sample at 100 Hz the reported
vertical velocity's noise hid that (correlation 0.21) and auto replayed input-free."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay import run as R
from mavobs.replay.session import replay_file

HOVER100 = Path(__file__).resolve().parents[1] / "data" / "companion-hover-100hz.tlog"
VEHICLE = load_vehicle("ekbf_smc")


@pytest.fixture(scope="module")
def hover():
    return replay_file(HOVER100, ["hgo"], VEHICLE, progress=False)


def test_auto_keeps_right_servo_inputs_of_a_100hz_log(hover):
    rep = hover.replay
    assert np.median(np.diff(rep.t_s)) == pytest.approx(0.01, abs=1e-6)
    assert rep.input_mode == "servo", rep.notes
    assert not any("vertical acceleration" in n for n in rep.notes)
    k, c = R.thrust_fit_dynamic(rep.t_s, rep.y, rep.u, VEHICLE)
    assert R.TORQUE_FIT_K[0] < k < R.TORQUE_FIT_K[1] and c > R.TORQUE_FIT_CORR
    # the torques predict the rates too, so auto hands the observers what --inputs servo does
    forced = replay_file(HOVER100, ["hgo"], VEHICLE, input_mode="servo", progress=False)
    np.testing.assert_array_equal(rep.u, forced.replay.u)
    # and they matter: input-free, hgo's rate errors against the autopilot are several times larger
    free = replay_file(HOVER100, ["hgo"], VEHICLE, input_mode="none", progress=False)
    rates = slice(S.DPHI, S.DPSI + 1)
    assert np.all(hover.scores[0].rms[rates] * 2 < free.scores[0].rms[rates])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_servo_inputs_out_of_step_with_the_motion_are_still_refused(hover, seed):
    """The same 100 Hz log with its servo outputs shuffled in time (same values, same median
    thrust, so the static check passes): they predict nothing and auto must not use them."""
    tr = hover.track
    rng = np.random.default_rng(seed)
    perm = rng.permutation(tr.n)
    bad = dataclasses.replace(tr, u_servo=tr.u_servo[perm], u_target=tr.u_target[perm])
    rep = R.replay_track(bad, ["hgo"], VEHICLE)
    assert R.thrust_fit(bad.u_servo, bad.n_servo, VEHICLE) == pytest.approx(
        R.thrust_fit(tr.u_servo, tr.n_servo, VEHICLE))
    assert rep.input_mode == "none"
    assert any("servo thrust does not predict" in n for n in rep.notes)


def test_span_fit_does_not_depend_on_the_sample_rate():
    """A known motion sampled at 20 and at 200 Hz with the same white velocity noise per sample:
    over FIT_SPAN_S the fit finds the true slope 1 at both rates; sample to sample differences
    would drown it at 200 Hz."""
    rng = np.random.default_rng(3)
    for hz in (20.0, 200.0):
        t = np.arange(0.0, 20.0, 1.0 / hz)
        a = np.sin(2 * np.pi * 0.7 * t) + 0.5 * np.sin(2 * np.pi * 1.9 * t)
        v = np.concatenate([[0.0], np.cumsum(a[:-1] * np.diff(t))]) + rng.normal(0, 0.01, t.size)
        obs, pred = R.span_fit(t, v, a)
        k, c = R._slope_corr(pred[:, 0], obs[:, 0])
        assert k == pytest.approx(1.0, abs=0.1) and c > 0.9
        naive = np.corrcoef(np.diff(v) * hz, a[:-1])[0, 1]
        if hz == 200.0:
            assert naive < 0.5          # the old check's view of the same data


def test_span_fit_never_spans_a_gap_or_a_restart():
    t = np.array([0.0, 0.05, 0.10, 0.15, 2.0, 2.05, 2.10, 2.15])
    v = np.array([0.0, 0.0, 0.0, 0.0, 100.0, 100.0, 100.0, 100.0])
    obs, pred = R.span_fit(t, v, np.zeros(t.size))
    assert obs.shape[0] == 4 and np.all(obs == 0)
    v[2] = np.nan
    obs, _ = R.span_fit(t, v, np.zeros(t.size))
    assert obs.shape[0] == 2


@pytest.mark.e2e
@pytest.mark.slow
def test_a_100hz_sim_flight_keeps_its_servo_inputs_and_tracks_the_truth(tmp_path, monkeypatch):
    """A GUIDED flight recorded here from sim_vehicle in lock-step at 100 Hz telemetry
    (tests/data/record_sim.py's plan and ground station, 12 s): auto uses the servo inputs, the
    thrust fit over FIT_SPAN_S finds the model's slope about 1, and with those inputs hgo's
    rates are closer to the true state than input-free."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "record_sim", Path(__file__).resolve().parents[1] / "data" / "record_sim.py")
    rec = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rec)
    monkeypatch.setattr(rec, "HERE", tmp_path)
    rec.record("sim100", 12.0, 100.0, 1, 5)
    tlog = tmp_path / "sim100.tlog"
    res = replay_file(tlog, ["hgo"], VEHICLE, progress=False)
    rep = res.replay
    assert rep.idx.size > 1000 and np.median(np.diff(rep.t_s)) == pytest.approx(0.01, abs=1e-6)
    assert rep.input_mode == "servo", rep.notes
    k, c = R.thrust_fit_dynamic(rep.t_s, rep.y, rep.u, VEHICLE)
    assert 0.8 < k < 1.2 and c > 0.9
    tr = np.genfromtxt(tmp_path / "sim100-truth.csv", delimiter=",", names=True)
    t = rep.track.t_us[rep.idx] / 1e6
    truth = np.column_stack([np.interp(t, tr["t_s"], tr[n]) for n in S.STATE_NAMES])
    free = replay_file(tlog, ["hgo"], VEHICLE, input_mode="none", progress=False).replay

    def rate_rms(r):
        ok = r.runs[0].scored
        e = r.runs[0].x[ok][:, S.RATE] - truth[ok][:, S.RATE]
        return np.sqrt(np.mean(e * e, axis=0))

    with_servo, without = rate_rms(rep), rate_rms(free)
    assert np.all(with_servo[:2] < without[:2]), (with_servo, without)
