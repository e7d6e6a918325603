"""The distributed engine of sweeps and tuning: a Dask ``distributed`` client, either on an
embedded LocalCluster (``workers`` processes on this machine, one thread each, bound to
127.0.0.1, no dashboard) or on a running scheduler (``scheduler="tcp://HOST:8786"``, started
with ``dask scheduler`` / ``dask worker``, dask-jobqueue or dask-kubernetes).

Tasks are submitted with a key of their own (a case's id), so the scheduler never runs two
copies of one case at once, and with ``retries``: a task that raised is run again; a worker that
dies mid-task has its tasks moved to another worker by the scheduler (up to its
``distributed.scheduler.allowed-failures``, 3 by default, then the task is reported as lost
with :class:`distributed.KilledWorker`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import warnings

from mavobs.errors import UserError

MAX_WORKERS = 256
#: wall seconds to reach a scheduler before giving up (Dask's own default is 30 s)
CONNECT_TIMEOUT_S = 20.0
#: times a task that raised is run again (a failed case is a row, not an exception: this is
#: for what goes wrong around it, e.g. a worker short of memory)
RETRIES = 2


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def _quiet_worker() -> None:
    """In an embedded cluster's processes: Ctrl-C at the terminal goes to the whole process
    group; the sweep (the parent) stops the workers itself, so they ignore it (no traceback
    from each of them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class WarmUp:
    """A Dask worker plugin: on each worker, as it starts (now or later, e.g. one that replaces
    a lost worker), run ``fn(*args)`` once: the numba kernels a case needs are compiled or
    loaded from numba's cache there before its first case, so no case's wall time holds them.
    A failure is left to the cases to report."""

    name = "mavobs-warm-up"

    def __init__(self, fn, *args):
        self.fn, self.args = fn, args

    def setup(self, worker=None):
        try:
            self.fn(*self.args)
        except Exception:
            pass


class Engine:
    """A Dask client, as a context manager that always closes what it started."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        if scheduler is not None and workers is not None:
            raise UserError("give --workers (an embedded cluster) or --scheduler (a running "
                            "one), not both")
        if workers is not None and not 1 <= workers <= MAX_WORKERS:
            raise UserError(f"--workers {workers}: choose 1..{MAX_WORKERS}")
        if scheduler is not None and not scheduler.strip():
            raise UserError("--scheduler: give an address, e.g. tcp://HOST:8786")
        self.scheduler = scheduler
        self.workers = workers if workers is not None else (None if scheduler else default_workers())
        self.client = None
        self.cluster = None

    def __enter__(self) -> "Engine":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> "Engine":
        from distributed import Client, LocalCluster

        for name in ("distributed", "tornado", "asyncio", "bokeh"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        if self.scheduler is not None:
            addr = self.scheduler if "://" in self.scheduler else f"tcp://{self.scheduler}"
            try:
                self.client = Client(addr, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"--scheduler {self.scheduler}: cannot reach a Dask scheduler "
                                f"there within {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
            return self
        with warnings.catch_warnings():
            # no dashboard; the scheduler's small HTTP server (health, metrics) listens on its
            # host, 127.0.0.1, at 8787 or, taken (another sweep), a free port: said as a warning
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                        processes=True, host="127.0.0.1",
                                        dashboard_address=None, silence_logs=logging.CRITICAL)
        self.client = Client(self.cluster)
        self.client.run(_quiet_worker)
        return self

    def check_workers(self) -> None:
        """Every worker can import this mavobs (same version): a cluster's workers run the
        cases with their own installation; without it every case would fail to unpickle."""
        from mavobs import __version__

        try:
            info = self.client.get_versions(check=False, packages=["mavobs"])
        except Exception:          # an older scheduler / worker without the call: the cases tell
            return
        for addr, w in (info.get("workers") or {}).items():
            got = (w or {}).get("packages", {}).get("mavobs")
            if got != __version__:
                where = "cannot import mavobs" if got is None else f"has mavobs {got}"
                raise UserError(f"worker {addr} of {self.scheduler} {where}, this is mavobs "
                                f"{__version__}: install the same mavobs on every worker "
                                "(docs/sweep.md)")

    def warm_up(self, fn, *args) -> None:
        """Run ``fn(*args)`` on every worker, and on every worker that joins later."""
        from distributed.diagnostics.plugin import WorkerPlugin

        plugin = type("MavobsWarmUp", (WarmUp, WorkerPlugin), {})(fn, *args)
        self.client.register_plugin(plugin, name=WarmUp.name)

    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def wait_for_workers(self, n: int = 1, timeout_s: float = 60.0) -> None:
        try:
            self.client.wait_for_workers(n, timeout=timeout_s)
        except (TimeoutError, OSError):
            raise UserError(f"the scheduler {self.scheduler} has no worker after {timeout_s:g} s: "
                            "start one with `dask worker ADDRESS`") from None

    def submit(self, fn, *args, key: str, retries: int = RETRIES):
        return self.client.submit(fn, *args, key=key, retries=retries, pure=False)

    def map(self, fn, items, keys=None, retries: int = RETRIES):
        """Futures of ``fn(item)`` for each item (in order)."""
        keys = keys or [None] * len(items)
        return [self.client.submit(fn, it, key=k, retries=retries, pure=False) if k else
                self.client.submit(fn, it, retries=retries, pure=False)
                for it, k in zip(items, keys)]

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close(timeout=10)
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close(timeout=10)
        self.client = self.cluster = None
