"""Observer config values out of their documented range are refused by the real CLI (``mavobs
run --observer-config FILE``) in one line naming the file, the key and the range, exit 2,
before any link is opened (they were a numba TypingError, a MemoryError or a hang)."""

from __future__ import annotations

import re

import pytest

from mavobs import cli
from mavobs.config import CONFIG_DIR


def _copy_with(tmp_path, name: str, key: str, value: str):
    text = (CONFIG_DIR / "observers" / f"{name}.toml").read_text()
    new, n = re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {value}", text)
    if n == 0:
        new = text + f"\n{key} = {value}\n"
    path = tmp_path / f"{name}_bad.toml"
    path.write_text(new)
    return path


CASES = [
    ("hgo", "eps", "1e-300", "0.001..10"),       # was a numba TypingError traceback
    ("hgo", "eps", "1e-9", "0.001..10"),         # was a hang (4e7 RK4 sub-steps a sample)
    ("hgo", "eps", "1000.0", "0.001..10"),
    ("hgo", "substep_eps", "5.0", "0.01..0.5"),
    ("ekbf", "max_substep_s", "1e-9", "1e-05..0.1"),   # was a hang
    ("ekbf", "r_diag", "[1e-300, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3]",
     "1e-12..1e+06"),
    ("ekf", "max_substep_s", "1e-9", "0.0001..0.1"),
    ("ukf", "max_substep_s", "5e-5", "0.0001..0.1"),      # 26 ms a 10 ms sample at 1e-5
    ("ekf", "sigma_alpha", "0.0", "0.0001..1"),
    ("smo", "max_substep_s", "1e-9", "1e-05..0.1"),
    ("smco", "max_substep_s", "1e-9", "0.0001..0.1"),
    ("smco", "tau_s", "1e-12", "0.001..100"),
    ("smfo", "memory", "1000000000", "1..1000000"),  # was a MemoryError traceback (89.4 GiB)
    ("iecon2006", "ts_s", "1e-9", "0.001..1"),
    ("iecon2006", "theta", "1e9", "0.1..100"),
]


@pytest.mark.parametrize("name,key,value,rng", CASES, ids=[f"{c[0]}-{c[1]}-{c[2][:8]}" for c in CASES])
def test_out_of_range_observer_config_is_one_line_exit_2(tmp_path, capsys, name, key, value, rng):
    path = _copy_with(tmp_path, name, key, value)
    rc = cli.main(["run", "--connect", "udpin:127.0.0.1:0", "--observer", name,
                   "--observer-config", str(path), "--heartbeat-timeout", "0.2", "--quiet"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("mavobs: "), err
    assert "Traceback" not in err
    assert str(path) in lines[0] and key in lines[0] and rng in lines[0], lines[0]


@pytest.mark.parametrize("name", ["hgo", "smo", "ekbf", "ekf", "smco", "smfo", "iecon2006"])
def test_shipped_observer_configs_are_inside_their_ranges(name):
    from mavobs.observers import make_observer

    for stem in (name, f"{name}_flight"):
        if (CONFIG_DIR / "observers" / f"{stem}.toml").is_file():
            make_observer(name, "smfo2023" if name in ("smco", "smfo") else "ekbf_smc",
                          config=stem)
