"""Scoring a companion run against sim_vehicle's ``--truth`` CSV (the only place the truth is
read: observers never see it). Both files are in the model frame (NWU, z up), times in
autopilot seconds, so the truth is interpolated at the companion log's rows.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

import warnings

import numpy as np

from mavobs.errors import UserError
from mavobs.model import state as S
from mavobs.model.angles import wrap_pi_array


def read_csv(path: str) -> dict[str, np.ndarray]:
    """Columns of a CSV as float arrays (empty cells NaN)."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(rows) < 2:
        raise UserError(f"{path}: no data rows")
    head = rows[0]
    data = np.full((len(rows) - 1, len(head)), np.nan)
    for i, r in enumerate(rows[1:]):
        for j, v in enumerate(r[:len(head)]):
            if v != "":
                try:
                    data[i, j] = float(v)
                except ValueError:
                    pass
    return {h: data[:, j] for j, h in enumerate(head)}


@dataclass
class Score:
    t: np.ndarray                     # companion rows' time, s
    controlled: np.ndarray            # rows where a setpoint was sent
    truth: np.ndarray                 # (n, 12) truth at the rows
    est: np.ndarray                   # (n, 12)
    ref: np.ndarray                   # (n, 3) reference position (NaN where not controlling)
    est_rms: np.ndarray               # (12,) estimate - truth RMS over the mission
    track_rms: np.ndarray             # (3,) truth - reference RMS over the mission
    phase_track: dict = field(default_factory=dict)   # phase -> (3,) RMS
    gust: dict = field(default_factory=dict)
    truth_thrust_n: np.ndarray | None = None    # true U1 at the rows


def _rms(a: np.ndarray, axis=0) -> np.ndarray:
    """NaN-ignoring RMS; NaN (no warning) where nothing is left (a flight interrupted before
    control began)."""
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # "Mean of empty slice"
        return np.sqrt(np.nanmean(a * a, axis=axis))


def score_run(log_csv: str, truth_csv: str, phases=(), gust_window=None) -> Score:
    """Estimation and tracking errors; ``phases`` [(name, t_start)] from the session,
    ``gust_window`` (start_s, duration_s) for the gust response."""
    log = read_csv(log_csv)
    tr = read_csv(truth_csv)
    t = log["t_s"]
    tt = tr["t_s"]
    truth = np.column_stack([np.interp(t, tt, tr[n]) for n in S.STATE_NAMES])
    est = np.column_stack([log[f"x_{n}"] for n in S.STATE_NAMES])
    ref = np.column_stack([log["ref_x"], log["ref_y"], log["ref_z"]])
    ctrl = np.isfinite(log["sp_thrust_norm"])
    err = est - truth
    err[:, S.ATT] = wrap_pi_array(err[:, S.ATT])
    if ctrl.any():
        i0, i1 = np.flatnonzero(ctrl)[[0, -1]]
        mission = np.zeros_like(ctrl)
        mission[i0:i1 + 1] = True
    else:
        mission = np.ones_like(ctrl)
    est_rms = _rms(err[mission])
    e_tr = truth[:, S.POS] - ref
    track_rms = _rms(e_tr[ctrl]) if ctrl.any() else np.full(3, np.nan)
    sc = Score(t, ctrl, truth, est, ref, est_rms, track_rms,
               truth_thrust_n=np.interp(t, tt, tr["thrust_n"]) if "thrust_n" in tr else None)
    bounds = list(phases) + [("end", math.inf)]
    for (name, t0), (_, t1) in zip(bounds[:-1], bounds[1:]):
        sel = ctrl & (t >= t0) & (t < t1)
        if sel.any():
            key = name if name not in sc.phase_track else f"{name}@{t0:.0f}"
            sc.phase_track[key] = _rms(e_tr[sel])
    if gust_window is not None:
        g0, gd = gust_window
        g1 = g0 + (gd if math.isfinite(gd) else 1e9)
        before = ctrl & (t >= g0 - 2.0) & (t < g0)
        during = ctrl & (t >= g0) & (t < g1)
        last = ctrl & (t >= max(g0, g1 - 2.0)) & (t < g1)
        after = ctrl & (t >= g1) & (t < g1 + 5.0)
        ez = e_tr[:, 2]
        if during.any():
            k = np.nanargmax(np.abs(np.where(during, ez, 0.0)))
            sc.gust = {
                "start_s": g0, "duration_s": gd,
                "z_err_before_m": float(_rms(ez[before])) if before.any() else math.nan,
                "z_err_peak_m": float(ez[k]), "t_peak_s": float(t[k] - g0),
                "z_err_end_m": float(np.nanmean(ez[last])) if last.any() else math.nan,
                "z_err_after_m": float(_rms(ez[after])) if after.any() else math.nan,
                "xy_err_during_m": float(np.nanmax(np.hypot(e_tr[during, 0], e_tr[during, 1]))),
            }
    return sc
