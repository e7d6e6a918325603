"""RESULTS files: CSV and Parquet rows read back exactly as written, a row cut short by a kill
dropped on --resume, a Parquet journal folded in, another sweep's file refused; the report's
statistics and figures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from mavobs import cli
from mavobs.errors import UserError
from mavobs.sweep import report, results
from mavobs.sweep.casemetrics import METRICS

AXES = ("observer", "gust_n")


def _row(i: int, observer: str, gust: float, rng) -> dict:
    r = {"case_id": f"{i:016x}", "observer": observer, "gust_n": gust, "seed": i % 3,
         "status": "ok", "n_faults": 0, "faults": "", "wall_s": float(rng.uniform(1, 2))}
    r.update({m: float(rng.uniform(0, 1)) for m in METRICS})
    r["settling_s"] = math.inf if i % 4 == 0 else r["settling_s"]
    return r


def _rows(n=12, seed=0):
    rng = np.random.default_rng(seed)
    return [_row(i, ("hgo", "smo")[i % 2], (0.0, 2.5)[(i // 2) % 2], rng) for i in range(n)]


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_rows_round_trip_and_resume(tmp_path, ext):
    if ext == ".parquet":
        pytest.importorskip("pyarrow")
    path = tmp_path / f"r{ext}"
    cols = results.columns(AXES)
    rows = _rows()
    w = results.ResultsWriter(path, cols, resume=False)
    for r in rows[:5]:
        w.write(r)
    w.write(rows[0])                      # a case already written is not written again
    w.close()
    with pytest.raises(UserError, match="exists"):
        results.ResultsWriter(path, cols, resume=False)
    w = results.ResultsWriter(path, cols, resume=True)
    assert w.done == {r["case_id"] for r in rows[:5]}
    for r in rows[5:]:
        w.write(r)
    w.close()
    back = results.read_rows(path)
    assert [b["case_id"] for b in back] == [r["case_id"] for r in rows]
    for b, r in zip(back, rows):
        for c in cols:
            assert b[c] == r[c] or (isinstance(r[c], float) and math.isnan(r[c])), c
    assert not results.journal_of(path).exists()


def test_csv_row_cut_short_by_a_kill_is_dropped(tmp_path):
    path = tmp_path / "r.csv"
    cols = results.columns(AXES)
    rows = _rows(4)
    w = results.ResultsWriter(path, cols, resume=False)
    for r in rows[:3]:
        w.write(r)
    w.close()
    with open(path, "a") as fh:           # half a row, as a SIGKILL mid-write leaves it
        fh.write(rows[3]["case_id"] + ",hgo,2.5")
    assert len(results.read_rows(path)) == 3
    w = results.ResultsWriter(path, cols, resume=True)
    assert rows[3]["case_id"] not in w.done
    w.write(rows[3])
    w.close()
    assert [r["case_id"] for r in results.read_rows(path)] == [r["case_id"] for r in rows]


def test_parquet_journal_of_an_interrupted_sweep_is_read(tmp_path):
    pytest.importorskip("pyarrow")
    path = tmp_path / "r.parquet"
    cols = results.columns(AXES)
    rows = _rows(6)
    w = results.ResultsWriter(path, cols, resume=False)
    for r in rows:
        w.write(r)
    w._fh.flush()                         # killed before close: the journal holds the rows
    assert results.journal_of(path).exists()
    assert [r["case_id"] for r in results.read_rows(path)] == [r["case_id"] for r in rows]
    w2 = results.ResultsWriter(path, cols, resume=True)
    assert w2.done == {r["case_id"] for r in rows}
    w2.close()
    w._fh.close()
    assert [r["case_id"] for r in results.read_rows(path)] == [r["case_id"] for r in rows]


def test_another_sweeps_file_is_refused(tmp_path):
    path = tmp_path / "r.csv"
    w = results.ResultsWriter(path, results.columns(AXES), resume=False)
    w.write(_rows(1)[0])
    w.close()
    with pytest.raises(UserError, match="columns are not this sweep's"):
        results.ResultsWriter(path, results.columns(("controller",)), resume=True)


def test_nothing_left_when_no_case_finished(tmp_path):
    path = tmp_path / "r.csv"
    w = results.ResultsWriter(path, results.columns(AXES), resume=False)
    w.close()
    assert not path.exists()


def test_report_mean_interval_and_figures(tmp_path, capsys):
    path = tmp_path / "r.csv"
    rows = _rows(12)
    w = results.ResultsWriter(path, results.columns(AXES), resume=False)
    for r in rows:
        w.write(r)
    w.close()
    figs = tmp_path / "figs"
    assert cli.main(["sweep", "--report", str(path), "--figures", str(figs), "--json"]) == 0
    import json
    doc = json.loads(capsys.readouterr().out)
    assert doc["axes"] == list(AXES) and len(doc["points"]) == 4
    for p in doc["points"]:
        sel = [r for r in rows if r["observer"] == p["point"]["observer"]
               and r["gust_n"] == p["point"]["gust_n"]]
        v = np.array([r["tracking_rms_m"] for r in sel])
        half = stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v))
        m = p["metrics"]["tracking_rms_m"]
        assert m["n"] == len(v) == 3
        assert m["mean"] == pytest.approx(v.mean())
        assert (m["lo"], m["hi"]) == pytest.approx((v.mean() - half, v.mean() + half))
        st = p["metrics"]["settling_s"]
        assert st["n"] + st["n_inf"] == 3
    names = sorted(f.name for f in figs.iterdir())
    assert names == ["box_observer.png", "heatmap_observer_gust_n.png"]
    for f in figs.iterdir():
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the table as text
    assert cli.main(["sweep", "--report", str(path), "--figures", str(figs)]) == 0
    text = capsys.readouterr().out
    assert "95 % interval" in text and "tracking_rms_m" in text


def test_report_of_a_file_that_is_no_results(tmp_path, capsys):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    assert cli.main(["sweep", "--report", str(p)]) == 2
    err = capsys.readouterr().err
    assert "not a sweep's RESULTS" in err and "Traceback" not in err


def test_report_pools_draws_and_seeds_per_grid_point(tmp_path, capsys):
    """With [random] axes the rows name their draw; a grid point's statistics take every draw
    and seed of it; --by groups by the drawn axis as well."""
    import json
    axes = ("observer", "draw", "gust_n")
    rng = np.random.default_rng(5)
    rows = []
    for i in range(12):
        r = _row(i, ("hgo", "smo")[i % 2], float(rng.uniform(0, 3)), rng)
        r = {"case_id": r.pop("case_id"), "observer": r.pop("observer"), "draw": (i // 2) % 3,
             **r}
        rows.append(r)
    draws = {}
    for r in rows:                   # the same draw has the same drawn value at every point
        r["gust_n"] = draws.setdefault(r["draw"], r["gust_n"])
    path = tmp_path / "r.csv"
    w = results.ResultsWriter(path, results.columns(axes), resume=False)
    for r in rows:
        w.write(r)
    w.close()
    assert cli.main(["sweep", "--report", str(path), "--figures", str(tmp_path / "f"),
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["axes"] == ["observer"]
    assert sorted(p["cases"] for p in doc["points"]) == [6, 6]
    assert cli.main(["sweep", "--report", str(path), "--figures", str(tmp_path / "f"),
                     "--by", "observer,gust_n", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["axes"] == ["observer", "gust_n"] and len(doc["points"]) == 6
    assert cli.main(["sweep", "--report", str(path), "--by", "wind"]) == 2
    assert "not an axis" in capsys.readouterr().err
