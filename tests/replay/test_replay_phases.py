"""Flight phases (issue 12 defect 3): disarmed and crashed time was scored as flight. A vehicle
that crashes ("Crash: Disarming") and lies inverted for 190 s makes every observer hold a
velocity bias there, which dominated the scores; nothing in the output said so. No fixture has
a crash (their STATUSTEXTs were grepped), so the log is written here with pymavlink."""

import json
import re

import numpy as np
import pytest

from mavobs import cli
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay import phases
from mavobs.replay.session import replay_file
from replay_synth import crash_log

VEHICLE = load_vehicle("ekbf_smc")


@pytest.fixture(scope="module")
def crash(tmp_path_factory):
    path = tmp_path_factory.mktemp("crash") / "crash.tlog"
    parts = crash_log(path, seed=3)
    return path, parts


def test_crashed_time_is_reported_and_not_scored(crash, capsys):
    path, parts = crash
    assert cli.main(["replay", str(path), "--observer", "hgo,smo"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"phases: scored ([\d.]+) s airborne; excluded ([\d.]+) s crashed \(disarmed "
                  r"after 'Crash: Disarming' at ([\d.]+) s\), ([\d.]+) s disarmed", out)
    assert m, out
    flown = parts["flight"][1] - parts["flight"][0]
    lay = parts["crashed"][1] - parts["crashed"][0]
    air, crashed, at, disarmed = map(float, m.groups())
    assert flown - 1.0 <= air <= flown + 0.5          # the climb starts below 0.5 m
    assert lay - 0.5 <= crashed <= lay + 0.5
    assert at == pytest.approx(parts["crashed"][0], abs=0.2)
    assert disarmed == pytest.approx(parts["disarmed"][1], abs=0.2)
    assert "landed (armed on the ground)" in out


def test_the_crash_would_dominate_the_scores_without_the_phases(crash):
    path, _ = crash
    air = replay_file(path, ["hgo"], VEHICLE, progress=False)
    every = replay_file(path, ["hgo"], VEHICLE, progress=False, all_phases=True)
    j = list(S.STATE_NAMES).index("vz") - 3
    assert every.scores[0].n > 5 * air.scores[0].n
    # inverted on the ground with the hover input, the observer holds a vz bias of metres/s
    assert every.scores[0].rms[j] > 10 * air.scores[0].rms[j]
    assert air.scores[0].rms[j] < 0.2
    # scored samples are exactly the airborne ones the observer ran on
    rep = air.replay
    assert np.all(rep.phase[rep.in_phase] == phases.AIRBORNE)


def test_json_has_the_phases_and_the_disarmed_seconds(crash, capsys):
    path, parts = crash
    assert cli.main(["replay", str(path), "--json"]) == 0
    (log,) = json.loads(capsys.readouterr().out)["logs"]
    names = [p["phase"] for p in log["phases"]]
    assert names[0] == "disarmed" and names[-1] == "crashed" and "airborne" in names
    last = log["phases"][-1]
    assert "Crash: Disarming" in last["cause"]
    assert last["t_start_s"] == pytest.approx(parts["crashed"][0], abs=0.2)
    lay = parts["crashed"][1] - parts["crashed"][0]
    assert log["disarmed_s"] == pytest.approx(lay + parts["disarmed"][1], abs=1.0)
    assert log["scored_phases"] == "airborne"
    assert log["phase_seconds"]["crashed"] == pytest.approx(lay, abs=0.5)


def test_landed_state_is_used_where_the_log_has_it():
    """PX4 sends EXTENDED_SYS_STATE: landed_state decides, not the height."""
    from types import SimpleNamespace
    n = 6
    values = np.zeros((n, S.N_STATE))
    values[:, S.Z] = [0, 0, 3, 3, 0.1, 0.1]          # height says air on samples 2, 3 only
    tr = SimpleNamespace(n=n, armed=np.array([1] * n), crashed=np.zeros(n, bool),
                         landed_state=np.array([1, 3, 2, 2, 4, 1]), values=values,
                         segment=np.zeros(n, int))
    ph = phases.classify(tr, np.arange(n, dtype=float) * 10)
    assert [phases.PHASES[p] for p in ph] == ["landed", "airborne", "airborne", "airborne",
                                              "airborne", "landed"]


def test_the_real_logs_score_their_flights_only(real_2015, sitl_corrupt):
    """The 2015 flight has several arm/disarm cycles and reboots; the 3.3 SITL log arms 20 s in."""
    res = replay_file(real_2015, ["hgo"], VEHICLE, progress=False)
    secs = phases.seconds(res.replay.phase, res.replay.durations_s)
    assert secs["airborne"] > 200 and secs["disarmed"] > 200
    sitl = replay_file(sitl_corrupt, ["hgo"], VEHICLE, progress=False)
    secs = phases.seconds(sitl.replay.phase, sitl.replay.durations_s)
    assert 5 < secs["disarmed"] < 25 and secs["airborne"] > 60
