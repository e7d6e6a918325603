"""Measurements on paper 1's (ireaco2013) runs and the closed forms they are checked against.

Pure functions of a :class:`mavobs.simulate.SimResult` (one row per observer sample, mavobs
state order, z up, SI) and of the gains; no I/O. Used by :mod:`mavobs.experiments.ireaco2013`.

Closed forms (the gust is absent from the observers' model copy, eq. 22-23 / 29, so it is an
unknown constant acceleration ``d = F_z / m`` in the error dynamics of the z channel):

* HGO (eq. 27-28, K1 = a1/eps, K2 = a2/eps^2): steady ``e_z = eps^2 d / a2``,
  ``e_vz = a1 eps d / a2`` (e = x - x^);
* SMO (eq. 30-32) on its sliding surface: ``e_z = 0``, and the equivalent injection
  sign_eq = e_vz / lambda1 gives de_vz = d - (lambda2/lambda1) e_vz, so ``e_vz = lambda1 d /
  lambda2``;
* backstepping z loop (eq. 16-21) on the estimate, steady: the commanded acceleration
  z1 (1 + a7 a8) - (a7 + a8) vz^ must cancel d, so with vz^ = -b d the tracking error is
  ``|d| (1 + (a7 + a8) b) / (1 + a7 a8)`` plus the observer's position bias.
"""

from __future__ import annotations

import math

import numpy as np

from mavobs.model.state import ATT, CHANNELS, POS, RATE, VEL, Z


def trans_err(res) -> np.ndarray:
    """(N,) norm of the translational estimation error [x, y, z (m), vx, vy, vz (m/s)] per
    sample (m and m/s summed as numbers), the paper's Figs. 10-11 / 20-21 together."""
    e = res.est_error
    return np.linalg.norm(np.concatenate([e[:, POS], e[:, VEL]], axis=1), axis=1)


def att_err(res) -> np.ndarray:
    """(N,) norm of the attitude estimation error [Euler angles (rad), Euler rates (rad/s)]
    per sample (Figs. 16 and 18)."""
    e = res.est_error
    return np.linalg.norm(np.concatenate([e[:, ATT], e[:, RATE]], axis=1), axis=1)


def rms(v) -> float:
    v = np.asarray(v, dtype=float)
    return float(np.sqrt(np.mean(v * v))) if v.size else math.nan


def scales(res) -> dict:
    """The ranges the maneuver gives each signal (the scale of the paper's figures, against
    which "near zero" is read): z step (m), the move's length (m), its peak speed (m/s), the
    peak Euler angle flown (rad)."""
    rp, rv = res.ref_pos, res.ref_vel
    return {
        "z_step_m": float(np.ptp(rp[:, 2])),
        "move_m": float(np.linalg.norm(rp[-1] - rp[0])),
        "xy_move_m": float(np.max(np.abs(rp[-1, :2] - rp[0, :2]))),
        "peak_speed_m_s": float(np.max(np.linalg.norm(rv, axis=1))),
        "peak_angle_rad": float(np.max(np.abs(res.x[:, ATT]))),
    }


def window(res, t0: float, t1: float) -> np.ndarray:
    """Boolean mask of the samples with t0 <= t < t1."""
    return (res.t >= t0) & (res.t < t1)


def summary(res, tg: float, window_s: float) -> dict:
    """The numbers the claims read: the window before the gust [tg - window_s, tg), the last
    window of the run, and RMS over the no-wind part [0, tg), the whole run and after tg."""
    before = window(res, tg - window_s, tg)
    end = res.t >= res.t[-1] - window_s
    e, pe = res.est_error, res.pos_error
    te, ae = trans_err(res), att_err(res)
    return {
        "est_pos_before": float(np.max(np.linalg.norm(e[before, POS], axis=1))),
        "est_vel_before": float(np.max(np.linalg.norm(e[before, VEL], axis=1))),
        "track_before": float(np.max(np.linalg.norm(pe[before], axis=1))),
        "xy_end": float(np.max(np.abs(pe[end][:, :2]))),
        "z_end": float(np.mean(pe[end][:, 2])),
        "z_drift_end": float(np.ptp(pe[end][:, 2])),
        "angle_end": float(max(np.max(np.abs(res.x[end][:, ATT])),
                               np.max(np.abs(res.x_hat[end][:, ATT])))),
        "est_pos_end": float(np.max(np.linalg.norm(e[end][:, POS], axis=1))),
        "est_vel_end": float(np.max(np.linalg.norm(e[end][:, VEL], axis=1))),
        "vz_bias_end": float(np.mean(e[end][:, VEL][:, 2])),
        "z_bias_end": float(np.mean(e[end][:, Z])),
        "rms_no_wind": rms(te[res.t < tg]),
        "rms_run": rms(te),
        "rms_after": rms(te[res.t >= tg]),
        "rms_att_run": rms(ae),
        "peak_trans_no_wind": float(np.max(te[res.t < tg])),
        "late_trans_no_wind": float(np.max(te[window(res, min(1.0, tg / 2), tg)])),
        "peak_att_run": float(np.max(ae)),
        "late_att_run": float(np.max(ae[res.t >= min(1.0, tg / 2)])),
    }


