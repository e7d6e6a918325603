"""CSV and PNG of a replay.

CSV, one row per selected ATTITUDE sample, columns (units in the names, model frame: world NWU,
Euler Z-Y-X angles, Euler-angle rates; see mavobs.model.state)::

    file, sysid, segment, time_boot_ms, t_s,
    meas_<name>_<unit>            each measured channel (positions, angles)
    u_<input>                     the input handed to the observers (5)
    <observer>_<name>_<unit>      every observer's 12 estimates (empty where it did not run)
    ref_<name>_<unit>             the autopilot's own estimate of the estimated channels
    pos_src                       local | global
    phase                         airborne | landed | disarmed | crashed (mavobs.replay.phases)
    est_reset                     1 on the sample after a reset of the autopilot's estimate

Plot (PNG or any matplotlib format by the extension): the measured positions, then the
attitude (phi, theta; psi on its own axis) measured (ATTITUDE, black) and each observer's
estimate, then the six estimated channels (vx, vy, vz, dphi, dtheta, dpsi) against time, the
reference in black and each observer in colour (matplotlib, Agg backend: no display needed).
Lines break (NaN) where the observers restart across a gap or a reboot: no straight line is
drawn over time the log does not hold.
"""

from __future__ import annotations

import csv
from math import isfinite
from pathlib import Path

import numpy as np

from mavobs.model import state as S
from mavobs.replay.collect import POS_NAMES
from mavobs.replay.phases import PHASES
from mavobs.replay.run import Replay

REF_CHANNELS = (S.VX, S.VY, S.VZ, S.DPHI, S.DTHETA, S.DPSI)


def _unit(i: int) -> str:
    return S.STATE_UNITS[i].replace("/", "_")


def col(prefix: str, i: int) -> str:
    return f"{prefix}_{S.STATE_NAMES[i]}_{_unit(i)}"


def _meas_idx(replays: list[Replay]) -> np.ndarray:
    """Measured channels of any of the replays (a log without position measures fewer)."""
    m = np.zeros(S.N_STATE, dtype=bool)
    for rep in replays:
        m |= rep.mask
    return np.flatnonzero(m)


def header(rep: Replay, meas_idx: np.ndarray | None = None) -> list[str]:
    h = ["file", "sysid", "segment", "time_boot_ms", "t_s"]
    h += [col("meas", i) for i in (np.flatnonzero(rep.mask) if meas_idx is None else meas_idx)]
    h += [f"u_{n}" for n in S.INPUT_NAMES]
    for r in rep.runs:
        h += [col(r.name, i) for i in range(S.N_STATE)]
    h += [col("ref", i) for i in REF_CHANNELS]
    h += ["pos_src", "phase", "est_reset"]
    return h


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v + 0.0:.9g}"   # + 0.0: no "-0"


def write_csv(path: str | Path, replays: list[tuple[str, Replay]]) -> int:
    """Write the replays (label, replay) to one CSV (they must share the observer list);
    returns the number of data rows."""
    rows = 0
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        if not replays:
            return 0
        meas_idx = _meas_idx([r for _, r in replays])
        w.writerow(header(replays[0][1], meas_idx))
        for label, rep in replays:
            tr = rep.track
            seg = tr.segment[rep.idx]
            tb = tr.t_us[rep.idx] // 1000
            src = tr.pos_src[rep.idx]
            ph = rep.phase if rep.phase is not None else np.zeros(rep.idx.size, dtype=int)
            er = (tr.est_reset[rep.idx] if tr.est_reset is not None
                  else np.zeros(rep.idx.size, dtype=bool))
            # every number column of a row as Python floats, formatted as _fmt does (the same
            # text: numpy's float64 formats as the float it is; 3x faster than per numpy scalar)
            nums = np.column_stack([rep.y[:, meas_idx], rep.u] + [r.x for r in rep.runs]
                                   + [rep.reference[:, list(REF_CHANNELS)]]).tolist()
            t_s = rep.t_s.tolist()
            seg_l, tb_l, src_l = seg.tolist(), tb.tolist(), src.tolist()
            ph_l, er_l = np.asarray(ph).tolist(), np.asarray(er).tolist()
            for k in range(rep.idx.size):
                row = [label, tr.sysid, int(seg_l[k]), int(tb_l[k]), f"{t_s[k]:.3f}"]
                row += ["" if not isfinite(v) else f"{v + 0.0:.9g}" for v in nums[k]]
                row.append(POS_NAMES[src_l[k]])
                row += [PHASES[ph_l[k]], int(er_l[k])]
                w.writerow(row)
                rows += 1
    return rows


