"""Replay's kernels run compiled (numba) or interpreted (the same Python functions, mavobs._jit):
the CSV is the same, and a short log replays without importing numba at all (its start-up,
0.7 s, was most of a short replay's wall time: issue 12 defect 7)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavobs import _jit
from mavobs.cli import main
from mavobs.model.params import load_vehicle
from mavobs.replay import run as R

DATA = Path(__file__).resolve().parents[1] / "data"
SITL47 = DATA / "sitl-arducopter47-guided-companion.tlog"
SIM4 = DATA / "sim-guided-4hz-sysid7.tlog"


def _csv(tmp_path, log, kernels, observer):
    out = tmp_path / f"{kernels}-{observer}.csv"
    assert main(["replay", str(log), "--observer", observer, "--kernels", kernels,
                 "--out", str(out)]) == 0
    return out.read_text()


@pytest.mark.parametrize("log, observer", [(SITL47, "hgo"), (SITL47, "smo,iecon2006"),
                                           (SIM4, "hgo")])
def test_interpreted_and_compiled_replay_write_the_same_csv(tmp_path, log, observer):
    a = _csv(tmp_path, log, "interpreted", observer).splitlines()
    b = _csv(tmp_path, log, "compiled", observer).splitlines()
    assert len(a) == len(b) > 50
    assert a[0] == b[0]
    worst = 0.0
    for ra, rb in zip(a[1:], b[1:]):
        for x, y in zip(ra.split(","), rb.split(",")):
            if x == y:
                continue
            worst = max(worst, abs(float(x) - float(y)))   # a text column would raise here
    assert worst <= 1e-9, worst


def test_a_short_log_replays_without_importing_numba(tmp_path):
    code = ("import sys; from mavobs.cli import main; "
            f"rc = main(['replay', {str(SITL47)!r}, '--observer', 'hgo', '--out', "
            f"{str(tmp_path / 'x.csv')!r}]); "
            "print('numba' in sys.modules, 'scipy' in sys.modules, 'matplotlib' in sys.modules); "
            "sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "False False False"


def test_auto_picks_compiled_for_a_long_pass_or_an_observer_that_only_runs_compiled(monkeypatch):
    v = load_vehicle("ekbf_smc")
    mask = np.zeros(12, dtype=bool)
    mask[[0, 1, 2, 6, 7, 8]] = True
    monkeypatch.setattr(_jit, "numba_loaded", lambda: False)
    short = np.full(500, 0.01)
    assert R.choose_kernels(["hgo"], v, mask, short) == _jit.INTERPRETED
    assert R.choose_kernels(["hgo", "iecon2006"], v, mask, short) == _jit.INTERPRETED
    assert R.choose_kernels(["hgo", "ekbf"], v, mask, short) == _jit.COMPILED
    # 2015 fixture: 2650 steps of 0.34 s, 28 RK4 sub-steps each: 2 s interpreted
    assert R.choose_kernels(["hgo"], v, mask, np.full(2650, 0.343)) == _jit.COMPILED
    assert R.choose_kernels(["hgo"], v, mask, np.full(2650, 0.343), "interpreted") == _jit.INTERPRETED
    monkeypatch.setattr(_jit, "numba_loaded", lambda: True)       # its start-up is paid
    assert R.choose_kernels(["hgo"], v, mask, short) == _jit.COMPILED
    assert _jit.mode() == _jit.COMPILED
