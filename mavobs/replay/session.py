"""One file end to end: read (damage counted) -> per-vehicle tracks -> observers -> scores.

A file is read by what it holds, not by its name: a PX4 ULog (its magic bytes) through
:mod:`mavobs.replay.ulog` (pyulog), anything else as a tlog (pymavlink); both give MAVLink
messages to the same :class:`~mavobs.replay.collect.Collector`. A ``.ulg`` that is a tlog is
replayed as one and says so; a ``.ulg`` that is neither is one clear error.

The text summary (:func:`summary_lines`) says what was used and how much of the log was
usable, with every kind of damage found.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from mavobs.model.params import VehicleParams
from mavobs.replay import phases
from mavobs.replay.collect import MIN_ATTITUDE, POS_NAMES, Collector, Track, select_track
from mavobs.replay.damage import Damage, counted, median
from mavobs.replay.reader import NotATlogError, ReplayError, check_path, read_tlog
from mavobs.replay.ulog_file import is_ulog
from mavobs.replay.run import Replay, describe_inputs, replay_track, time_axis
from mavobs.replay.score import Score, score, table_lines

#: show a progress bar for files larger than this (and only on a terminal: tqdm decides)
PROGRESS_BYTES = 2_000_000


@dataclass
class FileResult:
    path: str
    damage: Damage
    track: Track
    replay: Replay
    scores: list[Score]
    verdict: dict[str, str]
    messages: int              # decoded + corrupt records read


def _progress_bar(path: str, size: int, enabled: bool | None, total: int | None = None,
                  unit: str = "B", desc: str | None = None):
    """A tqdm bar (stderr) for a log of ``size`` bytes: None when disabled or the log is short;
    enabled=None leaves tqdm to hide it when stderr is not a terminal."""
    if enabled is False or (enabled is None and size < PROGRESS_BYTES):
        return None
    from tqdm import tqdm
    return tqdm(total=size if total is None else total, unit=unit, unit_scale=unit == "B",
                desc=desc or os.path.basename(path), leave=False,
                disable=None if enabled is None else False)


#: ``sysid`` value that replays every vehicle of a log (``--sysid all``)
ALL = "all"


def replay_file(path: str, observers: list[str], vehicle: VehicleParams, *, sysid: int | None = None,
                **kw) -> FileResult:
    """Replay one vehicle of one tlog (``sysid``, or the only vehicle); see :func:`replay_log`."""
    return replay_log(path, observers, vehicle, sysid=sysid, **kw)[0]


def vehicles(tracks: dict[int, Track], path: str) -> list[Track]:
    """Every vehicle of a log (``--sysid all``): the systems with at least MIN_ATTITUDE ATTITUDE,
    by system id; one clear ReplayError when there is none."""
    out = [t for _, t in sorted(tracks.items()) if t.n >= MIN_ATTITUDE]
    if not out:
        raise ReplayError(f"{path}: no vehicle sends ATTITUDE (need {MIN_ATTITUDE}): nothing to replay")
    return out


def replay_log(path: str, observers: list[str], vehicle: VehicleParams, *,
               sysid: int | str | None = None, position_source: str = "auto",
               input_mode: str = "auto", gap_s: float = 1.0, mask=None,
               t_from: float | None = None, t_to: float | None = None, keep_stale: bool = False,
               thrust_expo: float | None = None, progress: bool | None = None,
               paper_configs: bool = False, all_phases: bool = False,
               kernels: str = "auto") -> list[FileResult]:
    """Replay one tlog: one FileResult per vehicle replayed (``sysid`` N: that one; None: the
    only one; ``'all'``: each, by system id). The log is read once. ``progress`` None: a bar on
    long logs when on a terminal. ``all_phases``: score every flight phase, not only airborne.
    ``kernels``: how the observers' kernels run (:func:`mavobs.replay.run.choose_kernels`)."""
    path = str(path)
    check_path(path)
    size = os.path.getsize(path)
    col = Collector(vehicle, position_source=position_source, gap_s=gap_s, thrust_expo=thrust_expo)
    ulog_read = None
    if is_ulog(path):
        from mavobs.replay import ulog      # pyulog's reader: imported for a ULog only
        dmg = ulog.UlogDamage(path, gap_s=gap_s)
        ulog_read = ulog.read_ulog(path, dmg)
        bar = _progress_bar(path, size, progress, total=ulog_read.n_messages, unit="msg")
        feed = col.feed
        try:
            for n, msg in enumerate(ulog_read.messages()):
                feed(msg)
                if bar is not None and n % 4096 == 4095:
                    bar.update(4096)
        finally:
            if bar is not None:
                bar.close()
    else:
        dmg = Damage(path, gap_s=gap_s)
        _read_tlog_into(col, path, dmg, size, progress)
    tracks = col.tracks()
    if ulog_read is not None:
        for tr in tracks.values():
            tr.autopilot_resets = ulog_read.describe_resets(tr.autopilot_resets)
    chosen = vehicles(tracks, path) if sysid == ALL else [select_track(tracks, path, sysid)]
    out = []
    for track in chosen:
        check_window(track, path, t_from, t_to)
        check_gap(track, path, gap_s)
        obar = _progress_bar(path, size, progress, total=track.n * len(observers), unit="step",
                             desc=f"{os.path.basename(path)}: {','.join(observers)}")
        try:
            rep = replay_track(track, observers, vehicle, input_mode=input_mode, mask=mask,
                               t_from=t_from, t_to=t_to, keep_stale=keep_stale, gap_s=gap_s,
                               progress=obar.update if obar is not None else None,
                               paper_configs=paper_configs, all_phases=all_phases,
                               kernels=kernels)
        finally:
            if obar is not None:
                obar.close()
        scores, verdict = score(rep)
        out.append(FileResult(path, dmg, track, rep, scores, verdict, dmg.records))
    return out


