"""``mavobs bench observers`` runs and prints its rows (a smoke test: speed goals are never
asserted in tests)."""

import json

from mavobs import cli
from mavobs.observers import OBSERVERS


def test_bench_observers_json_rows(capsys):
    rc = cli.main(["bench", "observers", "--steps", "20", "--repeat", "1", "--no-pin",
                   "--json"])
    assert rc in (0, None)
    rows = json.loads(capsys.readouterr().out)
    names = [r["name"] for r in rows]
    assert "filterpy_ekf" in names and set(OBSERVERS) <= set(names)
    for r in rows:
        assert set(r) >= {"name", "us_per_step"}
        if r["name"] in OBSERVERS or r["name"] == "filterpy_ekf":
            assert r["us_per_step"] > 0
    ekbf = next(r for r in rows if r["name"] == "ekbf")
    assert ekbf["ratio_to_filterpy_ekf"] > 0


def test_bench_observers_text(capsys):
    rc = cli.main(["bench", "observers", "--steps", "10", "--repeat", "1", "--no-pin",
                   "--only", "hgo,ekbf"])
    assert rc in (0, None)
    out = capsys.readouterr().out
    assert "filterpy_ekf" in out and "hgo" in out and "ratio to filterpy_ekf" in out
