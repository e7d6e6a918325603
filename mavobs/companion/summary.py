"""What a flight says at its end (``mavobs run``, ``mavobs demo``), from the session object:
a table for people, with a unit column (as replay's table has), and one JSON document for
programs (``--json``), with the units in its key names (``tracking_rms_m``, ``vz_m_s``...).

The JSON document is one object; its top-level keys are stable, and new ones may be added
(a reader must ignore keys it does not know). NaN and infinities (nothing to score) are null.
"""

from __future__ import annotations

import json
import math
import re
import sys

import numpy as np

from mavobs.companion.report import fmt
from mavobs.model import state as S

#: key suffix of each unit (a key name cannot hold '/')
UNIT_KEYS = {"m": "m", "m/s": "m_s", "rad": "rad", "rad/s": "rad_s", "N": "n", "s": "s",
             "Hz": "hz", "": ""}

#: what each exit code means (README, "Exit codes")
OUTCOMES = {0: "done", 1: "check failed", 2: "user mistake", 3: "link", 4: "flight fault",
            5: "taken over", 129: "hung up", 130: "interrupted", 143: "terminated"}

#: the state blocks of a per-state RMS, each in one unit
BLOCKS = (("position", S.POS), ("velocity", S.VEL), ("angle", S.ATT), ("angular rate", S.RATE))


def outcome(code: int | None) -> str:
    if code is None:
        return "unknown"
    return OUTCOMES.get(int(code), f"exit {code}")


def clean(obj):
    """``obj`` as plain JSON values: numpy scalars and arrays unwrapped, NaN/inf -> None,
    tuples -> lists, dict keys -> str."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def dumps(doc) -> str:
    """The document as JSON text (strict: no NaN)."""
    return json.dumps(clean(doc), indent=2, allow_nan=False)


def emit(doc, stream=None) -> None:
    """Print the document on ``stream`` (stdout): the one thing ``--json`` puts there."""
    stream = stream or sys.stdout
    stream.write(dumps(doc) + "\n")
    stream.flush()


def key(name: str, unit: str) -> str:
    u = UNIT_KEYS.get(unit, unit.replace("/", "_"))
    return f"{name}_{u}" if u else name


def xyz(values) -> dict:
    """{x, y, z} of a (3,) array (the unit is in the key that holds it: tracking_rms_m)."""
    return {n: float(v) for n, v in zip("xyz", values)}


def per_state(values, idx=range(S.N_STATE)) -> dict:
    """{x_m: .., vx_m_s: .., phi_rad: .., dphi_rad_s: ..} of a (12,) array."""
    return {key(S.STATE_NAMES[i], S.STATE_UNITS[i]): float(values[i]) for i in idx}


def words(values, names) -> str:
    return "  ".join(f"{n} {fmt(v, 0, 4).strip()}" for n, v in zip(names, values))


def state_rows(label: str, values) -> list[tuple[str, str, str]]:
    """One row per state block (position m, velocity m/s, angle rad, angular rate rad/s)."""
    rows = []
    for i, (what, sl) in enumerate(BLOCKS):
        idx = range(S.N_STATE)[sl]
        rows.append((label if i == 0 else "", S.STATE_UNITS[idx[0]],
                     words([values[j] for j in idx], [S.STATE_NAMES[j] for j in idx])))
    return rows


def table(title: str, rows: list[tuple[str, str, str]]) -> str:
    """Rows (label, unit, text) under ``title``: the label column, then for the rows that have
    a unit the unit in a column of its own before the figures; a row without one (a name, a
    count, a list of faults) starts its text where the unit column does."""
    w = max((len(k) for k, _, _ in rows), default=0)
    wu = max((len(u) for _, u, _ in rows), default=0)
    lines = [title, "-" * len(title)]
    lines += [(f"  {k.ljust(w)}  {u.ljust(wu)}  {v}" if u else f"  {k.ljust(w)}  {v}").rstrip()
              for k, u, v in rows]
    return "\n".join(lines)


# -- the companion's own summary (what `mavobs run` prints) ----------------------------------

#: the events that are faults (the run summary's "faults" row)
_FAULT_WORDS = ("stale", "diverged", "refused", "gap", "rebooted", "link lost", "streams stopped")


def faults(session) -> list[str]:
    """The fault events, each text once with its count: ["telemetry stale ... (x3)", ...]."""
    evs = session.result.events
    picked = [e for e in evs if not e.startswith("MAVLink 2 signing on")
              and (any(w in e for w in _FAULT_WORDS) or e in session.flight_faults)]
    grouped: dict[str, list] = {}
    for e in picked:
        grouped.setdefault(re.sub(r"\d+(\.\d+)?", "#", e), [e, 0])[1] += 1
    return [text + (f" (x{n})" if n > 1 else "") for text, n in grouped.values()]


def _hover(session) -> dict | None:
    """The hover throttle (MOT_THST_HOVER / MPC_THR_HOVER and as learnt) and, apart, the vertical force that
    was being compensated (a disturbance is not a hover throttle: mavobs.companion.hover)."""
    loop = session.loop
    start = session.result.hover_start
    if start is None:
        return None
    h = loop.hover if loop is not None else None
    doc = {"mot_thst_hover": start, "refined": h is not None,
           "hover_throttle": h.hover if h is not None else start,
           "throttle_in_use": h.value if h is not None else start}
    if h is not None and hasattr(h, "force_n"):
        w = session.vehicle.hover_thrust_n
        doc["compensated_force_end_n"] = h.force_n(w)
        doc["compensated_force_peak_n"] = h.peak_force_ratio * w
    return doc


def run_rows(session) -> list[tuple[str, str, str]]:
    """The run summary's rows (label, unit, text)."""
    loop = session.loop
    if loop is None:
        return []
    st, bst = loop.stats, loop.builder.stats
    o = session.opts
    oc = f", config {session.observer_config}" if session.observer_config else ""
    rows = [("observer", "", f"{o.observer}{oc} (mask "
             f"{', '.join(S.STATE_NAMES[i] for i in np.flatnonzero(loop.mask))})"),
            ("vehicle", "", o.vehicle)]
    if o.control:
        gn = f", gains {session.gains}" if session.gains else ""
        rows.append(("controller", "", f"{o.controller}{gn}, mission {o.mission}"))
    rows.append(("telemetry", "", f"{bst.accepted.get('ATTITUDE', 0)} ATTITUDE, "
                 f"{bst.accepted.get('LOCAL_POSITION_NED', 0)} LOCAL_POSITION_NED; gaps {bst.gaps}, "
                 f"out of order {bst.out_of_order}, duplicates {bst.duplicates}, resets {bst.resets}"))
    link = session.link
    if link is not None:
        rows.append(("link", "", f"rx {link.stats.rx}, tx {link.stats.tx}, bad {link.stats.bad}"))
        if link.signed:
            sc = link.signing_counts()
            rej = ", ".join(f"{k[len('rejected_'):]} {v}" for k, v in sc.items()
                            if k.startswith("rejected_")) or "none"
            rows.append(("signing", "", f"signed ok {sc['signed_ok']}, unsigned accepted "
                         f"{sc['unsigned_accepted']}; refused: {rej}"
                         + (" (--require-signed)" if link.require_signed else "")))
    rows.append(("observer steps", "", f"{st.observer_steps} (resets {st.observer_resets}, "
                 f"faults {st.observer_faults})"))
    if loop.autopilot_resets:
        rows.append(("autopilot resets", "", "; ".join(
            f"t={r.t_us * 1e-6:.2f} s {np.linalg.norm(r.dpos_m):.2f} m {np.degrees(r.dyaw_rad):+.1f} deg"
            for r in loop.autopilot_resets)))
    if o.control:
        rows.append(("setpoints sent", "", str(st.setpoints)))
        rows.append(("tracking RMS", "m", words(st.tracking_rms(), "xyz")))
        hv = _hover(session)
        if hv is not None:
            name = getattr(session.dialect, "hover_param", "MOT_THST_HOVER")
            if hv["refined"]:
                text = f"{hv['mot_thst_hover']:.4f} ({name}) -> {hv['hover_throttle']:.4f} refined"
            else:
                text = f"{hv['mot_thst_hover']:.4f} ({name}, fixed: --no-hover-refine)"
            rows.append(("hover throttle", "", text))
            if "compensated_force_peak_n" in hv:
                rows.append(("vertical force", "N", f"compensated: peak "
                             f"{hv['compensated_force_peak_n']:+.2f}, at the end "
                             f"{hv['compensated_force_end_n']:+.2f} (a disturbance, not the hover "
                             "throttle)"))
    rows += state_rows("est - autopilot RMS", st.est_rms())
    fl = faults(session)
    rows.append(("faults", "", "; ".join(fl) if fl else "none"))
    return rows


