"""``kind = "flight"``: a case is a whole ``mavobs run --arm`` flight against a lock-stepped
sim-vehicle, two processes on the worker over UDP loopback, scored against the truth."""

from __future__ import annotations

import json
import math

import pytest

from cluster_helpers import mavobs, stop
from mavobs.sweep import results

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

SPEC = """\
[sweep]
kind = "flight"
duration_s = 3.0
[base]
mission = "hold"
timeout_s = 300.0
[grid]
observer = ["hgo", "smo"]
"""


def test_flight_sweep_rows_are_scored_flights(tmp_path):
    spec = tmp_path / "f.toml"
    spec.write_text(SPEC)
    out = tmp_path / "f.csv"
    proc = mavobs(["sweep", str(spec), "--out", str(out), "--workers", "2", "--no-progress",
                   "--json"], tmp_path / "o.txt", tmp_path / "e.txt")
    try:
        rc = proc.wait(timeout=900)
    finally:
        stop(proc)
    err = (tmp_path / "e.txt").read_text()
    assert rc == 0, err
    doc = json.loads((tmp_path / "o.txt").read_text())
    assert doc["run"] == 2 and doc["ok"] == 2, doc
    rows = results.read_rows(out)
    assert sorted(r["observer"] for r in rows) == ["hgo", "smo"]
    for r in rows:
        assert r["status"] == "ok" and r["n_faults"] == 0, r
        # a hold at 2 m in the emulator's noise: centimetres, not metres
        assert math.isfinite(r["tracking_rms_m"]) and r["tracking_rms_m"] < 0.3, r
        assert math.isfinite(r["estimate_rms_m"]) and r["estimate_rms_m"] < 0.3, r


def test_flight_spec_checks_its_fields(tmp_path, capsys):
    from mavobs import cli
    spec = tmp_path / "f.toml"
    spec.write_text(SPEC.replace('mission = "hold"', 'mission = "hold@5"'))
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "f.csv")]) == 2
    err = capsys.readouterr().err
    assert "without @SECONDS" in err and "Traceback" not in err