#: the plot title's words for each input mode
INPUT_TITLE = {"servo": "servo inputs", "target": "ATTITUDE_TARGET thrust input",
               "none": "input-free (hover input)"}


def broken(t_s: np.ndarray, cols: list[np.ndarray], breaks: np.ndarray):
    """(t, cols) with a NaN row inserted before every sample where ``breaks`` (n,) is set (a
    gap or reboot, not the first sample), so matplotlib breaks the line there."""
    at = np.flatnonzero(breaks[1:]) + 1 if breaks.size > 1 else np.zeros(0, dtype=int)
    if not at.size:
        return t_s, cols
    return (np.insert(t_s.astype(float), at, np.nan),
            [np.insert(np.asarray(c, dtype=float), at, np.nan) for c in cols])


def gap_breaks(rep: Replay) -> np.ndarray:
    """(n,) bool: samples after a gap or a reboot (where the plot's lines break): the
    restarts that are not estimate resets or the first sample."""
    if rep.restart is None or rep.idx.size == 0:
        return np.zeros(rep.idx.size, dtype=bool)
    out = rep.restart & ~_est_reset(rep)
    out[0] = False
    return out


def _est_reset(rep: Replay) -> np.ndarray:
    tr = rep.track
    if tr.est_reset is None or not tr.est_reset.any():
        return np.zeros(rep.idx.size, dtype=bool)
    cum = np.cumsum(tr.est_reset)
    out = np.zeros(rep.idx.size, dtype=bool)
    out[1:] = cum[rep.idx[1:]] > cum[rep.idx[:-1]]
    return out


def plot(path: str | Path, rep: Replay, title: str = "") -> None:
    """The plot (format from the extension): the measured positions (x, y | z), the attitude
    (phi, theta | psi on its own axis: psi is unwrapped and reaches tens of rad on a long
    flight, which flattened phi and theta) measured in black and each observer's estimate, then
    the six estimated channels, the autopilot's estimate in black and every observer in colour,
    against t_s. Lines break at gaps and reboots (:func:`broken`)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    brk = gap_breaks(rep)
    fig, axes = plt.subplots(5, 2, figsize=(12, 13), sharex=True)
    meas = ((axes[0, 0], (S.X, S.Y), "position (m)"), (axes[1, 0], (S.Z,), "altitude z (m)"),
            (axes[0, 1], (S.PHI, S.THETA), "angle (rad)"), (axes[1, 1], (S.PSI,), "yaw psi (rad, unwrapped)"))
    for ax, chans, ylabel in meas:
        for i in chans:
            t, (yy,) = broken(rep.t_s, [rep.y[:, i]], brk)
            ax.plot(t, yy, lw=0.9, label=f"{S.STATE_NAMES[i]} measured",
                    **({"color": "black"} if i in (S.PSI,) else {}))
        if chans[0] in (S.PHI, S.PSI):        # the attitude: each observer's estimate too
            for r in rep.runs:
                for i in chans:
                    t, (xx,) = broken(rep.t_s, [r.x[:, i]], brk)
                    ax.plot(t, xx, lw=0.7, alpha=0.85, ls="--", label=f"{S.STATE_NAMES[i]} {r.name}")
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
        ax.grid(True, alpha=0.3)
    for j, c in enumerate(REF_CHANNELS):
        ax = axes[2 + j % 3, j // 3]
        t, (yy,) = broken(rep.t_s, [rep.reference[:, c]], brk)
        ax.plot(t, yy, color="black", lw=1.2, label="autopilot")
        for r in rep.runs:
            t, (xx,) = broken(rep.t_s, [r.x[:, c]], brk)
            ax.plot(t, xx, lw=0.8, alpha=0.85, label=r.name)
        ax.set_ylabel(f"{S.STATE_NAMES[c]} ({S.STATE_UNITS[c]})")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("autopilot time (s)")
    axes[-1, 1].set_xlabel("autopilot time (s)")
    axes[2, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title or "replay", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -- the JSON document (mavobs replay --json) ------------------------------------------------

#: key suffixes of a scored channel's unit and of its square (key names hold no '/')
_UNIT_KEYS = {"m/s": ("m_s", "m2_s2"), "rad/s": ("rad_s", "rad2_s2"), "rad": ("rad", "rad2")}


def channel_scores(score, j: int, c: int) -> dict:
    """One observer's figures on scored channel ``c`` (column ``j`` of the Score)."""
    unit = S.STATE_UNITS[c]
    u, u2 = _UNIT_KEYS.get(unit, (unit.replace("/", "_"), unit.replace("/", "_") + "2"))
    return {"unit": unit, f"rms_{u}": score.rms[j], f"mse_{u2}": score.mse[j],
            f"fpm_{u}": score.fpm[j], f"spm_{u2}": score.spm[j],
            "measured": S.STATE_NAMES[c] in score.measured}


