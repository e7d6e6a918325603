"""``mavobs bench sweep`` runs and reports its figures (no speed is asserted: the goals are the
benchmark's, on the machine it runs on)."""

import json

import pytest

from mavobs import cli

pytestmark = [pytest.mark.slow]


def test_bench_sweep_reports_its_figures(capsys):
    assert cli.main(["bench", "sweep", "--cases", "2", "--case-s", "0.2", "--noop", "5",
                     "--reference-s", "0.2", "--workers", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    one = doc["workers"]["1"]
    assert one["cases_per_s"] > 0 and one["overhead_per_case_s"] > 0 and one["latency_s"] > 0
    assert doc["case_10s_s"] > 0 and "overhead_pct_of_case" in doc and len(doc["loadavg"]) == 2


def test_bench_sweep_bad_option_is_one_line(capsys):
    assert cli.main(["bench", "sweep", "--cases", "0"]) == 2
    err = capsys.readouterr().err
    assert "--cases 0" in err and "Traceback" not in err
