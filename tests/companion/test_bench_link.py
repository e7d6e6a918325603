"""`mavobs bench link --json` runs end to end and reports its rows (no speed assertion: speed
goals live in the benchmark, not in tests)."""

import json
import math

import pytest

from mavobs.cli import main

pytestmark = pytest.mark.e2e

KEYS = {"name", "p50_ms", "p99_ms", "cpu_percent"}


def _no_nan(token):
    raise AssertionError(f"{token} in the JSON")


def _finite_positive(r):
    return all(r[k] is not None and math.isfinite(r[k]) and r[k] > 0
               for k in ("p50_ms", "p99_ms", "cpu_percent"))


def test_bench_link_json_rows_with_an_echo_baseline_before_each(capsys):
    rc = main(["bench", "link", "--seconds", "0.5", "--observers", "hgo,smo", "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err                      # (a failed run prints no JSON: say why)
    rows = json.loads(cap.out, parse_constant=_no_nan)     # strict JSON: no NaN tokens
    assert [r["name"] for r in rows] == ["echo", "hgo", "echo", "smo"]
    for r in rows:
        assert set(r) == KEYS
    # a row whose window saw no answered frame has null latencies (seen once at load 10, in a
    # 0.5 s window); the others are figures
    measured = [r for r in rows if r["p50_ms"] is not None]
    assert len(measured) >= 3, rows
    for r in measured:
        assert _finite_positive(r), r


def test_bench_link_no_echo_text_table(capsys):
    rc = main(["bench", "link", "--seconds", "0.5", "--observers", "ukf", "--no-echo"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    lines = [ln.split() for ln in cap.out.splitlines()]
    body = [ln for ln in lines if ln and ln[0] in ("ukf", "echo")]
    assert [ln[0] for ln in body] == ["ukf"]
    assert "goal p99 < 1 ms: met by" in cap.out
    answered, frames = next(tok for tok in body[0] if "/" in tok).split("/")
    assert 0 < int(answered) <= int(frames) <= 126      # 0.5 s at 250 Hz (+1 at the edge)


def test_bench_link_unknown_observer_is_one_line(capsys):
    assert main(["bench", "link", "--observers", "nope"]) == 2
    assert "unknown observer 'nope'" in capsys.readouterr().err
