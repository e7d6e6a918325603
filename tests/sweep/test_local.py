"""``mavobs sweep`` on its embedded LocalCluster: Ctrl-C at a terminal (SIGINT to the whole
process group, the worker processes included) leaves a valid RESULTS (CSV; Parquet where
pyarrow is installed), no traceback and no process behind; ``--resume`` completes it without running a finished case again."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from cluster_helpers import mavobs, stop, wait_until
from mavobs.sweep import results, spec as specmod

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

SPEC = """\
[sweep]
duration_s = 3.0
seeds = 3
[grid]
observer = ["hgo", "smo"]
controller = ["backstepping", "smc"]
"""


def _group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_ctrl_c_at_the_terminal_then_resume(tmp_path, ext):
    if ext == ".parquet":
        pytest.importorskip("pyarrow")
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / f"r{ext}"
    journal = results.journal_of(out) if ext == ".parquet" else out

    def journal_rows():
        try:
            return max(0, journal.read_bytes().count(b"\n") - 1)
        except OSError:
            return 0

    proc = mavobs(["sweep", str(spec), "--out", str(out), "--workers", "2", "--no-progress"],
                  tmp_path / "a.out", tmp_path / "a.err")
    pgid = proc.pid                       # its own session: the group of a terminal's job
    try:
        wait_until(lambda: journal_rows() >= 2, 600, "first rows", [proc])
        os.killpg(pgid, signal.SIGINT)    # what Ctrl-C at a terminal does
        rc = proc.wait(timeout=120)
        wait_until(lambda: _group_gone(pgid), 60, "the worker processes to stop")
    finally:
        stop(proc)
        if not _group_gone(pgid):
            os.killpg(pgid, signal.SIGKILL)
    err = (tmp_path / "a.err").read_text()
    assert rc == 130, err
    assert "Traceback" not in err and "--resume" in err, err
    assert out.is_file()
    if ext == ".parquet":
        assert not journal.exists()                 # the Parquet file holds every row
    k = len(results.read_rows(out))
    assert 2 <= k < 12
    proc = mavobs(["sweep", str(spec), "--out", str(out), "--workers", "2", "--no-progress",
                   "--resume", "--json"], tmp_path / "b.out", tmp_path / "b.err")
    try:
        rc = proc.wait(timeout=600)
    finally:
        stop(proc)
    assert rc == 0, (tmp_path / "b.err").read_text()
    doc = json.loads((tmp_path / "b.out").read_text())
    assert doc["already_done"] == k and doc["run"] == 12 - k
    rows = results.read_rows(out)
    assert sorted(r["case_id"] for r in rows) == sorted(c.case_id for c in specmod.load(spec).cases)


def test_many_short_cases_all_once(tmp_path, capsys):
    """40 short cases on one worker are each written once."""
    from mavobs import cli
    spec = tmp_path / "s.toml"
    spec.write_text("[sweep]\nduration_s = 0.2\nseeds = 40\n[grid]\nobserver = [\"hgo\"]\n")
    out = tmp_path / "r.csv"
    assert cli.main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress",
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["run"] == 40
    rows = results.read_rows(out)
    assert sorted(r["case_id"] for r in rows) == sorted(c.case_id for c in specmod.load(spec).cases)
