"""The campaign loop of ``mavobs sweep``: check every case, skip those RESULTS already holds
(``--resume``), submit the rest to the engine, write each row as its case finishes.

Exactly once: rows are keyed by ``case_id``; a case whose worker died is run again by the
scheduler and written when it first finishes; a finished case is never written twice (the
writer skips an id it holds). A case that fails (an exception in the observer, a flight that
could not start) is a row with ``status = "error"`` and the reason in ``faults``: run again it
would fail the same way. A case lost with its workers (more deaths than the scheduler allows)
has no row: ``--resume`` runs it.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time
from dataclasses import dataclass, field

from mavobs.sweep import casemetrics, results
from mavobs.sweep.spec import Case, Spec, instance

#: the fields of a case that decide what is built (names, files, gains): cases that share
#: them are checked once
BUILD_KEYS = ("vehicle", "observer", "observer_config", "observer_gains", "mask", "controller",
              "gains", "controller_gains", "flight_configs", "mission")


def run_case(case: Case) -> dict:
    """One case on a worker: its row (axes, seed, status, metrics). Never raises for what the
    case itself does: a failure is a row with status "error"."""
    t0 = time.perf_counter()
    try:
        obj = instance(case)
        if case.kind == "simulate":
            from mavobs.sweep import simcase
            m = simcase.run(obj)
        else:
            from mavobs.sweep import flightcase
            m = flightcase.run(obj)
        status = "fault" if m["n_faults"] else "ok"
    except Exception as exc:            # the case's own failure: recorded, not retried
        m = casemetrics.nan_metrics()
        msg = str(exc).splitlines()[0] if str(exc) else ""
        m.update(n_faults=1, faults=f"error: {type(exc).__name__}: {msg}",
                 wall_s=time.perf_counter() - t0)
        status = "error"
    return {"case_id": case.case_id, **case.axes, "seed": case.seed, "status": status, **m}


def run_noop(case: Case) -> dict:
    """The engine's cost alone: a row without running anything (``mavobs bench sweep``)."""
    from mavobs.sweep import simcase
    return {"case_id": case.case_id, **case.axes, "seed": case.seed, "status": "ok",
            **simcase.noop(case)}


def check_cases(spec: Spec) -> None:
    """Build once what each distinct case builds (ConfigError: one line naming the value)."""
    if spec.kind == "simulate":
        from mavobs.sweep.simcase import check
    else:
        from mavobs.sweep.flightcase import check
    seen = set()
    for c in spec.cases:
        key = json.dumps({k: c.params.get(k) for k in BUILD_KEYS}, sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        try:
            check(instance(c))
        except Exception as exc:
            from mavobs.config import ConfigError
            if isinstance(exc, ConfigError):
                label = ", ".join(f"{k}={v}" for k, v in c.axes.items())
                raise ConfigError(f"{spec.path}: case {label or c.case_id}: {exc}") from None
            raise


#: at most this many distinct (observer, controller, ...) set-ups warmed up per worker
WARM_UP_MAX = 6


def _warm_up_cases(cases: list[Case]) -> list[dict]:
    """The distinct set-ups (BUILD_KEYS) of simulate cases, up to WARM_UP_MAX."""
    out, seen = [], set()
    for c in cases:
        if c.kind != "simulate":
            return []
        sub = {k: c.params[k] for k in BUILD_KEYS if k in c.params}
        key = json.dumps(sub, sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append(sub)
            if len(out) >= WARM_UP_MAX:
                break
    return out


@contextlib.contextmanager
def _no_interrupt():
    """SIGINT ignored inside (main thread only: elsewhere signals cannot be set)."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@dataclass
class Summary:
    spec: str
    out: str
    kind: str
    total: int
    skipped: int = 0
    run: int = 0
    ok: int = 0
    fault: int = 0
    error: int = 0
    lost: list = field(default_factory=list)
    interrupted: bool = False
    wall_s: float = 0.0
    run_s: float = 0.0
    workers: int | None = None
    scheduler: str | None = None

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 1 if self.lost else 0

    def doc(self) -> dict:
        return {"command": "sweep", "exit_code": self.exit_code, "spec": self.spec,
                "out": self.out, "kind": self.kind, "cases": self.total,
                "already_done": self.skipped, "run": self.run, "ok": self.ok,
                "fault": self.fault, "error": self.error, "lost": list(self.lost),
                "remaining": self.total - self.skipped - self.run,
                "interrupted": self.interrupted, "wall_s": self.wall_s,
                "run_s": self.run_s,
                "cases_per_s": self.run / self.run_s if self.run_s > 0 else None,
                "workers": self.workers, "scheduler": self.scheduler}


def sweep(spec: Spec, out: str, engine, resume: bool = False, progress: bool | None = None,
          fn=run_case, warm_up: bool = True) -> Summary:
    """Run ``spec``'s cases not in ``out`` on ``engine`` (an :class:`~mavobs.sweep.engine.Engine`
    not yet started, or started by the caller, who then closes it), writing rows as they
    finish; returns the :class:`Summary` (``wall_s`` from the call, cluster start included;
    ``run_s`` from the first submission to the last row). Ctrl-C stops it with every finished
    row written and a valid file (``summary.interrupted``)."""
    from distributed import as_completed
    from tqdm import tqdm

    writer = results.ResultsWriter(out, results.columns(spec.axes), resume)
    s = Summary(spec.path, str(out), spec.kind, len(spec.cases), scheduler=engine.scheduler)
    todo = [c for c in spec.cases if c.case_id not in writer.done]
    s.skipped = len(spec.cases) - len(todo)
    bar = None
    t0 = time.monotonic()
    t_run = None
    futures = {}
    owned = engine.client is None
    try:
        if todo:
            if owned:
                engine.start()
            if engine.scheduler is not None:
                engine.wait_for_workers(1)
                engine.check_workers()
            warm = _warm_up_cases(todo) if warm_up else []
            if warm:
                from mavobs.sweep.simcase import warm as warm_fn
                engine.warm_up(warm_fn, warm)
            s.workers = engine.n_workers()
            bar = tqdm(total=len(todo), unit="case", desc="sweep", dynamic_ncols=True,
                       disable=(not sys.stderr.isatty()) if progress is None else not progress,
                       file=sys.stderr)
            t_run = time.monotonic()
            futures = {engine.submit(fn, c, key=f"case-{c.case_id}"): c for c in todo}
            # each result fetched when its future is done (as_completed(with_results=True)
            # stalled, a finished future never yielded, in 4 of 12 bench runs of 200 no-op
            # cases); a case lost with its workers (distributed.KilledWorker) raises
            for fut in as_completed(list(futures)):
                case = futures.pop(fut)
                try:
                    row = fut.result()
                except Exception as exc:
                    text = str(exc).splitlines()[0] if str(exc) else ""
                    s.lost.append(f"{case.case_id}: {type(exc).__name__}: {text}"[:300])
                    continue
                finally:
                    fut.release()
                writer.write(row)
                s.run += 1
                if row["status"] == "ok":
                    s.ok += 1
                elif row["status"] == "fault":
                    s.fault += 1
                else:
                    s.error += 1
                bar.update(1)
    except KeyboardInterrupt:
        s.interrupted = True
    finally:
        # a second Ctrl-C must not cut the clean-up short: the file is closed first
        with _no_interrupt():
            writer.close()
            if bar is not None:
                bar.close()
            if owned:
                engine.close()
            elif futures:
                engine.client.cancel(list(futures))
        s.wall_s = time.monotonic() - t0
        s.run_s = time.monotonic() - t_run if t_run is not None else 0.0
    return s
