"""`mavobs replay --json` (issue 10 item 7): one document on stdout, a top-level 'logs' list with
one entry per log (and vehicle): damage, segments, scores per observer and channel with units
in the key names; the human table goes to stderr. And --observer defaults to hgo, as run and
demo do."""

import json
import re

import pytest

from mavobs import cli
from mavobs.data import SAMPLE_TLOG
from mavobs.model import state as S

TLOG = str(SAMPLE_TLOG)


def _table(text: str) -> dict:
    """{(observer, channel): (unit, rms)} from the human table."""
    out = {}
    for ln in text.splitlines():
        m = re.match(r"^(\w+)\s+(vx|vy|vz|dphi|dtheta|dpsi|phi|theta|psi)\s+(\S+)\s+(\S+)", ln)
        if m:
            out[(m.group(1), m.group(2))] = (m.group(3), float(m.group(4)))
    return out


def test_the_observer_defaults_to_hgo(capsys):
    assert cli.main(["replay", TLOG]) == 0
    table = _table(capsys.readouterr().out)
    assert {o for o, _ in table} == {"hgo"} and len(table) == 9


def test_json_is_one_document_that_says_what_the_table_says(capsys):
    assert cli.main(["replay", TLOG, "--observer", "hgo,smo", "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    table = _table(cap.err)                         # the human output went to stderr
    assert len(table) == 18
    assert doc["command"] == "replay" and doc["exit_code"] == 0 and doc["outcome"] == "done"
    assert doc["observers"] == ["hgo", "smo"]
    (log,) = doc["logs"]
    assert log["path"] == TLOG and log["sysid"] == 1
    assert log["damage"]["records"] > 0 and "crc_fail_total" in log["damage"]
    assert "telemetry" in log["damage"] and log["damage"]["telemetry"]["resets"] == 0
    assert len(log["segments"]) == 1 and log["segments"][0]["samples"] == log["usable"]["samples"]
    assert set(log["scores"]) == {"hgo", "smo"}
    for obs in ("hgo", "smo"):
        ch = log["scores"][obs]["channels"]
        assert set(ch) == {"vx", "vy", "vz", "dphi", "dtheta", "dpsi", "phi", "theta", "psi"}
        for name, c in ch.items():
            unit, rms = table[(obs, name)]
            assert c["unit"] == unit == S.STATE_UNITS[S.STATE_NAMES.index(name)]
            suffix = {"m/s": "m_s", "rad/s": "rad_s", "rad": "rad"}[unit]
            assert c[f"rms_{suffix}"] == pytest.approx(rms, rel=1e-3)     # the table's 4 digits
            assert f"mse_{suffix.replace('_', '2_')}2" in c and f"fpm_{suffix}" in c
    assert set(log["bqr"]) >= {"vx", "velocity", "rates"}


def test_a_skipped_log_is_an_entry_that_says_why(capsys, tmp_path):
    import random
    bad = tmp_path / "noise.tlog"                  # readable, but no vehicle in it
    bad.write_bytes(random.Random(0).randbytes(4000))
    rc = cli.main(["replay", TLOG, str(bad), "--json"])
    cap = capsys.readouterr()
    assert rc == 2
    doc = json.loads(cap.out)
    assert doc["exit_code"] == 2 and "1 of 2 logs skipped" in doc["error"]
    good, skipped = doc["logs"]
    assert good["path"] == TLOG and "scores" in good
    assert skipped["skipped"] is True and skipped["path"] == str(bad) and skipped["error"]