def _read_tlog_into(col: Collector, path: str, dmg: Damage, size: int, progress) -> None:
    """Every message of the tlog at ``path`` into ``col``; a ``.ulg`` name that holds a tlog is
    said in the damage, and one that holds neither is one clear error."""
    bar = _progress_bar(path, size, progress)
    done = [0]

    def tick(pos: int) -> None:
        bar.update(pos - done[0])
        done[0] = pos

    named_ulog = path.lower().endswith(".ulg")
    feed = col.feed
    try:
        for msg in read_tlog(path, dmg, progress=tick if bar is not None else None):
            feed(msg)
    except NotATlogError:
        if not named_ulog:
            raise
        from mavobs.replay import ulog
        raise ulog.NotAULogError(
            f"{path}: not a ULog: it does not start with the ULog header ('ULog' 01 12 35)"
            f"{ulog.sniff(path)}, and it is not a MAVLink tlog either") from None
    finally:
        if bar is not None:
            bar.close()
    if named_ulog:
        dmg.notes.append("named .ulg but it is a MAVLink tlog, not a PX4 ULog: read as a tlog")


def _fmt_s(v: float | None) -> str:
    return f"{v:g}"


#: a --from/--to window must hold this many ATTITUDE samples (one observer step is between two;
#: --to 0 selected the first sample alone and "scored on 0 samples", exit 0)
MIN_WINDOW_SAMPLES = 2


