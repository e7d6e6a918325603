"""`mavobs bench link --json` runs end to end and reports its rows (no speed assertion: speed
goals live in the benchmark, not in tests)."""

import json
import math

import pytest

from mavobs.cli import main

pytestmark = pytest.mark.e2e


def test_bench_link_json_rows(capsys):
    rc = main(["bench", "link", "--seconds", "0.5", "--observers", "hgo", "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err                      # (a failed run prints no JSON: say why)
    rows = json.loads(cap.out)
    assert [r["name"] for r in rows] == ["hgo"]
    r = rows[0]
    assert set(r) == {"name", "p50_ms", "p99_ms", "cpu_percent"}
    assert all(math.isfinite(r[k]) and r[k] > 0 for k in ("p50_ms", "p99_ms", "cpu_percent"))


def test_bench_link_unknown_observer_is_one_line(capsys):
    assert main(["bench", "link", "--observers", "nope"]) == 2
    assert "unknown observer 'nope'" in capsys.readouterr().err