def log_entry(res, label: str) -> dict:
    """One replayed log (one vehicle of it) as a JSON-ready dict: what it is, its damage, its
    time_boot_ms segments, what was usable, the inputs, every observer's run and scores (per
    channel, units in the key names) and the BQR verdicts. One dict per log so that more
    keys can be added to it (phases, autopilot resets...) without changing the others."""
    from mavobs.replay.run import describe_inputs
    from mavobs.replay.score import CHANNELS
    from mavobs.replay.session import autopilot_resets, flight_modes

    tr, rep, st = res.track, res.replay, res.track.stats
    n_sel = int(rep.idx.size)
    seg = tr.segment[rep.idx] if n_sel else np.zeros(0, dtype=int)
    pos = {POS_NAMES[c]: int((tr.pos_src[rep.idx] == c).sum()) for c in range(len(POS_NAMES))}
    segments = []
    for k in sorted(set(seg.tolist())):      # (np.unique imports numpy.ma: start-up)
        sel = seg == k
        tb = tr.t_us[rep.idx][sel] // 1000
        segments.append({"segment": int(k), "samples": int(sel.sum()),
                         "time_boot_ms_first": int(tb[0]), "time_boot_ms_last": int(tb[-1]),
                         "t_start_s": float(rep.t_s[sel][0]), "t_end_s": float(rep.t_s[sel][-1])})
    entry = {
        "path": res.path, "label": label, "sysid": int(tr.sysid), "vehicle": tr.describe(),
        "damage": {**res.damage.as_dict(), "telemetry": st.as_dict()},
        "segments": segments,
        "usable": {"samples": n_sel, "attitude_samples": int(tr.n),
                   "fraction": n_sel / tr.n if tr.n else None,
                   "span_s": float(rep.t_s[-1] - rep.t_s[0]) if n_sel > 1 else 0.0,
                   "waiting_for_fix": int(rep.skipped_no_fix), "stale": int(rep.stale),
                   "stale_fed": bool(rep.keep_stale), "position_source": pos},
        "inputs": {"mode": rep.input_mode, "text": describe_inputs(rep),
                   "thrust_expo": tr.thrust_expo, "thrust_expo_source": tr.thrust_expo_source,
                   "frame": tr.frame, "frame_source": tr.frame_source,
                   "ground_samples": int(rep.ground_samples)},
        "notes": list(rep.notes) + [r.note for r in rep.runs if r.note],
        "observers": [{"name": r.name, "config": r.config, "resets": r.resets, "errors": r.errors,
                       "diverged": r.diverged, "first_error": r.first_error or None,
                       "cpu_s": r.cpu_s} for r in rep.runs],
        "scores": {s.name: {"samples": s.n,
                            "channels": {S.STATE_NAMES[c]: channel_scores(s, j, c)
                                         for j, c in enumerate(CHANNELS)}}
                   for s in res.scores},
        "bqr": dict(res.verdict),
    }
    entry.update(phase_entry(res))
    entry["autopilot_resets"] = autopilot_resets(res)
    entry["modes"] = flight_modes(res)
    entry["position_source_switches"] = int(st.source_switches)
    return entry


def phase_entry(res) -> dict:
    """``phases`` (the runs of each flight phase: phase, t_start_s, t_end_s, duration_s,
    samples, cause), ``phase_seconds`` per phase, ``disarmed_s`` (disarmed and crashed time),
    ``scored_phases`` ('airborne' or 'all')."""
    from mavobs.replay.phases import seconds
    from mavobs.replay.session import phase_spans

    rep = res.replay
    if rep.phase is None:
        return {"phases": [], "phase_seconds": {}, "disarmed_s": 0.0, "scored_phases": "all"}
    secs = seconds(rep.phase, rep.durations_s)
    return {"phases": phase_spans(res), "phase_seconds": secs,
            "disarmed_s": secs["disarmed"] + secs["crashed"],
            "scored_phases": "all" if rep.all_phases else "airborne"}
