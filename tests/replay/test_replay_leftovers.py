"""Issue 12 defect 6's leftovers: plot lines broken at gaps, per-observer CPU without the
first observer's warm-up, '--sysid all', the attitude scored (a lag shows), counted wording;
and the measurement builder's flush() handled like feed()."""

import json
import time
from pathlib import Path

import numpy as np
import pytest

from mavobs import cli
from mavobs.data import SAMPLE_TLOG
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.score import CHANNELS, score
from mavobs.replay.session import replay_file

DATA = Path(__file__).resolve().parents[1] / "data"
SIM4 = DATA / "sim-guided-4hz-sysid7.tlog"
VEHICLE = load_vehicle("ekbf_smc")


def _without(src, dst, t0_ms, t1_ms):
    """The log without any message stamped (time_boot_ms) in [t0_ms, t1_ms): a telemetry gap."""
    from sim_vehicle.links import TlogWriter

    from mavobs.replay.reader import read_tlog
    w = TlogWriter(str(dst))
    for m in read_tlog(src):
        if not t0_ms <= getattr(m, "time_boot_ms", -1) < t1_ms:
            w.record(m.get_msgbuf(), int(m._timestamp * 1e6))
    w.close()


def test_the_plot_breaks_its_lines_at_a_gap(tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    gap = tmp_path / "gap.tlog"
    _without(SAMPLE_TLOG, gap, 10_000, 13_000)
    seen = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: seen.append(self))
    assert cli.main(["replay", str(gap), "--plot", str(tmp_path / "g.png")]) == 0
    fig = seen[-1]
    for ax in fig.axes:
        for line in ax.get_lines():
            x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
            ok = np.isfinite(x) & np.isfinite(y)
            # no drawn segment spans the gap: consecutive finite points are < 1 s apart
            both = ok[1:] & ok[:-1]
            assert np.all(np.diff(x)[both] < 1.0), (ax.get_ylabel(), line.get_label())
            assert np.isnan(x).sum() >= 1


def test_cpu_per_observer_leaves_out_the_first_calls_warm_up(monkeypatch):
    """A first call that costs 0.3 s of CPU (as numba's compile did, 0.45 s) was charged to
    whichever observer ran first."""
    import mavobs.replay.run as run

    real = run.make_observer
    state = {"warm": False}

    def slow_first_step(*a, **k):
        obs = real(*a, **k)
        step = obs.step

        def step_once(*sa, **sk):
            if not state["warm"]:
                state["warm"] = True
                t0 = time.process_time()
                while time.process_time() - t0 < 0.3:
                    pass
            return step(*sa, **sk)
        obs.step = step_once
        return obs

    monkeypatch.setattr(run, "make_observer", slow_first_step)
    res = replay_file(SAMPLE_TLOG, ["hgo", "smo"], VEHICLE, t_to=10, progress=False)
    hgo, smo = res.replay.runs
    assert hgo.warmup_s >= 0.3 and hgo.cpu_s < 0.25
    from mavobs.replay.session import summary_lines
    line = next(ln for ln in summary_lines(res) if ln.startswith("observer hgo"))
    assert "warm-up, not counted" in line


def test_sysid_all_replays_every_vehicle_one_block_each(tmp_path, capsys):
    both = tmp_path / "two.tlog"
    both.write_bytes(SAMPLE_TLOG.read_bytes() + SIM4.read_bytes())
    png = tmp_path / "r.png"
    rc = cli.main(["replay", str(both), "--sysid", "all", "--json", "--plot", str(png)])
    cap = capsys.readouterr()
    assert rc == 0
    doc = json.loads(cap.out)
    assert [log["sysid"] for log in doc["logs"]] == [1, 7]
    for log in doc["logs"]:
        assert {"damage", "usable", "segments", "phases", "disarmed_s", "autopilot_resets",
                "position_source_switches", "scores"} <= set(log)
        assert Path(log["plot"]).exists()
    assert cap.err.count("== ") == 2 and "sysid 7: 81 ATTITUDE" in cap.err
    assert {p.name for p in tmp_path.glob("r-*.png")} == {"r-sysid1.png", "r-sysid7.png"}


def test_sysid_all_with_several_logs_and_a_bad_sysid(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert cli.main(["replay", str(SAMPLE_TLOG), str(SIM4), "--sysid", "all", "--out", str(out)]) == 0
    capsys.readouterr()
    import csv
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["sysid"] for r in rows} == {"1", "7"} and {r["phase"] for r in rows} >= {"airborne"}
    with pytest.raises(SystemExit) as exc:          # argparse's one line and its usage
        cli.main(["replay", str(SIM4), "--sysid", "some"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "'some'" in err and "all" in err and "Traceback" not in err


def test_an_observer_whose_attitude_lags_shows_in_the_scores():
    """The angles are scored: an estimate 0.3 s behind ATTITUDE (6 samples at 20 Hz) was
    invisible in a table of velocities and rates only."""
    res = replay_file(SAMPLE_TLOG, ["hgo", "smo"], VEHICLE, progress=False)
    rep = res.replay
    lagged = rep.runs[1]
    lagged.x[6:, S.ATT] = rep.y[:-6, S.ATT]
    scores, _ = score(rep)
    names = [S.STATE_NAMES[c] for c in CHANNELS]
    for ch in ("phi", "theta"):                     # psi barely moves in this flight
        j = names.index(ch)
        assert scores[1].rms[j] > 5 * scores[0].rms[j], ch
    assert scores[0].rms[names.index("phi")] < 0.01


def test_counts_are_worded_for_one(tmp_path):
    from mavobs.replay.session import summary_lines
    text = "\n".join(summary_lines(replay_file(SAMPLE_TLOG, ["hgo"], VEHICLE, progress=False)))
    assert "1 reset," in text and "1 resets" not in text
    twice = tmp_path / "twice.tlog"
    twice.write_bytes(SAMPLE_TLOG.read_bytes() * 2)
    text = "\n".join(summary_lines(replay_file(twice, ["hgo"], VEHICLE, progress=False)))
    assert "time_boot_ms reset 1 time (reboot)" in text and "1 times" not in text


def test_a_measurement_from_flush_is_kept_like_one_from_feed(monkeypatch):
    """The builder may hold the last ATTITUDE for its position: what flush() returns at the end
    of the log is a sample like the others (phases, reset flags, inputs)."""
    from mavobs.mavlink import measurement as M
    from mavobs.replay.collect import Collector
    from mavobs.replay.reader import read_tlog

    last = {}

    def flush(self):
        if self in last:
            return None
        last[self] = True
        v = np.zeros(S.N_STATE)
        return M.Measurement(t_us=10 ** 12, values=v, fresh=np.ones(S.N_STATE, bool),
                             have=np.ones(S.N_STATE, bool), segment=self.segment, gap=False,
                             dt_s=None, position_source="local")

    monkeypatch.setattr(M.MeasurementBuilder, "flush", flush)
    col = Collector(VEHICLE)
    n_att = 0
    for m in read_tlog(SIM4):
        col.feed(m)
        n_att += m.get_type() == "ATTITUDE"
    tr = col.tracks()[7]
    assert tr.t_us[-1] == 10 ** 12 and tr.n >= n_att
    for arr in (tr.armed, tr.crashed, tr.est_reset, tr.u_servo, tr.u_target, tr.landed_state):
        assert len(arr) == tr.n