def check_window(track: Track, path: str, t_from: float | None, t_to: float | None) -> None:
    """One clear ReplayError, naming the log's autopilot-time range, for a ``--from/--to``
    that is not a finite number, ends before it starts, or selects no sample of the log."""
    t = time_axis(track)
    span = float(t[-1]) if t.size else 0.0
    tb = track.t_us // 1000
    have = (f"{path} covers autopilot time 0 .. {span:.1f} s from its first sample "
            f"(time_boot_ms {int(tb[0])} .. {int(tb[-1])}"
            + (f", {track.stats.resets + 1} segments" if track.stats.resets else "") + ")"
            if t.size else f"{path} has no sample")
    for opt, v in (("--from", t_from), ("--to", t_to)):
        if v is not None and not math.isfinite(v):
            raise ReplayError(f"{opt} {_fmt_s(v)}: give a finite number of seconds; {have}")
    if t_from is not None and t_to is not None and t_to <= t_from:
        raise ReplayError(f"--to {_fmt_s(t_to)} must be after --from {_fmt_s(t_from)}; {have}")
    sel = np.ones(t.size, dtype=bool)
    if t_from is not None:
        sel &= t >= t_from
    if t_to is not None:
        sel &= t <= t_to
    if (t_from is not None or t_to is not None) and sel.sum() < MIN_WINDOW_SAMPLES:
        opts = " ".join(f"{o} {_fmt_s(v)}" for o, v in (("--from", t_from), ("--to", t_to))
                        if v is not None)
        n = int(sel.sum())
        got = ("no sample in that window" if n == 0 else
               f"only {n} sample in that window (an observer step needs {MIN_WINDOW_SAMPLES})")
        raise ReplayError(f"{opts}: {got}; {have}")


def check_gap(track: Track, path: str, gap_s: float) -> None:
    """One clear ReplayError for a ``--gap`` shorter than the log's own sample period (median
    ATTITUDE step): every step would count as a gap and restart the observers, so nothing
    would be scored (it replayed 0 samples and exited 0)."""
    dt = np.diff(time_axis(track))
    dt = dt[dt > 0]
    if not dt.size:
        return
    step = median(dt)
    if gap_s < step:
        raise ReplayError(f"--gap {gap_s:g}: shorter than the sample period of {path} (median "
                          f"{step:.3g} s between ATTITUDE samples): every step would restart the "
                          f"observers and nothing would be scored; give --gap above {step:.3g} s "
                          f"(default 1)")


def summary_lines(res: FileResult) -> list[str]:
    """What was replayed, the damage, how much was usable, the inputs, and the table."""
    tr, rep, st = res.track, res.replay, res.track.stats
    out = [f"== {res.path}", f"vehicle {tr.describe()}"]
    out += ["damage: " + line for line in res.damage.lines()]
    drops = {k: v for k, v in st.dropped.items()}
    if st.resets:
        out.append(f"damage: time_boot_ms reset {counted(st.resets, 'time')} (reboot): "
                   f"{st.resets + 1} segments")
    if st.gaps:
        out.append(f"damage: autopilot time gaps > {res.damage.gap_s:g} s: {st.gaps} "
                   f"(longest {st.max_gap_s:.2f} s; observers restart after each)")
    if st.out_of_order or st.duplicates:
        out.append(f"damage: ATTITUDE out of order {st.out_of_order}, duplicates {st.duplicates}")
    if st.datum_jumps:
        out.append(f"damage: GLOBAL_POSITION_INT altitude datum changed {st.datum_jumps} times "
                   f"(origin re-anchored)")
    if st.global_vz_flipped:
        out.append("damage: GLOBAL_POSITION_INT.vz is positive up in this log (the spec says "
                   "positive down; older ArduCopter): sign corrected")
    if st.source_switches:
        out.append(f"damage: position source switched {counted(st.source_switches, 'time')} "
                   f"(local <-> global"
                   + (f"; {st.aligned_fallbacks} global fixes shifted into the local frame)"
                      if st.aligned_fallbacks else ")"))
    if drops:
        out.append("damage: dropped by the measurement path: " +
                   ", ".join(f"{k} {v}" for k, v in sorted(drops.items())))
    n_sel = rep.idx.size
    pos = {POS_NAMES[c]: int((tr.pos_src[rep.idx] == c).sum()) for c in range(3)}
    pos_txt = ", ".join(f"{k} {v}" for k, v in pos.items() if v)
    span = float(rep.t_s[-1] - rep.t_s[0]) if n_sel > 1 else 0.0
    out.append(f"usable: {n_sel} of {tr.n} ATTITUDE samples ({100 * n_sel / max(tr.n, 1):.1f} %), "
               f"{span:.1f} s of autopilot time; {res.damage.records_text()}; "
               f"waiting for a position fix: {counted(rep.skipped_no_fix, 'sample')}; position from "
               f"{pos_txt or 'none'}")
    out += reset_lines(res)
    if rep.phase is not None:
        out += phases.lines(phase_spans(res), rep.all_phases)
    out += mode_lines(res)
    if rep.stale:
        out.append(f"stale: {counted(rep.stale, 'sample')} without a fresh position (its message slower than "
                   f"ATTITUDE or lost) " + ("fed with the held position (--keep-stale)" if rep.keep_stale
                                            else "skipped: observers step over them"))
    out.append(describe_inputs(rep))
    out += ["note: " + n for n in rep.notes]
    out += ["note: " + r.note for r in rep.runs if r.note]
    for r in rep.runs:
        extra = ""
        if r.errors or r.diverged:
            extra = f", {r.errors} input errors, {r.diverged} diverged steps"
            if r.first_error:
                extra += f" (first: {r.first_error})"
        out.append(f"observer {r.name} (config {r.config}): {counted(r.resets, 'reset')}{extra}, "
                   f"{r.cpu_s:.2f} s CPU (after a {r.warmup_s:.2f} s warm-up, not counted: "
                   f"compile, first call)")
    out += table_lines(res.scores, res.verdict)
    return out


