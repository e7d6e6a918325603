"""The sweep file: every mistake is one line (exit 2, nothing written); case ids are stable and
name the case's full parameters; grid x random x seeds expand as documented."""

from __future__ import annotations

import pytest

from mavobs import cli, config
from mavobs.sweep import spec as specmod

GOOD = """\
[sweep]
duration_s = 2.0
seeds = 2
[base]
gust_start_s = 1.0
[grid]
observer = ["hgo", "smo"]
controller = ["backstepping", "smc"]
[random]
samples = 3
seed = 4
gust_n = {uniform = [0.0, 3.0]}
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_expansion_and_stable_ids(tmp_path):
    p = _write(tmp_path, GOOD)
    a, b = specmod.load(p), specmod.load(p)
    assert len(a.cases) == 2 * 2 * 3 * 2
    assert a.axes == ("observer", "controller", "draw", "gust_n")
    assert {c.axes["draw"] for c in a.cases} == {0, 1, 2}
    assert [c.case_id for c in a.cases] == [c.case_id for c in b.cases]
    assert len({c.case_id for c in a.cases}) == len(a.cases)
    assert {c.seed for c in a.cases} == {0, 1}
    # the draws are made once: each meets every grid point
    draws = {c.axes["gust_n"] for c in a.cases}
    assert len(draws) == 3 and all(0.0 <= g <= 3.0 for g in draws)
    # the id is of the case, not of its place: the grid in another order gives the same ids
    q = _write(tmp_path, GOOD.replace('["hgo", "smo"]', '["smo", "hgo"]'), "q.toml")
    assert {c.case_id for c in specmod.load(q).cases} == {c.case_id for c in a.cases}
    # any field of the case is in its id: a change of a [base] value makes every case new
    r = _write(tmp_path, GOOD.replace("gust_start_s = 1.0", "gust_start_s = 1.5"), "r.toml")
    assert not {c.case_id for c in specmod.load(r).cases} & {c.case_id for c in a.cases}
    # the full fields are in the case (defaults filled in)
    c0 = a.cases[0]
    assert c0.params["duration_s"] == 2.0 and c0.params["vehicle"] == "ekbf_smc"


def test_gain_axes_are_columns_and_reach_the_config(tmp_path):
    p = _write(tmp_path, "[sweep]\nduration_s = 1.0\n[base]\nobserver = \"hgo\"\n"
               "[grid]\nobserver_gains.eps = [0.01, 0.02]\n")
    s = specmod.load(p)
    assert s.axes == ("observer_gains.eps",)
    assert [c.params["observer_gains"] for c in s.cases] == [{"eps": 0.01}, {"eps": 0.02}]
    from mavobs.sweep import simcase
    _, obs, _, _ = simcase.build(specmod.instance(s.cases[1]))
    assert obs.config.eps == 0.02


def test_shipped_sweep_loads_and_checks():
    from mavobs.sweep import runner
    s = specmod.load(config.resolve("sweeps", "observers_vs_controllers"))
    runner.check_cases(s)
    assert len(s.cases) == 72


BAD = [
    ("[sweep]\nkind = 'simulate'\nspeed = 2\n", "unknown key 'speed'"),
    ("[sweep]\n[grids]\nobserver = ['hgo']\n", "unknown table [grids]"),
    ("[grid]\nobserver = ['hgo']\n", "no [sweep] table"),
    ("[sweep]\nkind = 'fly'\n", "kind: choose simulate or flight"),
    ("[sweep]\n[grid]\nobservr = ['hgo']\n", "unknown key 'observr'"),
    ("[sweep]\n[grid]\nobserver = 'hgo'\n", "expected a non-empty list"),
    ("[sweep]\n[grid]\nobserver = ['hgo', 'xyz']\n", "unknown observer 'xyz'"),
    ("[sweep]\n[grid]\nseed = [1, 2]\n", "seeds"),
    ("[sweep]\nseeds = 0\n", "choose 1..100000 seeds"),
    ("[sweep]\nseeds = [1, 1]\n", "a seed is listed twice"),
    ("[sweep]\n[grid]\nobserver = ['hgo', 'hgo']\n", "are the same case"),
    ("[sweep]\n[random]\ngust_n = {uniform = [0, 3]}\n", "give samples = N"),
    ("[sweep]\n[random]\nsamples = 2\ngust_n = {gauss = [0, 3]}\n", "unknown distribution 'gauss'"),
    ("[sweep]\n[random]\nsamples = 2\ngust_n = {uniform = [3, 0]}\n", "need lo <= hi"),
    ("[sweep]\nduration_s = -1\n", "duration_s: must be in"),
    ("[sweep]\n[base]\nmission = 'spiral'\n", "unknown mission 'spiral'"),
    ("[sweep]\n[grid]\nobserver_gains.epsilon = [0.1]\n", "unknown key 'epsilon'"),
    ("[sweep]\n[base]\ngust_n = 'strong'\n", "expected a number"),
    ("[sweep\n", "not valid TOML"),
]


@pytest.mark.parametrize("text,words", BAD, ids=[w for _, w in BAD])
def test_bad_sweep_file_is_one_line(tmp_path, capsys, text, words):
    p = _write(tmp_path, text)
    out = tmp_path / "r.csv"
    assert cli.main(["sweep", str(p), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("mavobs: "), err
    assert words in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("argv,words", [
    (["--out", "r.txt"], "must end in .csv or .parquet"),
    (["--out", "r.csv", "--workers", "0"], "--workers 0"),
    (["--out", "r.csv", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
    ([], "--out RESULTS"),
    (["--out", "nowhere/r.csv"], "does not exist"),
])
def test_bad_options_are_one_line(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    p = _write(tmp_path, GOOD)
    assert cli.main(["sweep", str(p), *argv, "--no-progress"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], err


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                     # nobody listens there
    p = _write(tmp_path, GOOD)
    rc = cli.main(["sweep", str(p), "--out", str(tmp_path / "r.csv"), "--no-progress",
                   "--scheduler", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot reach a Dask scheduler" in err and "Traceback" not in err, err


@pytest.mark.parametrize("name", ["observers_vs_controllers", "sweeps/observers_vs_controllers"])
def test_shipped_sweep_by_name(tmp_path, capsys, name):
    # resolved (the next check, of --out, is the one that speaks)
    assert cli.main(["sweep", name, "--out", str(tmp_path / "r.txt")]) == 2
    err = capsys.readouterr().err
    assert "must end in .csv or .parquet" in err, err
