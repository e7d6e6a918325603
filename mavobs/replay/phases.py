"""Flight phases of a replayed track: airborne, landed (armed on the ground), disarmed, crashed.

A disarmed or crashed vehicle lies still (or inverted) while the observers keep running: every
one of them holds some bias there, and scored with the flight that time would dominate the
scores (issue 12, defect 3). Replay scores only ``airborne`` samples by default
(``--all-phases``: every sample).

Per sample, from what the collector held at that measurement (:mod:`mavobs.replay.collect`):

- ``crashed``: after a crash STATUSTEXT ("Crash: Disarming"), until the next arming;
- ``disarmed``: HEARTBEAT base_mode without MAV_MODE_FLAG_SAFETY_ARMED (samples before the
  first HEARTBEAT take its state; a log without the vehicle's HEARTBEAT counts as armed);
- ``landed`` / ``airborne`` while armed: EXTENDED_SYS_STATE.landed_state where the log has it
  (1 on ground; 2 in air, 3 taking off, 4 landing: airborne), else the vehicle's height and
  speed: airborne while more than :data:`AIRBORNE_HEIGHT_M` above where it armed, or moving
  faster than :data:`AIRBORNE_SPEED_XY_M_S` / :data:`AIRBORNE_SPEED_Z_M_S`; a landed run
  shorter than :data:`MIN_LANDED_S` between airborne samples is airborne (a low pass, a
  pause in a descent). Without any position, every armed sample counts as airborne.

:func:`spans` gives the runs of one phase with their duration and cause, :func:`lines` the
human summary ("scored 312.4 s airborne; excluded 190.2 s crashed (after 'Crash: Disarming'
at 402.1 s), ...").
"""

from __future__ import annotations

import numpy as np

from mavobs.model import state as S

PHASES = ("airborne", "landed", "disarmed", "crashed")
AIRBORNE, LANDED, DISARMED, CRASHED = range(4)
#: height above the arming point (m) and speeds (m/s) that only flight gives
AIRBORNE_HEIGHT_M = 0.5
AIRBORNE_SPEED_XY_M_S = 1.0
AIRBORNE_SPEED_Z_M_S = 0.5
#: a shorter landed run between airborne samples is airborne (s)
MIN_LANDED_S = 2.0
_IN_AIR_STATES = (2, 3, 4)      # MAV_LANDED_STATE_IN_AIR, _TAKEOFF, _LANDING
_ON_GROUND = 1


def _armed(track) -> np.ndarray:
    """(N,) bool armed, unknowns filled from the first known state (armed if never known)."""
    a = np.asarray(track.armed if track.armed is not None else np.full(track.n, -1), dtype=int)
    known = np.flatnonzero(a >= 0)
    if not known.size:
        return np.ones(track.n, dtype=bool)
    a = a.copy()
    a[: known[0]] = a[known[0]]
    return a == 1


def classify(track, t_s: np.ndarray) -> np.ndarray:
    """(N,) phase codes (PHASES index) of every sample of ``track``; ``t_s`` (N,) its time axis."""
    n = track.n
    armed = _armed(track)
    crashed = np.asarray(track.crashed if track.crashed is not None else np.zeros(n, bool), dtype=bool)
    landed_state = np.asarray(track.landed_state if track.landed_state is not None
                              else np.zeros(n, int), dtype=int)
    air = np.zeros(n, dtype=bool)
    if n:
        z = track.values[:, S.Z]
        vxy = np.hypot(track.values[:, S.VX], track.values[:, S.VY])
        vz = np.abs(track.values[:, S.VZ])
        no_pos = not np.isfinite(z).any()
        # the arming point: z at the first finite sample of each armed run (per segment)
        start = armed & np.concatenate([[True], ~armed[:-1] | (np.diff(track.segment) != 0)])
        z0 = np.full(n, np.nan)
        cur = np.nan
        for k in range(n):
            if start[k]:
                cur = np.nan
            if armed[k] and np.isnan(cur) and np.isfinite(z[k]):
                cur = z[k]
            z0[k] = cur
        with np.errstate(invalid="ignore"):
            moving = (z - z0 > AIRBORNE_HEIGHT_M) | (vxy > AIRBORNE_SPEED_XY_M_S) | (vz > AIRBORNE_SPEED_Z_M_S)
        air = armed & (moving | no_pos)
        air = _fill_short_landed(air, armed, t_s)
        told = np.isin(landed_state, (_ON_GROUND, *_IN_AIR_STATES))
        air = np.where(told, armed & np.isin(landed_state, _IN_AIR_STATES), air)
    phase = np.full(n, LANDED, dtype=int)
    phase[air] = AIRBORNE
    phase[~armed] = DISARMED
    phase[crashed] = CRASHED
    return phase