def t_of(track: Track, t_us: int) -> float:
    """Replay time (s from the track's first sample, continued across reboots) of the sample
    at autopilot time ``t_us`` (the first at or after it in the last segment holding it)."""
    t = time_axis(track)
    hit = np.flatnonzero(track.t_us == t_us)
    if hit.size:
        return float(t[hit[-1]])
    k = int(np.searchsorted(track.t_us, t_us)) if track.n else 0
    return float(t[min(k, track.n - 1)]) if track.n else 0.0


def autopilot_resets(res: FileResult) -> list[dict]:
    """The resets of the autopilot's estimate found in the track: {t_s, time_boot_ms, dpos_m
    [x, y, z] NWU, dyaw_rad, cause}, t_s on the replay's time axis."""
    tr = res.track
    return [{"t_s": t_of(tr, r.t_us), "time_boot_ms": int(r.t_us // 1000),
             "dpos_m": [float(v) for v in r.dpos_m], "dyaw_rad": float(r.dyaw_rad),
             "cause": r.cause} for r in tr.autopilot_resets]


def reset_lines(res: FileResult) -> list[str]:
    """One line per reset of the autopilot's own estimate (time, size, cause)."""
    rs = autopilot_resets(res)
    if not rs:
        return ["autopilot estimate resets: none found"]
    out = [f"autopilot estimate resets: {len(rs)} (observers restart at each)"]
    for r in rs:
        dx, dy, dz = r["dpos_m"]
        out.append(f"  reset at {r['t_s']:.1f} s (time_boot_ms {r['time_boot_ms']}): position "
                   f"step {math.hypot(dx, dy):.2f} m horizontal, {dz:+.2f} m vertical, yaw "
                   f"{math.degrees(r['dyaw_rad']):+.1f} deg; {r['cause']}")
    return out


def flight_modes(res: FileResult) -> list[dict]:
    """The vehicle's flight modes, from each change on: {t_s, time_boot_ms, mode}, t_s on the
    replay's time axis (a mode set before the first sample is at 0)."""
    tr = res.track
    return [{"t_s": t_of(tr, t_us), "time_boot_ms": int(t_us // 1000), "mode": name}
            for t_us, name in tr.modes]


def mode_lines(res: FileResult) -> list[str]:
    """One line: the flight modes in order with the time each began."""
    ms = flight_modes(res)
    if not ms:
        return ["modes: none in the log (no HEARTBEAT / vehicle_status from the vehicle)"]
    return ["modes: " + ", ".join(f"{m['mode']} at {m['t_s']:.1f} s" for m in ms)]


def phase_spans(res: FileResult) -> list[dict]:
    """The runs of each flight phase over the replayed samples (mavobs.replay.phases.spans)."""
    rep, tr = res.replay, res.track
    events = [(t_of(tr, t_us), text) for t_us, text in tr.phase_events]
    return phases.spans(rep.phase, rep.t_s, rep.durations_s, events)