def run_table(session) -> str:
    return table("mavobs run summary", run_rows(session))


def run_doc(session, exit_code: int | None, error: str | None = None) -> dict:
    """The run's JSON document."""
    o = session.opts
    loop = session.loop
    doc: dict = {"command": "run", "exit_code": exit_code, "outcome": outcome(exit_code)}
    if error:
        doc["error"] = error
    doc.update({"url": o.url, "mode": "control" if o.control else "monitor",
                "observer": o.observer, "observer_config": session.observer_config,
                "vehicle": o.vehicle})
    if o.control:
        doc.update({"controller": o.controller, "gains": session.gains, "mission": o.mission})
    if loop is not None:
        st, bst = loop.stats, loop.builder.stats
        doc["telemetry"] = {"attitude": bst.accepted.get("ATTITUDE", 0),
                            "local_position_ned": bst.accepted.get("LOCAL_POSITION_NED", 0),
                            "gaps": bst.gaps, "out_of_order": bst.out_of_order,
                            "duplicates": bst.duplicates, "resets": bst.resets}
        doc["observer_steps"] = {"steps": st.observer_steps, "resets": st.observer_resets,
                                 "faults": st.observer_faults}
        doc["autopilot_resets"] = [{"t_s": r.t_us * 1e-6, "dpos_m": [float(v) for v in r.dpos_m],
                                    "dyaw_rad": float(r.dyaw_rad), "cause": r.cause}
                                   for r in loop.autopilot_resets]
        if o.control:
            doc["setpoints_sent"] = st.setpoints
            doc["tracking_rms_m"] = xyz(st.tracking_rms())
            hv = _hover(session)
            if hv is not None:
                doc["hover"] = hv
        doc["est_autopilot_rms"] = per_state(st.est_rms())
    link = session.link
    if link is not None:
        doc["link"] = {"rx": link.stats.rx, "tx": link.stats.tx, "bad": link.stats.bad}
        if getattr(link, "signed", False):
            doc["link"]["signing"] = link.signing_counts()
    doc["phases"] = [{"name": n, "t_start_s": t} for n, t in session.result.phases]
    doc["faults"] = faults(session) if loop is not None else []
    doc["flight_faults"] = list(session.flight_faults)
    doc["taken_over"] = session.taken_over
    doc["events"] = list(session.result.events)
    return doc
