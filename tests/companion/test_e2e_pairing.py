"""Issue 12, defect 1 end to end: the emulator sends each cycle in ArduCopter 4.x's order
(ATTITUDE before LOCAL_POSITION_NED / GLOBAL_POSITION_INT of the same time_boot_ms: its
default now), or the old position-first order, or 4.x order with the messages of a cycle
stamped up to 3 ms apart; the companion flies a helix in lock-step and the position it logs
at time T must be the emulator's true position at T (noise off: the same instant gives the
same number; one cycle old is |v| x 10 ms off, ~4-9 mm on this helix)."""

import csv

import numpy as np
import pytest

from tests.companion.flight import fly

AXES = ("x", "y", "z")


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _position_error_at_same_instant(flight_dir):
    log = _rows(next(flight_dir.glob("log_*.csv")))
    truth = {round(float(r["t_s"]) * 1000): r for r in _rows(next(flight_dir.glob("truth_*.csv")))}
    errs = []
    for r in log:
        tr = truth.get(round(float(r["t_s"]) * 1000))
        if tr is None or not r["y_x"]:
            continue
        errs.append([float(r[f"y_{a}"]) - float(tr[a]) for a in AXES])
    return np.abs(np.array(errs))


@pytest.mark.parametrize("order,jitter", [("ardupilot4", "0"), ("position-first", "0"), ("ardupilot4", "3")])
def test_logged_position_is_the_truth_at_the_same_instant(tmp_path, monkeypatch, order, jitter):
    monkeypatch.setenv("SIM_VEHICLE_MSG_ORDER", order)
    monkeypatch.setenv("SIM_VEHICLE_CYCLE_JITTER_MS", jitter)
    f = fly(tmp_path, mission="helix@6", sim_args=["--no-noise"])
    assert f.result.exit_code == 0, (f.events, f.sim_log_text()[-2000:])
    err = _position_error_at_same_instant(tmp_path)
    assert len(err) > 400, f"only {len(err)} logged samples matched a truth sample"
    # the helix moves: one cycle late would be off by |v| x 10 ms (> 2 mm at its speed)
    assert err.max() < 2e-4, f"worst {err.max(axis=0)} m ({order}, jitter {jitter} ms)"
    assert "lock-step peer silent" not in f.sim_log_text()
