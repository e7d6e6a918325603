"""``python -m mavobs replay FLIGHT.ulg`` as a user runs it: a subprocess, with --json and
--out, on the real PX4 SITL ULog and on a ULog next to a tlog in one run."""

import csv
import json
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"
SITL = DATA / "px4-1.16-sih-offboard.ulg"
SITL_TLOG = DATA / "px4-1.16-sih-offboard.tlog"
HW = DATA / "px4-auav-x21-hardware.ulg"
TIMEOUT_S = 600          # a loaded 2-core machine: 20-40 s measured


def _run(*args):
    return subprocess.run([sys.executable, "-m", "mavobs", "replay", *map(str, args)],
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def test_cli_replays_a_ulog_with_json_and_csv(tmp_path):
    out = tmp_path / "x.csv"
    p = _run(SITL, "--observer", "hgo,smo,ekbf", "--out", out, "--json")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    doc = json.loads(p.stdout)
    assert doc["exit_code"] == 0 and doc["outcome"]
    (log,) = doc["logs"]
    assert log["damage"]["format"] == "ulog" and log["damage"]["px4_version"] == "PX4 v1.16.0"
    assert log["damage"]["topics_used"]["body rates"].startswith("vehicle_angular_velocity")
    assert [m["mode"] for m in log["modes"]][:4] == ["AUTO.LOITER", "AUTO.TAKEOFF",
                                                     "AUTO.LOITER", "OFFBOARD"]
    assert any("PX4 reset counter" in r["cause"] for r in log["autopilot_resets"])
    assert {p["phase"] for p in log["phases"]} >= {"airborne", "disarmed"}
    assert set(log["scores"]) == {"hgo", "smo", "ekbf"}
    assert all(s["samples"] > 4000 for s in log["scores"].values())
    assert doc["csv"]["rows"] == log["usable"]["samples"]
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == doc["csv"]["rows"] and rows[0]["file"] == SITL.name
    assert {"hgo_vx_m_s", "ekbf_vz_m_s", "ref_vx_m_s", "phase", "est_reset"} <= set(rows[0])
    assert sum(r["est_reset"] == "1" for r in rows) >= 1


def test_cli_replays_ulogs_and_a_tlog_side_by_side_with_a_plot(tmp_path):
    out, png = tmp_path / "all.csv", tmp_path / "p.png"
    p = _run(SITL, SITL_TLOG, HW, "--observer", "hgo", "--out", out, "--plot", png,
             "--all-phases")
    assert p.returncode == 0, p.stderr
    text = p.stdout
    assert text.count("== ") == 3
    assert "modes: AUTO.LOITER" in text and "modes: MANUAL at 0.0 s" in text
    assert "topic missing: vehicle_angular_velocity" in text
    pngs = sorted(q.name for q in tmp_path.glob("p-*.png"))
    assert len(pngs) == 3 and all((tmp_path / q).stat().st_size > 10_000 for q in pngs)
    with open(out, newline="") as f:
        files = {r["file"] for r in csv.DictReader(f)}
    assert files == {SITL.name, SITL_TLOG.name, HW.name}


def test_cli_bad_ulog_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.ulg"
    bad.write_text("this is not a log\n")
    p = _run(bad, "--observer", "hgo", "--json")
    assert p.returncode == 2
    assert p.stderr.strip().startswith("mavobs: ") and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    doc = json.loads(p.stdout)
    assert doc["exit_code"] == 2 and "not a ULog" in doc["error"]
