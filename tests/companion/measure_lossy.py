"""Measure the lossy-link flight of test_e2e_faults.py over many runs (the bounds there and the
README's link-fault table come from it):

    python tests/companion/measure_lossy.py [RUNS] [-- SIM_ARGS...]

Each run flies hgo + backstepping, hold 3 s then helix 5 s, against ``sim-vehicle --lockstep
--seed 3 --loss 0.2 --jitter 50`` (or SIM_ARGS) and prints one line: tracking RMS of the true
position per phase and axis, the estimate's position RMS, the worst distance from the
reference, setpoints sent and the sim's lock-step timeouts; then the worst of each over the
runs. The seed is fixed, yet runs differ: the companion's set-up (mode, arm, take-off, rate
requests) is paced in wall time while the sim free-runs, so the flight starts at a different
simulated time in each run (t = 13 to 190 s seen) and meets a different stretch of noise and
faults (each packet's fate is keyed on its send time: docs/lockstep.md). Before the sim's lossy
period estimate (commit 34c37a0) answers were also applied at wall-clock-dependent times, and
load widened the spread 2x; run it beside a CPU burner to check that it no longer does."""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from flight import fly, tilt_deg  # noqa: E402

from mavobs.model import state as S  # noqa: E402

MISSION = "hold@3+helix@5"
DEFAULT_SIM_ARGS = ("--loss", "0.2", "--jitter", "50")


def measure(out_dir, sim_args=DEFAULT_SIM_ARGS) -> dict:
    f = fly(out_dir, "hgo", "backstepping", mission=MISSION, telemetry_hz=50.0, sim_args=sim_args)
    sc = f.score
    sel = sc.controlled
    tx = sc.truth[sel]
    dev = np.linalg.norm(tx[:, S.POS] - sc.ref[sel], axis=1)
    tilt = tilt_deg(tx[:, S.PHI], tx[:, S.THETA])
    return {"exit": f.result.exit_code,
            "hold": np.asarray(sc.phase_track["hold"]), "helix": np.asarray(sc.phase_track["helix"]),
            "est_pos": float(np.max(sc.est_rms[S.POS])), "dev": float(np.nanmax(dev)), "tilt": float(np.max(tilt)),
            "setpoints": f.session.loop.stats.setpoints,
            "timeouts": len(re.findall(r"lock-step peer silent", f.sim_log_text()))}


def main(argv: list[str]) -> int:
    runs = int(argv[0]) if argv and argv[0] != "--" else 5
    sim_args = tuple(argv[argv.index("--") + 1:]) if "--" in argv else DEFAULT_SIM_ARGS
    rows = []
    for i in range(runs):
        with tempfile.TemporaryDirectory() as d:
            r = measure(d, sim_args)
        rows.append(r)
        print(f"run {i}: exit {r['exit']}  hold RMS {np.round(r['hold'], 3)} m  helix RMS "
              f"{np.round(r['helix'], 3)} m  est pos {r['est_pos']:.3f} m  worst distance "
              f"{r['dev']:.3f} m  tilt {r['tilt']:.0f} deg  setpoints {r['setpoints']}  lock-step timeouts {r['timeouts']}",
              flush=True)
    print(f"worst of {runs}: hold {max(r['hold'].max() for r in rows):.3f} m, helix "
          f"{max(r['helix'].max() for r in rows):.3f} m, est pos {max(r['est_pos'] for r in rows):.3f} m, "
          f"distance {max(r['dev'] for r in rows):.3f} m, tilt {max(r['tilt'] for r in rows):.0f} deg, fewest setpoints "
          f"{min(r['setpoints'] for r in rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
