"""``mavobs replay FILE.tlog|FILE.ulg [FILE ...] --observer NAME[,NAME...]``: run observers over
recorded tlogs or PX4 ULogs and compare them with the autopilot's own estimate (issues 5, 13).

Prints, per file, the damage found and how much of the log was usable, the inputs used, and a
table of RMS, MSE, FPM, SPM per observer with the BQR verdict; optionally a CSV (--out) and a
plot (--plot; the extension picks the format; with several files one plot per file, named
PLOT-<file stem>.<ext>, with parent folders where two logs share a name, as --help and the
output line say; the CSV's 'file' column uses the same labels: :func:`file_labels`).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from mavobs.config import ConfigError
from mavobs.errors import UserError
from mavobs.model.params import DEFAULT_VEHICLE, load_vehicle
from mavobs.replay.run import INPUT_MODES, KERNEL_MODES


def add_parser(sub) -> None:
    from mavobs.commands.run import NamesHelp

    p = sub.add_parser(
        "replay", help="run observers over recorded tlogs or PX4 ULogs, against the autopilot's "
        "estimate",
        formatter_class=NamesHelp,
        description="Replay MAVLink telemetry logs (tlogs: MAVLink 1, 2 or mixed) or PX4 ULogs "
        "(.ulg, read with pyulog: vehicle_attitude, vehicle_angular_velocity, "
        "vehicle_local_position with its reset counters, vehicle_status, vehicle_land_detected, "
        "actuator_outputs, as PX4 streams them over MAVLink; older PX4 topics where a log has "
        "those) through one or more observers. A file is read by its content, not its name. "
        "Observer time is the autopilot's time_boot_ms (ULog: timestamp); the reference is the "
        "autopilot's own estimate (LOCAL_POSITION_NED / GLOBAL_POSITION_INT velocities, "
        "ATTITUDE rates). Damage is counted and reported, never fatal.")
    p.add_argument("files", nargs="+", metavar="FILE.tlog|FILE.ulg")
    p.add_argument("--observer", default="hgo", metavar="NAME[,NAME...]",
                   help="observers side by side, of {observers} (e.g. hgo,smo,ekbf; default hgo, "
                   "as run and demo)")
    p.add_argument("--vehicle", default=DEFAULT_VEHICLE, metavar="NAME|FILE",
                   help=f"vehicle model (configs/vehicles name or TOML; default {DEFAULT_VEHICLE})")
    p.add_argument("--sysid", type=_sysid, default=None, metavar="N|all",
                   help="the vehicle's MAVLink system id (needed when a log holds several; it "
                   "applies to every log given), or 'all': every vehicle of each log, one block "
                   "of output (and one --json entry, one plot) per vehicle")
    p.add_argument("--out", default=None, metavar="FILE.csv",
                   help="write the CSV here (one CSV for all the logs, a 'file' column names each: its "
                   "name, with as many parent folders as tell logs of the same name apart)")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="write the plot here; the extension picks the format (png, pdf, svg, jpg, "
                   "... as matplotlib supports). With several logs, one plot per log named "
                   "FILE-<log name without .tlog/.ulg>.png (e.g. --plot r.png a.tlog b.tlog writes "
                   "r-a.png and r-b.png; logs of the same name add their folders: "
                   "f1/mav.tlog f2/mav.tlog write r-f1-mav.png and r-f2-mav.png)")
    p.add_argument("--from", dest="t_from", type=float, default=None, metavar="S",
                   help="start at S seconds of autopilot time from the first sample")
    p.add_argument("--to", dest="t_to", type=float, default=None, metavar="S",
                   help="stop at S seconds of autopilot time from the first sample")
    p.add_argument("--inputs", choices=INPUT_MODES, default="auto",
                   help="observer inputs: SERVO_OUTPUT_RAW, ATTITUDE_TARGET, none (hover input), "
                   "or auto (default)")
    p.add_argument("--thrust-expo", type=float, default=None, metavar="E",
                   help="the motor thrust curve for SERVO_OUTPUT_RAW, ArduCopter's MOT_THST_EXPO or "
                   "PX4's THR_MDL_FAC (0..1; default: from the log's parameters, else ArduCopter's "
                   "0.65, or PX4's 0 in a PX4 log)")
    p.add_argument("--paper-configs", action="store_true",
                   help="run the observers with the papers' configs (configs/observers/NAME.toml); "
                   "default: the *_flight configs a live flight uses where one exists (ekbf, ekf, "
                   "ukf, iecon2006: the paper gains leave a large bias under the forces a real "
                   "flight has)")
    p.add_argument("--position", choices=("auto", "local", "global"), default="auto",
                   help="position source (default auto: local, or global when local is sparse/absent)")
    p.add_argument("--mask", choices=("pose", "full"), default="pose",
                   help="measured channels (default pose: positions and angles; velocities and "
                   "rates are estimated and scored)")
    p.add_argument("--gap", type=float, default=1.0, metavar="S",
                   help="time gaps longer than this are reported and restart the observers (default 1 s)")
    p.add_argument("--keep-stale", action="store_true",
                   help="also step the observers on samples whose position is not fresh (held); "
                   "default: skip them")
    p.add_argument("--all-phases", action="store_true",
                   help="score every flight phase; default: airborne, armed time only (disarmed, "
                   "crashed and armed-on-the-ground time is reported and excluded)")
    p.add_argument("--kernels", choices=KERNEL_MODES, default="auto",
                   help="how the observers' kernels run: compiled (numba), interpreted (the same "
                   "Python functions, no numba start-up), or auto (default: interpreted when that "
                   "is estimated to cost less than numba's start-up, e.g. a short log with hgo); "
                   "the results are the same")
    p.add_argument("--progress", action="store_true", default=None,
                   help="always show the progress bar (default: on long logs, on a terminal)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout at the end: a 'logs' list, one entry "
                   "per log and vehicle (its vehicle, damage, time_boot_ms segments, usable "
                   "samples, flight phases and disarmed_s, flight modes, autopilot_resets, "
                   "position_source_switches, inputs, scores per observer and channel with units "
                   "in the key names, BQR), the outcome and exit code; everything else goes to "
                   "stderr")
    p.set_defaults(func=run)


def _sysid(text: str):
    """--sysid: 'all' or a system id (its range is checked with the other values)."""
    import argparse
    if text.strip().lower() == "all":
        return "all"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': give a system id 1..255 or 'all'") from None


def vehicle_plot_path(plot: Path, sysid: int) -> Path:
    """The plot of one vehicle of a log with several (--sysid all): PLOT-sysidN.ext."""
    return plot.with_name(f"{plot.stem}-sysid{sysid}{plot.suffix}")


def _observers(text: str) -> list[str]:
    from mavobs.observers import OBSERVERS
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UserError("--observer: give at least one observer name")
    for n in names:
        if n not in OBSERVERS:
            raise UserError(f"unknown observer '{n}': choose one of {', '.join(OBSERVERS)}")
    if len(set(names)) != len(names):
        raise UserError("--observer: a name is given twice")
    return names


def file_labels(paths: list[str]) -> list[str]:
    """A unique label per log: its name, or the shortest path suffix (parent folders) that
    tells it apart from the others (MAVProxy writes flight1/mav.tlog, flight2/mav.tlog...).
    The same file given twice gets '#2', '#3'..."""
    parts = [Path(os.path.abspath(p)).parts for p in paths]
    labels = []
    for i, pi in enumerate(parts):
        k = 1
        while k < len(pi) and any(pj != pi and pj[-k:] == pi[-k:] for pj in parts):
            k += 1
        labels.append("/".join(pi[-k:]).lstrip("/") or str(paths[i]))
    seen: dict[str, int] = {}
    for i, lab in enumerate(labels):
        seen[lab] = seen.get(lab, 0) + 1
        if seen[lab] > 1:
            labels[i] = f"{lab}#{seen[lab]}"
    return labels


def plot_paths(plot: str, labels: list[str]) -> list[Path]:
    """Where each log's plot goes: ``plot`` itself for one log (.png added when it has no
    extension, as matplotlib does), else PLOT-<label> with the label's folders joined by '-'
    and .tlog or .ulg dropped (r-flight1-mav.png, r-flight2-mav.png); never the same path twice."""
    p = Path(plot)
    ext = p.suffix or ".png"
    if len(labels) == 1:
        return [p if p.suffix else p.with_name(p.name + ext)]
    out: list[Path] = []
    for lab in labels:
        stem = lab[:-5] if lab.lower().endswith(".tlog") else lab[:-4] if lab.lower().endswith(".ulg") else lab
        stem = stem.replace("/", "-").replace("#", "-")
        q = p.with_name(f"{p.stem}-{stem}{ext}")
        n = 2
        while q in out:
            q = p.with_name(f"{p.stem}-{stem}-{n}{ext}")
            n += 1
        out.append(q)
    return out


def _check_plot_format(plot: str) -> None:
    """One clear error, before the long work, for an extension matplotlib cannot write (it
    raised a ValueError traceback after the whole run): a tiny figure is saved in that format."""
    ext = Path(plot).suffix.lower().lstrip(".") or "png"
    if ext == "png":
        # the Agg backend always writes PNG: no need to import matplotlib and draw a figure to
        # know (that took 1 s idle and 8 s at load 15, before the demo could start anything)
        return
    import io

    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.backend_bases import FigureCanvasBase
    from matplotlib.figure import Figure

    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    if ext not in formats:
        raise UserError(f"--plot {plot}: format '{ext}' is not supported; choose an extension "
                        f"of {', '.join(formats)}")
    fig = Figure(figsize=(0.5, 0.5))
    fig.add_subplot().plot([0, 1])
    try:
        fig.savefig(io.BytesIO(), format=ext)
    except Exception as exc:        # e.g. pgf without LaTeX, avif without its Pillow plugin
        raise UserError(f"--plot {plot}: matplotlib cannot write '{ext}' here "
                        f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                        f"use .png") from None


def check_distinct(inputs: list[str], outputs: list[tuple[str, str]]) -> None:
    """Input paths and (option, path) outputs: one clear error when an output names an input
    (it would destroy the log) or another output (the two would interleave in one file). An
    input given twice is fine (replayed twice)."""
    ins = {os.path.realpath(p): p for p in inputs}
    outs: dict[str, str] = {}
    for opt, path in outputs:
        key = os.path.realpath(path)
        if key in ins:
            raise UserError(f"{opt} {path}: that is the input {ins[key]}; it would be "
                            "overwritten. Choose another name")
        if key in outs:
            raise UserError(f"{opt} {path}: the same file as {outs[key]}; the two would be "
                            "mixed in one file. Choose another name")
        outs[key] = f"{opt} {path}"


def _check_writable(opt: str, out: str) -> None:
    """One clear error before the long work for an output that cannot be written: a missing
    directory, a directory, or a place the user cannot create the file in (opened for append
    and, if it did not exist, removed again)."""
    path = Path(out)
    parent = path.resolve().parent
    if not parent.is_dir():
        raise UserError(f"{opt} {out}: directory {parent} does not exist")
    if path.is_dir():
        raise UserError(f"{opt} {out}: is a directory")
    existed = path.exists()
    try:
        with open(path, "a"):
            pass
    except OSError as exc:
        raise UserError(f"{opt} {out}: cannot write ({exc.strerror or exc})") from None
    if not existed:
        try:
            path.unlink()
        except OSError:
            pass


def run(args) -> int:
    as_json = bool(getattr(args, "json", False))
    doc = {"command": "replay", "exit_code": None, "outcome": None, "observers": None,
           "vehicle": None, "paper_configs": None, "logs": []}
    try:
        code = _run(args, sys.stderr if as_json else sys.stdout, doc)
    except UserError as exc:
        if as_json:
            from mavobs.companion import summary
            doc.update({"exit_code": exc.exit_code, "outcome": summary.outcome(exc.exit_code),
                        "error": str(exc)})
            summary.emit(doc)
        raise
    if as_json:
        from mavobs.companion import summary
        doc.update({"exit_code": code, "outcome": summary.outcome(code)})
        summary.emit(doc)
    return code


def _run(args, human, doc: dict) -> int:
    from mavobs.model import state as S
    from mavobs.replay import output
    from mavobs.replay.session import replay_log, summary_lines

    observers = _observers(args.observer)
    doc.update({"observers": observers, "vehicle": args.vehicle,
                "paper_configs": bool(args.paper_configs)})
    try:
        vehicle = load_vehicle(args.vehicle)
    except ConfigError as exc:
        raise UserError(f"--vehicle: {exc}") from None
    if args.thrust_expo is not None and not 0.0 <= args.thrust_expo <= 1.0:
        raise UserError(f"--thrust-expo {args.thrust_expo}: choose 0..1")
    if not (math.isfinite(args.gap) and args.gap > 0):      # NaN disabled gap detection
        raise UserError(f"--gap must be a finite number of seconds > 0, got {args.gap}")
    # non-finite ones are refused per log with its time range (replay.session.check_window);
    # here what is wrong whatever the log, before any file is read (a negative --from was
    # accepted silently)
    for opt, v in (("--from", args.t_from), ("--to", args.t_to)):
        if v is not None and math.isfinite(v) and v < 0:
            raise UserError(f"{opt} {v:g}: give seconds >= 0 from the log's first sample")
    if args.t_from is not None and args.t_to is not None and math.isfinite(args.t_from) and \
            math.isfinite(args.t_to) and args.t_to <= args.t_from:
        raise UserError(f"--to {args.t_to:g} must be after --from {args.t_from:g}")
    if isinstance(args.sysid, int) and not 1 <= args.sysid <= 255:
        raise UserError(f"--sysid {args.sysid}: choose 1..255")
    from mavobs.replay.reader import check_path
    for path in args.files:           # every input and output checked before the long work
        check_path(path)
    several = len(args.files) > 1
    labels = file_labels(args.files)
    outs = [("--out", args.out)] if args.out is not None else []
    plots: list[Path] = []
    if args.plot is not None:
        _check_plot_format(args.plot)
        if Path(args.plot).is_dir():          # not a name to add .png to
            raise UserError(f"--plot {args.plot}: is a directory")
        plots = plot_paths(args.plot, labels)
        outs += [("--plot", str(pp)) for pp in plots]
    check_distinct(args.files, outs)
    for opt, out in outs:
        _check_writable(opt, out)
    results, kept_labels, skipped = [], [], []
    for n, path in enumerate(args.files):
        try:
            per_vehicle = replay_log(path, observers, vehicle, sysid=args.sysid,
                                     position_source=args.position, input_mode=args.inputs,
                                     gap_s=args.gap, mask=S.MASKS[args.mask], t_from=args.t_from,
                                     t_to=args.t_to, keep_stale=args.keep_stale,
                                     thrust_expo=args.thrust_expo,
                                     paper_configs=args.paper_configs, progress=args.progress,
                                     all_phases=args.all_phases,
                                     kernels=getattr(args, "kernels", "auto"))
            windowed = args.t_from is not None or args.t_to is not None
            for res in per_vehicle:
                if windowed and res.scores and res.scores[0].n == 0:
                    # the window holds samples but none is scorable (no position fix, all
                    # stale, nothing airborne...): a table "scored on 0 samples" with exit 0
                    # was the answer
                    why = ("" if args.all_phases or not res.replay.idx.size else
                           "; or none is airborne: --all-phases scores every phase")
                    raise UserError(f"{path}: the --from/--to window holds "
                                    f"{res.replay.idx.size} usable samples and none can be "
                                    f"scored (no reference there{why}): widen it")
        except UserError as exc:
            if not several:
                raise
            # one bad log of several: said, skipped, and the exit code says so at the end;
            # the other logs' tables, plots and CSV are still written
            print(f"mavobs: {exc} (skipped)", file=sys.stderr, flush=True)
            skipped.append(path)
            doc["logs"].append({"path": path, "label": labels[n], "skipped": True,
                                "error": str(exc)})
            continue
        for res in per_vehicle:
            _report(res, path, labels[n], args, plots[n] if plots else None,
                    len(per_vehicle) > 1, several, human, doc)
            results.append(res)
            kept_labels.append(labels[n])
    if args.out and results:
        try:
            rows = output.write_csv(args.out, [(lab, r.replay) for lab, r in zip(kept_labels, results)])
        except OSError as exc:
            raise UserError(f"--out {args.out}: cannot write ({exc.strerror or exc})") from None
        print(f"csv: {args.out} ({rows} rows)", file=human)
        doc["csv"] = {"path": args.out, "rows": rows}
    if skipped:
        raise UserError(f"{len(skipped)} of {len(args.files)} logs skipped (see above): "
                        + ", ".join(skipped))
    return 0


def _report(res, path: str, label: str, args, pp: Path | None, per_vehicle: bool, several: bool,
            human, doc: dict) -> None:
    """One vehicle of one log: its block of text, its JSON entry and its plot."""
    from mavobs.replay import output
    from mavobs.replay.session import summary_lines

    observers = [r.name for r in res.replay.runs]
    print("\n".join(summary_lines(res)), file=human, flush=True)
    if res.replay.idx.size == 0:
        print(f"note: {path}: no usable sample in the selected time range", file=human)
    doc["logs"].append(output.log_entry(res, label))
    if pp is None:
        return
    if per_vehicle:
        pp = vehicle_plot_path(pp, res.track.sysid)
    title = (f"{label}" + (f" sysid {res.track.sysid}" if per_vehicle else "")
             + f": {', '.join(observers)} vs autopilot, {output.INPUT_TITLE[res.replay.input_mode]}")
    try:
        output.plot(pp, res.replay, title=title)
    except OSError as exc:
        raise UserError(f"--plot {pp}: cannot write ({exc.strerror or exc})") from None
    except (ValueError, RuntimeError) as exc:     # a format checked above failing late
        raise UserError(f"--plot {pp}: cannot write ({exc})") from None
    print(f"plot: {pp}" + (f" (one plot per log: --plot {args.plot} with several logs is "
                           f"named {Path(args.plot).stem}-<log>{Path(pp).suffix})" if several else "")
          + (f" (one plot per vehicle with --sysid all: -sysid{res.track.sysid})" if per_vehicle else ""),
          file=human)
    doc["logs"][-1]["plot"] = str(pp)
