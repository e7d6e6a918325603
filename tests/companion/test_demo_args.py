"""`mavobs demo` arguments that cannot give what they ask, refused before the emulator starts."""

from mavobs import cli


def test_a_hold_too_short_to_meet_the_gust_is_refused(capsys, tmp_path):
    rc = cli.main(["demo", "--hold", "1", "--out-dir", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "--hold 1: the gust comes 2 s into the hold" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d" / "sim.log").exists()      # nothing was started


# --- issue 10: names before the banner, --json on a mistake, the gust train, the rows -----

import json
from types import SimpleNamespace

import pytest

from mavobs.commands import demo


@pytest.mark.parametrize("flag, name, what", [("--observer", "nope", "observer"),
                                              ("--controller", "pid", "controller")])
def test_an_unknown_name_is_refused_before_the_banner(capsys, tmp_path, flag, name, what):
    rc = cli.main(["demo", flag, name, "--out-dir", str(tmp_path / "d")])
    cap = capsys.readouterr()
    assert rc == 2, cap.err
    assert f"unknown {what} '{name}': choose one of" in cap.err and len(cap.err.strip().splitlines()) == 1
    assert cap.out == ""                                   # no banner, nothing started
    assert not (tmp_path / "d" / "sim.log").exists()


def test_json_on_a_mistake_is_one_document_and_the_line_still_on_stderr(capsys, tmp_path):
    rc = cli.main(["demo", "--hold", "1", "--json", "--out-dir", str(tmp_path / "d")])
    cap = capsys.readouterr()
    assert rc == 2
    doc = json.loads(cap.out)
    assert doc["command"] == "demo" and doc["exit_code"] == 2 and doc["outcome"] == "user mistake"
    assert "--hold 1" in doc["error"] and "--hold 1" in cap.err


def test_help_lists_the_observers_and_controllers(capsys):
    from mavobs.controllers import CONTROLLERS
    from mavobs.observers import OBSERVERS
    with pytest.raises(SystemExit):
        cli.main(["demo", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert ", ".join(OBSERVERS) in out and ", ".join(CONTROLLERS) in out


@pytest.mark.parametrize("hold", [3.0, 6.0, 14.0, 45.0, 600.0])
def test_the_gust_ends_with_the_hold_and_the_next_one_after_the_landing(hold):
    lead = 2.0
    windows = demo.demo_gusts(hold, lead)
    starts = [w[0] for w in windows]
    for g0, gd in windows:
        assert gd <= hold - lead + 1e-9               # ends by the end of the gust hold
        assert gd == min(demo.GUST_DURATION_S, hold - lead)
    gaps = [b - a for a, b in zip(starts, starts[1:])]
    # a gust phase that starts `lead` before one window ends `hold` later; the next window
    # comes after that plus the landing
    assert all(g >= hold - lead + demo.LANDING_S for g in gaps)
    assert starts[0] == demo.GUST_FIRST_S and starts[-1] + gaps[0] >= demo.GUST_SPAN_S


def _session(**kw):
    base = dict(interrupted=False, taken_over=None, flight_faults=[])
    base.update(kw)
    return SimpleNamespace(**base)


def test_the_gust_row_says_what_happened():
    args = SimpleNamespace(gust=6.0)
    before = SimpleNamespace(phases=[("hold", 7.0), ("helix", 30.0)])
    at = SimpleNamespace(phases=[("hold", 7.0), ("helix", 30.0), ("gust", 45.0)])
    assert "interrupted (Ctrl-C) before the gust phase" in demo._gust_not_met(args, _session(interrupted=True), before)
    assert "interrupted (Ctrl-C) before the gust came" in demo._gust_not_met(args, _session(interrupted=True), at)
    assert "the flight ended first (crash" in demo._gust_not_met(
        args, _session(flight_faults=["crash: ground contact"]), before)
    assert "not met" in demo._gust_not_met(args, _session(), at)
    assert demo._gust_not_met(SimpleNamespace(gust=0.0), _session(), at) == "none (--gust 0)"
    assert "after the interruption (Ctrl-C)" in demo._emulator_text(130, _session(interrupted=True))
    assert demo._emulator_text(130, _session()) == "stopped by the demo when the flight ended"
    assert demo._emulator_text(3, _session()) == "sim_vehicle exit 3"
