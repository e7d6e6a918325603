"""``mavobs bench replay`` measures the command as a user runs it beside the in-process figure.

Smoke runs on the short 4 Hz sim log: the rows and ratios are printed and well formed. The
speed goal itself is the benchmark's verdict, never asserted here (figures vary with load)."""

from __future__ import annotations

import json
from pathlib import Path

from mavobs import cli

SIM4 = Path(__file__).resolve().parents[1] / "data" / "sim-guided-4hz-sysid7.tlog"


def test_bench_replay_prints_the_process_row_and_its_ratio(capsys):
    assert cli.main(["bench", "replay", "--file", str(SIM4), "--repeat", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("load (/proc/loadavg")
    assert "processes: " in out and "bytecode cached for both" in out
    for row in ("replay (hgo)", "mavlogdump ", "mavlogdump_net", "mavobs replay (process)"):
        assert row in out, out
    assert "as a user runs it (whole processes): mavlogdump " in out
    assert ("goal >= 1.5x: met" in out) or ("goal >= 1.5x: NOT met" in out)


def test_bench_replay_json_of_two_logs(capsys):
    assert cli.main(["bench", "replay", "--file", str(SIM4), str(SIM4), "--repeat", "1",
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["files"]) == 2 and doc["goal"] == 1.5 and len(doc["loadavg"]) == 2
    for res in doc["files"]:
        names = [r["name"] for r in res["rows"]]
        assert names == ["replay (hgo)", "mavlogdump", "mavlogdump_net", "mavobs replay (process)"]
        assert res["mavobs_replay_s"] > 0 and res["mavlogdump_s"] > 0
        assert abs(res["ratio_process"] - res["mavlogdump_s"] / res["mavobs_replay_s"]) < 0.01
        assert res["met_process"] == (res["ratio_process"] >= 1.5)
        assert "--observer hgo --out" in res["command"]
    assert doc["met_process"] == all(r["met_process"] for r in doc["files"])
    assert doc["bytecode"] == "cached" and all(r["bytecode"] == "cached" for r in doc["files"])


def test_bench_replay_env_bytecode_keeps_the_environment(monkeypatch):
    """--bytecode cached: both processes write their bytecode to the run's own prefix (nothing
    into the checkout) whatever PYTHONDONTWRITEBYTECODE says; env: the environment as it is."""
    from mavobs.bench import replay as B
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    monkeypatch.delenv("PYTHONPYCACHEPREFIX", raising=False)
    cached = B._env("cached", "/tmp/x-pycache")
    assert "PYTHONDONTWRITEBYTECODE" not in cached and cached["PYTHONPYCACHEPREFIX"] == "/tmp/x-pycache"
    env = B._env("env", "/tmp/x-pycache")
    assert env["PYTHONDONTWRITEBYTECODE"] == "1" and "PYTHONPYCACHEPREFIX" not in env
    for e in (cached, env):
        assert e["PYTHONPATH"].split(":")[0] == str(Path(B.__file__).resolve().parents[2])


def test_bench_replay_checks_every_file_before_measuring(tmp_path, capsys):
    missing = tmp_path / "missing.tlog"
    assert cli.main(["bench", "replay", "--file", str(SIM4), str(missing), "--repeat", "1"]) == 2
    captured = capsys.readouterr()
    assert "no such file" in captured.err and "mavobs replay (process)" not in captured.out