def _fill_short_landed(air: np.ndarray, armed: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Landed runs shorter than MIN_LANDED_S with airborne samples on both sides (and armed
    throughout) become airborne."""
    out = air.copy()
    n = air.size
    k = 0
    while k < n:
        if air[k] or not armed[k]:
            k += 1
            continue
        j = k
        while j < n and not air[j] and armed[j]:
            j += 1
        if 0 < k and j < n and air[k - 1] and air[j] and t_s[j] - t_s[k - 1] < MIN_LANDED_S:
            out[k:j] = True
        k = j
    return out


def durations(t_s: np.ndarray, restart: np.ndarray) -> np.ndarray:
    """(n,) seconds each sample stands for: the time to the next one, 0 before a restart (a gap
    or a reboot: that time was not flown in the log) and for the last."""
    d = np.zeros(t_s.size)
    if t_s.size > 1:
        d[:-1] = np.diff(t_s)
        d[:-1][restart[1:]] = 0.0
    return d


def spans(phase: np.ndarray, t_s: np.ndarray, dur: np.ndarray, events: list) -> list[dict]:
    """The runs of one phase over the selected samples (``phase``, ``t_s``, ``dur`` (n,)):
    {phase, t_start_s, t_end_s, duration_s, samples, cause}. ``events`` (t_s, text) of the
    track on the same time axis: a crashed run's cause is the crash text before it, a disarmed
    run's 'HEARTBEAT disarmed'."""
    out: list[dict] = []
    n = phase.size
    k = 0
    while k < n:
        j = k
        while j + 1 < n and phase[j + 1] == phase[k]:
            j += 1
        p = PHASES[phase[k]]
        cause = None
        if p == "crashed":
            before = [e for e in events if e[1] not in ("armed", "disarmed") and e[0] <= t_s[k]]
            if before:
                cause = f"'{before[-1][1]}' at {before[-1][0]:.1f} s"
        elif p == "disarmed":
            cause = "HEARTBEAT disarmed"
        elif p == "landed":
            cause = "armed on the ground"
        out.append({"phase": p, "t_start_s": float(t_s[k]), "t_end_s": float(t_s[j]),
                    "duration_s": float(dur[k:j + 1].sum()), "samples": int(j - k + 1),
                    "cause": cause})
        k = j + 1
    return out


def seconds(phase: np.ndarray, dur: np.ndarray) -> dict[str, float]:
    """{phase name: seconds} over the selected samples."""
    return {p: float(dur[phase == i].sum()) for i, p in enumerate(PHASES)}


def lines(sp: list[dict], all_phases: bool) -> list[str]:
    """The human summary of the phases: what was scored and what excluded, and why."""
    secs = {p: 0.0 for p in PHASES}
    for s in sp:
        secs[s["phase"]] += s["duration_s"]
    if all_phases:
        parts = ", ".join(f"{secs[p]:.1f} s {p}" for p in PHASES if secs[p] > 0)
        return [f"phases: scored every phase (--all-phases): {parts or 'nothing'}"]
    crash = [s["cause"] for s in sp if s["phase"] == "crashed" and s["cause"]]
    excl = []
    if secs["crashed"] > 0:
        excl.append(f"{secs['crashed']:.1f} s crashed" +
                    (f" (disarmed after {crash[0]})" if crash else ""))
    if secs["disarmed"] > 0:
        excl.append(f"{secs['disarmed']:.1f} s disarmed")
    if secs["landed"] > 0:
        excl.append(f"{secs['landed']:.1f} s landed (armed on the ground)")
    text = f"phases: scored {secs['airborne']:.1f} s airborne"
    text += ("; excluded " + ", ".join(excl) + " (--all-phases scores them)") if excl else "; nothing excluded"
    return [text]
