"""The fault options: one clear line for each bad value; counters printed at exit; a seed
gives the same faults (lock-step, no client: simulated time only)."""

from __future__ import annotations

import pytest

from sim_vehicle.cli import main
from sv_helpers import free_udp_port
from sv_security import fault_counts


@pytest.mark.parametrize("args,needle", [
    (["--loss", "1.5"], "--loss 1.5: a probability must be between 0 and 1"),
    (["--duplicate", "-0.1"], "--duplicate -0.1: a probability"),
    (["--corrupt", "nan"], "--corrupt nan: must be a finite number"),
    (["--delay", "-5"], "--delay -5.0: milliseconds from 0 to 60000"),
    (["--jitter", "1e9"], "--jitter 1000000000.0: milliseconds from 0 to 60000"),
    (["--blackout", "10"], "--blackout '10': want START:LEN"),
    (["--blackout", "10:0"], "want START >= 0 and LEN > 0"),
    (["--blackout=-1:5"], "want START >= 0 and LEN > 0"),
    (["--lockstep", "--faults", "both", "--jitter", "20"], "--faults in/both with --lockstep"),
])
def test_bad_fault_values_are_one_line_errors(args, needle, capsys):
    assert main([*args, "--no-out", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1, err


def _run(capsys, *faults, seed="4"):
    port = free_udp_port()                      # nobody listens: sends refused, counted apart
    assert main(["--lockstep", "--duration", "20", "--out", f"127.0.0.1:{port}", "--stream-rate", "10",
                 "--seed", seed, *faults]) == 0
    return fault_counts(capsys.readouterr().out)


def test_counters_are_printed_and_the_seed_reproduces_them(capsys):
    spec = ["--loss", "0.1", "--duplicate", "0.05", "--reorder", "0.05", "--corrupt", "0.02",
            "--jitter", "30", "--blackout", "5:2"]
    a = _run(capsys, *spec)
    assert a == _run(capsys, *spec)
    assert a != _run(capsys, *spec, seed="5")
    n = a["sent"]
    assert n > 1000
    assert a["lost"] / (n - a["blacked_out"]) == pytest.approx(0.1, abs=0.03)
    assert a["duplicated"] > 0 and a["reordered"] > 0 and a["corrupted"] > 0
    # 2 s of a 20 s run (plus what was in flight into the window) blacked out
    assert a["blacked_out"] / n == pytest.approx(0.1, abs=0.02)