def settle_time(t, err, band: float, t_end: float) -> float:
    """First time after which ``err`` stays within ``band`` up to ``t_end`` (inf if never)."""
    t = np.asarray(t)
    sel = t < t_end
    out = np.abs(np.asarray(err)[sel]) > band
    if not out.any():
        return float(t[0])
    last = int(np.nonzero(out)[0][-1])
    return float(t[sel][last + 1]) if last + 1 < int(sel.sum()) else math.inf


def reaching(res, lambda1, observer_dt_s: float, t_end: float) -> list[dict]:
    """Step 1 of the SMO (eq. 32) per measured channel (phi, theta, psi, x, y, z): the reaching
    time t1 (first time after which |e_q| stays within the discrete sign's chatter band
    2 lambda1 dt, up to ``t_end``), the paper's bound |e_q(0)| / (lambda1 - max|e_dq| on
    [0, t1]) (inf when lambda1 does not dominate) and whether t1 <= bound."""
    out = []
    lam = np.broadcast_to(np.asarray(lambda1, dtype=float), (6,))
    e = res.est_error
    for c, (q, dq) in enumerate(CHANNELS):
        band = 2.0 * lam[c] * observer_dt_s
        t1 = settle_time(res.t, e[:, q], band, t_end)
        upto = res.t <= t1 if math.isfinite(t1) else res.t < t_end
        edq = float(np.max(np.abs(e[upto, dq])))
        margin = lam[c] - edq
        bound = abs(float(e[0, q])) / margin if margin > 0 else math.inf
        out.append({"channel": c, "t1": t1, "bound": bound, "band": band,
                    "ok": math.isfinite(t1) and t1 <= bound + observer_dt_s})
    return out


def decay_rates(t, err, t_from: float, t_to: float, hi: float, lo: float) -> tuple[float, float]:
    """(early, late) exponential decay rates (1/s) of |err| over [t_from, t_to): the slope of
    log|err| while it falls from ``hi`` to sqrt(hi lo) and from there to ``lo`` (the decade
    ends read on the running maximum, so chattering does not count as decay). A finite-time
    law speeds up as the error shrinks (late >> early); an exponential one does not."""
    t = np.asarray(t)
    sel = (t >= t_from) & (t < t_to)
    tt, ee = t[sel], np.abs(np.asarray(err)[sel])
    if tt.size < 3:
        return math.nan, math.nan
    env = np.maximum.accumulate(ee[::-1])[::-1]       # envelope: max of |err| from t onwards
    mid = math.sqrt(hi * lo)

    def t_at(level):
        idx = np.nonzero(env <= level)[0]
        return float(tt[idx[0]]) if idx.size else math.nan

    ta, tm, tb = t_at(hi), t_at(mid), t_at(lo)
    early = math.log(hi / mid) / (tm - ta) if tm > ta else math.nan
    late = math.log(mid / lo) / (tb - tm) if tb > tm else math.nan
    return early, late


def replay(observer, res, x_hat0, dt: float) -> np.ndarray:
    """(N, 12) estimates of ``observer`` run open loop on the recorded measurements and inputs
    of ``res`` (the same (y, u) the closed-loop observer saw: u of the previous sample held)."""
    observer.reset(np.asarray(x_hat0, dtype=float).copy())
    out = np.empty_like(res.x_hat)
    out[0] = x_hat0
    for i in range(1, res.t.size):
        out[i] = observer.step(res.y[i], res.u[i - 1], dt).x
    return out


def z_closed_form(d: float, a7: float, a8: float, vel_bias: float, pos_bias: float) -> float:
    """Steady z tracking error (m) of the backstepping loop on an estimate with velocity bias
    ``vel_bias`` * |d| and position bias ``pos_bias`` * |d| (see the module docstring)."""
    return abs(d) * (1.0 + (a7 + a8) * vel_bias) / (1.0 + a7 * a8) + abs(d) * pos_bias
