"""Scores of each observer against the autopilot's own estimate (the reference).

Reference: the track's values, i.e. LOCAL_POSITION_NED or GLOBAL_POSITION_INT velocities
(whichever the measurement path used, NWU) and the ATTITUDE angles and body rates converted to
Euler rates (frames.py). Scored channels: the estimated ones, vx, vy, vz (m/s) and dphi, dtheta,
dpsi (rad/s), and the attitude phi, theta, psi (rad: the observer's filtered angles against
ATTITUDE, where an observer whose attitude lags shows; psi's error wrapped to [-pi, pi)), over
the samples where every observer ran (not reset samples) and in the scored flight phases
(airborne unless --all-phases, ``Replay.in_phase``), so the observers are compared on the same
samples. BQR is decided on the estimated channels only (every pose observer measures the angles). Indices (mavobs.metrics): RMS, MSE, FPM, SPM of
e = estimate - reference, sample means over ATTITUDE samples (not resampled to a uniform grid).

BQR (paper 4, Table 3): per channel, the observer whose MSE and SPM are both the smaller
("none" if no observer wins both); and over the velocity block and the rate block (MSE and SPM
summed over the three channels of the block, same units). An observer that measures a channel
(smco, smfo run with every state measured) is scored there on its own input, the autopilot's
estimate: it is left out of that channel's BQR comparison (and of a block's when it measures
any channel of it), and the table says so (``excluded``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.model import state as S
from mavobs.model.angles import wrap_pi_array
from mavobs.replay.damage import counted
from mavobs.replay.run import Replay

#: scored channels, in the order of Score's arrays: the estimated ones (BQR), then the angles
ESTIMATED = (S.VX, S.VY, S.VZ, S.DPHI, S.DTHETA, S.DPSI)
ANGLES = (S.PHI, S.THETA, S.PSI)
CHANNELS = ESTIMATED + ANGLES
BLOCKS = {"velocity": (S.VX, S.VY, S.VZ), "rates": (S.DPHI, S.DTHETA, S.DPSI)}


@dataclass
class Score:
    """Per observer, per scored channel: rms, mse, fpm, spm (each (9,) in CHANNELS order)."""

    name: str
    n: int
    rms: np.ndarray
    mse: np.ndarray
    fpm: np.ndarray
    spm: np.ndarray
    measured: tuple[str, ...] = ()     # scored channels it measures (its own input there; the
                                       # angles for every pose observer)


def scorable(rep: Replay) -> tuple[np.ndarray, list[int]]:
    """(rows, channels): the samples where every observer ran and the reference is finite on
    the channels that have a reference on most samples (a log without position has no
    velocity reference: those channels are left out, NaN in the table)."""
    ok = np.ones(rep.idx.size, dtype=bool) if rep.in_phase is None else rep.in_phase.copy()
    for r in rep.runs:
        ok &= r.scored
    ref = rep.reference
    chans = [c for c in CHANNELS if ok.any() and np.isfinite(ref[ok, c]).mean() >= 0.5]
    if chans:
        ok &= np.isfinite(ref[:, chans]).all(axis=1)
    else:
        ok[:] = False
    return ok, chans


def common_samples(rep: Replay) -> np.ndarray:
    return scorable(rep)[0]


def score(rep: Replay) -> tuple[list[Score], dict[str, str]]:
    """Scores of every run and the BQR verdicts {channel or block name: observer|'none'}."""
    ok, chans = scorable(rep)
    ch = list(CHANNELS)
    jj_ok = [ch.index(c) for c in chans]
    scores = []
    for r in rep.runs:
        vals = {k: np.full(len(ch), np.nan) for k in ("rms", "mse", "fpm", "spm")}
        if ok.any():
            est, ref = r.x[ok][:, chans], rep.reference[ok][:, chans]
            if S.PSI in chans:                 # psi unwrapped on both sides: wrap the error
                j = chans.index(S.PSI)
                est[:, j] = ref[:, j] + wrap_pi_array(est[:, j] - ref[:, j])
            for k, f in (("rms", metrics.rms), ("mse", metrics.mse), ("fpm", metrics.fpm),
                         ("spm", metrics.spm)):
                vals[k][jj_ok] = f(est, ref)
        meas = () if r.mask is None else tuple(S.STATE_NAMES[c] for c in chans if r.mask[c])
        scores.append(Score(r.name, int(ok.sum()), vals["rms"], vals["mse"], vals["fpm"], vals["spm"],
                            measured=meas))
    verdict: dict[str, str] = {}
    if scores and ok.any():
        for c in (c for c in chans if c in ESTIMATED):
            j = ch.index(c)
            cand = {s.name: (s.mse[j], s.spm[j]) for s in scores if S.STATE_NAMES[c] not in s.measured}
            verdict[S.STATE_NAMES[c]] = metrics.bqr(cand) if cand else "none"
        for block, cols in BLOCKS.items():
            if all(c in chans for c in cols):
                jj = [ch.index(c) for c in cols]
                names = {S.STATE_NAMES[c] for c in cols}
                cand = {s.name: (float(s.mse[jj].sum()), float(s.spm[jj].sum()))
                        for s in scores if not names & set(s.measured)}
                verdict[block] = metrics.bqr(cand) if cand else "none"
    return scores, verdict


def _cell(v: float) -> str:
    """A table cell: '-' where there is nothing to score (the CSV keeps NaN/empty)."""
    return f"{v:>10.4g}" if np.isfinite(v) else f"{'-':>10}"


def table_lines(scores: list[Score], verdict: dict[str, str]) -> list[str]:
    """The per-observer table and the BQR line, as text."""
    units = {c: S.STATE_UNITS[c] for c in CHANNELS}
    out = [f"{'observer':<10} {'channel':<7} {'unit':<6} {'RMS':>10} {'MSE':>10} {'FPM':>10} {'SPM':>10}"]
    for s in scores:
        for j, c in enumerate(CHANNELS):
            out.append(f"{s.name:<10} {S.STATE_NAMES[c]:<7} {units[c]:<6} {_cell(s.rms[j])} "
                       f"{_cell(s.mse[j])} {_cell(s.fpm[j])} {_cell(s.spm[j])}")
    if any(not np.isfinite(v) for s in scores for v in (*s.rms, *s.mse, *s.fpm, *s.spm)):
        out.append("-: no reference for that channel on the scored samples (not scored)")
    if scores:
        out.append(f"scored on {counted(scores[0].n, 'sample')} common to every observer; phi, "
                   f"theta, psi: the observer's attitude against ATTITUDE (a lag shows there), "
                   f"not in BQR")
    if verdict:
        out.append("BQR (paper 4: smaller MSE and SPM): " +
                   ", ".join(f"{k} {v}" for k, v in verdict.items()))
        est = {S.STATE_NAMES[c] for c in ESTIMATED}
        for s in scores:
            own = [m for m in s.measured if m in est]
            if own:
                out.append(f"BQR excluded {s.name} on {', '.join(own)}: it measures them "
                           f"(scored on its own input: filtering, not estimation)")
    return out
