"""Scores of each observer against the autopilot's own estimate (the reference).

Reference: the track's values, i.e. LOCAL_POSITION_NED or GLOBAL_POSITION_INT velocities
(whichever the measurement path used, NWU) and the ATTITUDE body rates converted to Euler rates
(frames.py). Scored channels: the estimated ones, vx, vy, vz (m/s) and dphi, dtheta, dpsi
(rad/s), over the samples where every observer ran (not reset samples), so the observers are
compared on the same samples. Indices (mavobs.metrics): RMS, MSE, FPM, SPM of
e = estimate - reference, sample means over ATTITUDE samples (not resampled to a uniform grid).

BQR (paper 4, Table 3): per channel, the observer whose MSE and SPM are both the smaller
("none" if no observer wins both); and over the velocity block and the rate block (MSE and SPM
summed over the three channels of the block, same units).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.model import state as S
from mavobs.replay.run import Replay

CHANNELS = (S.VX, S.VY, S.VZ, S.DPHI, S.DTHETA, S.DPSI)
BLOCKS = {"velocity": (S.VX, S.VY, S.VZ), "rates": (S.DPHI, S.DTHETA, S.DPSI)}


@dataclass
class Score:
    """Per observer, per scored channel: rms, mse, fpm, spm (each (6,) in CHANNELS order)."""

    name: str
    n: int
    rms: np.ndarray
    mse: np.ndarray
    fpm: np.ndarray
    spm: np.ndarray


def common_samples(rep: Replay) -> np.ndarray:
    ok = np.isfinite(rep.reference[:, list(CHANNELS)]).all(axis=1)
    for r in rep.runs:
        ok &= r.scored
    return ok


def score(rep: Replay) -> tuple[list[Score], dict[str, str]]:
    """Scores of every run and the BQR verdicts {channel or block name: observer|'none'}."""
    ok = common_samples(rep)
    ch = list(CHANNELS)
    scores = []
    for r in rep.runs:
        if not ok.any():
            nan = np.full(len(ch), np.nan)
            scores.append(Score(r.name, 0, nan, nan, nan, nan))
            continue
        est, ref = r.x[ok][:, ch], rep.reference[ok][:, ch]
        scores.append(Score(r.name, int(ok.sum()), metrics.rms(est, ref), metrics.mse(est, ref),
                            metrics.fpm(est, ref), metrics.spm(est, ref)))
    verdict: dict[str, str] = {}
    if scores and ok.any():
        for j, c in enumerate(ch):
            verdict[S.STATE_NAMES[c]] = metrics.bqr({s.name: (s.mse[j], s.spm[j]) for s in scores})
        for block, cols in BLOCKS.items():
            jj = [ch.index(c) for c in cols]
            verdict[block] = metrics.bqr({s.name: (float(s.mse[jj].sum()), float(s.spm[jj].sum()))
                                          for s in scores})
    return scores, verdict


def table_lines(scores: list[Score], verdict: dict[str, str]) -> list[str]:
    """The per-observer table and the BQR line, as text."""
    units = {S.VX: "m/s", S.VY: "m/s", S.VZ: "m/s", S.DPHI: "rad/s", S.DTHETA: "rad/s", S.DPSI: "rad/s"}
    out = [f"{'observer':<10} {'channel':<7} {'unit':<6} {'RMS':>10} {'MSE':>10} {'FPM':>10} {'SPM':>10}"]
    for s in scores:
        for j, c in enumerate(CHANNELS):
            out.append(f"{s.name:<10} {S.STATE_NAMES[c]:<7} {units[c]:<6} {s.rms[j]:>10.4g} "
                       f"{s.mse[j]:>10.4g} {s.fpm[j]:>10.4g} {s.spm[j]:>10.4g}")
    if scores:
        out.append(f"scored on {scores[0].n} samples common to every observer")
    if verdict:
        out.append("BQR (paper 4: smaller MSE and SPM): " +
                   ", ".join(f"{k} {v}" for k, v in verdict.items()))
    return out
