"""Experiment scenario keys out of range are refused by the real CLI (``mavobs experiment NAME
--config FILE``) in one line naming the file, the key and the range, exit 2, before anything
runs (physics_dt_s = -0.001 or 10 was a ValueError traceback, duration_s = 1e9 a MemoryError
traceback, physics_dt_s = 1e-9 a hang)."""

from __future__ import annotations

import re

import pytest

from mavobs import cli
from mavobs.config import CONFIG_DIR


def _copy_with(tmp_path, name: str, key: str, value: str):
    """The scenario with ``key = value``; ``key`` "readings.NAME.FIELD" sets FIELD of the
    reading NAME's table."""
    text = (CONFIG_DIR / "experiments" / f"{name}.toml").read_text()
    if key.startswith("readings."):
        _, reading, field = key.split(".")
        new, n = re.subn(rf"(?ms)(^\[readings\.{reading}\][^\[]*?^{field}\s*=)[^#\n]*",
                         rf"\g<1> {value}  ", text)
    else:
        new, n = re.subn(rf"(?m)^{key}\s*=[^#\n]*", f"{key} = {value}  ", text)
    assert n == 1, f"{key} not in {name}.toml"
    path = tmp_path / f"{name}_bad.toml"
    path.write_text(new)
    return path


CASES = [
    ("ekbf_smc", "physics_dt_s", "-0.001", "1e-05..0.01"),
    ("ekbf_smc", "physics_dt_s", "10.0", "1e-05..0.01"),
    ("ekbf_smc", "physics_dt_s", "1e-9", "1e-05..0.01"),
    ("ekbf_smc", "duration_s", "1e9", "0.1..600"),
    ("ekbf_smc", "observer_dt_s", "0.0015", "whole multiple"),
    ("ekbf_smc", "rotational_start", "3.0", ".."),
    ("ekbf_smc", "est_from_s", "1e6", ".."),
    ("ireaco2013", "physics_dt_s", "1e-9", "1e-05..0.01"),
    ("ireaco2013", "duration_s", "1e9", "0.1..600"),
    ("ireaco2013", "gust_start_s", "-5.0", ".."),
    ("ireaco2013", "control_dt_s", "100.0", "whole multiple"),
    ("smfo2023", "physics_dt_s", "1e-9", "1e-05..0.01"),
    ("smfo2023", "duration_s", "1e9", "0.1..600"),
    ("smfo2023", "jump_guard_s", "100.0", "0..4"),   # channel, period_s: readings now
    ("smfo2023", "conv_frac", "0.0", "1e-06..1"),
    ("iecon2006", "ts_s", "1e-9", "0.001..1"),
    ("iecon2006", "physics_substeps", "100000000", "1..10000"),
    # duration_s is a reading of iecon2006: refused outside its declared range (and a range
    # widened past the scenario's bound: test_a_reading_widened_past_the_scenarios_bound)
    ("iecon2006", "readings.duration_s.value", "1e9", "range [5, 20]"),
    ("iecon2006", "noise_rel", "50.0", "0..1"),
    # unknown names in a user's scenario were 'blocked' claims and exit 0
    ("ekbf_smc", "observer", '"nosuch"', "choose one of"),
    ("ireaco2013", "controller", '"nosuch"', "choose one of"),
    ("smfo2023", "observers", '["ekbf"]', "choose one of smco, smfo"),
]


@pytest.mark.parametrize("name,key,value,rng", CASES, ids=["-".join((c[0], c[1], c[2].strip('[]"'))) for c in CASES])
def test_out_of_range_scenario_is_one_line_exit_2(tmp_path, capsys, name, key, value, rng):
    path = _copy_with(tmp_path, name, key, value)
    rc = cli.main(["experiment", name, "--config", str(path), "--quick"])
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert rc == 2, cap.err
    assert len(lines) == 1 and lines[0].startswith("mavobs: "), cap.err
    assert "Traceback" not in cap.err and cap.out == ""
    named = key.split(".")[1] if key.startswith("readings.") else key.split("_dt")[0]
    assert str(path) in lines[0] and named in lines[0] and rng in lines[0], lines[0]


def test_a_reading_widened_past_the_scenarios_bound_is_refused_by_the_bound(tmp_path, capsys):
    path = _copy_with(tmp_path, "iecon2006", "readings.duration_s.range", "[5.0, 1e9]")
    path.write_text(re.sub(r"(?ms)(^\[readings\.duration_s\][^\[]*?^value\s*=)[^#\n]*",
                           r"\g<1> 1e9  ", path.read_text()))
    rc = cli.main(["experiment", "iecon2006", "--config", str(path), "--quick"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "duration_s: must be in 0.1..600 s" in err[0], err


@pytest.mark.parametrize("name", ["ekbf_smc", "ireaco2013", "smfo2023", "iecon2006"])
def test_shipped_scenarios_are_inside_their_ranges(name):
    from mavobs.experiments import get

    get(name).load()
