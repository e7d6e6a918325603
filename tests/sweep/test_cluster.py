"""``mavobs sweep`` on a real Dask cluster on loopback (a ``dask scheduler`` and two ``dask
worker`` processes): a worker SIGKILLed mid-sweep has its case run again elsewhere, RESULTS
holds every case exactly once, with the numbers a local in-process run of each case gives; an
interrupted sweep (SIGINT) leaves a valid file that ``--resume`` completes without running a
finished case again."""

from __future__ import annotations

import json
import math
import signal
import time
from pathlib import Path

import pytest

from cluster_helpers import Cluster, mavobs, rows_in, stop, wait_until
from mavobs.sweep import results, runner, spec as specmod
from mavobs.sweep.casemetrics import METRICS

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

#: 12 cases of 2 simulated seconds (1.5-4 s of wall each at load 10 on 2 cores)
SPEC = """\
[sweep]
kind = "simulate"
duration_s = 2.0
seeds = 3
[base]
gust_n = 2.0
gust_start_s = 1.0
[grid]
observer = ["hgo", "smo"]
controller = ["backstepping", "smc"]
"""
#: wall seconds a whole 12-case sweep may take here (measured 25-40 s at load 7-10)
SWEEP_TIMEOUT_S = 600.0


def _same(a, b) -> bool:
    return (a == b) or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                        and math.isnan(b))


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        c.start()
        yield c
    finally:
        c.close()


def test_worker_killed_mid_sweep_every_case_once_with_local_numbers(tmp_path, cluster):
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "r.csv"
    t0 = time.monotonic()
    proc = mavobs(["sweep", str(spec_path), "--out", str(out), "--scheduler", cluster.address,
                   "--no-progress", "--json"], tmp_path / "sweep.out", tmp_path / "sweep.err")
    try:
        # a case is running on each worker while earlier ones are written: kill one of them
        wait_until(lambda: rows_in(out) >= 2, SWEEP_TIMEOUT_S, "first rows", [proc])
        # ... and worker w0 is running one (the scheduler says which)
        running = wait_until(lambda: cluster.processing("w0"), SWEEP_TIMEOUT_S,
                             "a case on w0", [proc])
        t_kill = time.monotonic() - t0
        victim = cluster.workers[0]
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=30)
        rc = proc.wait(timeout=SWEEP_TIMEOUT_S)
    finally:
        stop(proc)
    err = (tmp_path / "sweep.err").read_text()
    assert rc == 0, err + cluster.log("scheduler.log")
    assert victim.returncode == -signal.SIGKILL
    assert "Traceback" not in err
    doc = json.loads((tmp_path / "sweep.out").read_text().strip().splitlines()[-1])
    rows = results.read_rows(out)
    ids = [r["case_id"] for r in rows]
    sp = specmod.load(spec_path)
    assert sorted(ids) == sorted(c.case_id for c in sp.cases)      # each case exactly once
    assert doc["run"] == 12 and doc["lost"] == [] and doc["error"] == 0
    # the case w0 was running when it died was run again, elsewhere, and written once
    assert all(ids.count(k.removeprefix("case-")) == 1 for k in running), (running, ids)
    # the same numbers as each case run here, in this process, one after the other
    by_id = {r["case_id"]: r for r in rows}
    for case in sp.cases:
        local = runner.run_case(case)
        got = by_id[case.case_id]
        assert local["status"] == got["status"] == "ok"
        for m in METRICS:
            assert _same(local[m], got[m]), (case.axes, case.seed, m, local[m], got[m])
    print(f"cluster sweep: killed worker 0 at {t_kill:.1f} s, sweep {doc['wall_s']:.1f} s "
          f"({doc['cases_per_s']:.2f} cases/s)")


def test_interrupted_sweep_resumes_without_recomputing(tmp_path, cluster):
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(SPEC.replace("duration_s = 2.0", "duration_s = 3.0"))
    out = tmp_path / "r.csv"
    proc = mavobs(["sweep", str(spec_path), "--out", str(out), "--scheduler", cluster.address,
                   "--no-progress"], tmp_path / "a.out", tmp_path / "a.err")
    try:
        wait_until(lambda: rows_in(out) >= 2, SWEEP_TIMEOUT_S, "first rows", [proc])
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=120)
    finally:
        stop(proc)
    err = (tmp_path / "a.err").read_text()
    assert rc == 130, err
    assert "Traceback" not in err and "--resume" in err, err
    before = results.read_rows(out)
    k = len(before)
    assert 2 <= k < 12, k
    assert len({r["case_id"] for r in before}) == k
    raw_before = out.read_bytes()
    proc = mavobs(["sweep", str(spec_path), "--out", str(out), "--scheduler", cluster.address,
                   "--no-progress", "--resume", "--json"], tmp_path / "b.out", tmp_path / "b.err")
    try:
        rc = proc.wait(timeout=SWEEP_TIMEOUT_S)
    finally:
        stop(proc)
    assert rc == 0, (tmp_path / "b.err").read_text()
    doc = json.loads((tmp_path / "b.out").read_text().strip().splitlines()[-1])
    assert doc["already_done"] == k and doc["run"] == 12 - k        # nothing done run again
    assert out.read_bytes().startswith(raw_before)                  # those rows untouched
    after = results.read_rows(out)
    assert sorted(r["case_id"] for r in after) == sorted(c.case_id for c in specmod.load(spec_path).cases)


def test_tune_on_the_cluster_gives_the_serial_result(tmp_path, cluster):
    """`mavobs tune smc --scheduler ADDR` evaluates each generation on the cluster's workers;
    the gains it finds are the one-process run's."""
    from mavobs import cli
    from mavobs.controllers import load_controller_config

    common = ["tune", "smc", "--generations", "2", "--population", "6", "--seed", "3",
              "--duration", "1", "--dt", "0.01", "--no-progress"]
    dist, ser = tmp_path / "dist.toml", tmp_path / "ser.toml"
    assert cli.main([*common, "--scheduler", cluster.address, "--out", str(dist)]) == 0
    assert cli.main([*common, "--out", str(ser)]) == 0
    assert load_controller_config("smc", dist).params.tolist() == \
        load_controller_config("smc", ser).params.tolist()
