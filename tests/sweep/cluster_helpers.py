"""A real Dask cluster on loopback for the sweep tests: ``dask scheduler`` and ``dask worker``
processes (python -m distributed.cli.*), no dashboard, one thread per worker, each bounded in
time and stopped by the fixture that started it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

#: wall seconds a scheduler / worker gets to come up on a loaded 2-core machine (measured: 2-6 s
#: at load 10; the import of distributed is most of it)
START_TIMEOUT_S = 120.0


def _popen(args, log: Path) -> subprocess.Popen:
    fh = open(log, "w")
    try:
        return subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    finally:
        fh.close()


def stop(proc: subprocess.Popen | None, timeout_s: float = 15.0) -> None:
    """SIGTERM, then SIGKILL; always reaped."""
    if proc is None or proc.poll() is not None:
        return
    try:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout_s)


def wait_until(cond, timeout_s: float, what: str, alive=()):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        for p in alive:
            if p.poll() is not None:
                raise AssertionError(f"{what}: a process exited with {p.returncode} first")
        time.sleep(0.1)
    raise AssertionError(f"{what}: not within {timeout_s:g} s")


class Cluster:
    """A scheduler on 127.0.0.1 (port chosen by the OS, read from its scheduler file) and
    ``n`` workers without a nanny (so a SIGKILL to one is the death of that worker)."""

    def __init__(self, tmp: Path, n_workers: int = 2):
        self.tmp = Path(tmp)
        self.n = n_workers
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.address = ""

    def start(self) -> "Cluster":
        sf = self.tmp / "scheduler.json"
        self.scheduler = _popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                 "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                 "--scheduler-file", str(sf)], self.tmp / "scheduler.log")

        def address():
            try:
                return json.loads(sf.read_text())["address"]
            except (OSError, ValueError, KeyError):
                return None

        self.address = wait_until(address, START_TIMEOUT_S, "dask scheduler", [self.scheduler])
        for i in range(self.n):
            self.workers.append(_popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                 "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                 "--name", f"w{i}", "--death-timeout", "60"],
                self.tmp / f"worker{i}.log"))
        self.wait_workers(self.n)
        return self

    def n_workers(self) -> int:
        from distributed import Client
        with Client(self.address, timeout=30) as c:
            return len(c.scheduler_info()["workers"])

    def processing(self, name: str) -> list[str]:
        """The keys of the case tasks the worker called ``name`` is running or holds now."""
        from distributed import Client
        with Client(self.address, timeout=30) as c:
            info = c.scheduler_info()["workers"]
            addr = [a for a, w in info.items() if w.get("name") == name]
            if not addr:
                return []
            keys = c.processing(workers=addr).get(addr[0], ())
            return [str(k) for k in keys if str(k).startswith("case-")]

    def wait_workers(self, n: int) -> None:
        from distributed import Client
        with Client(self.address, timeout=30) as c:
            c.wait_for_workers(n, timeout=START_TIMEOUT_S)

    def close(self) -> None:
        for w in self.workers:
            stop(w)
        stop(self.scheduler)

    def log(self, name: str) -> str:
        try:
            return (self.tmp / name).read_text()[-3000:]
        except OSError:
            return ""


def rows_in(path: Path) -> int:
    """Complete data rows of a CSV being written (0 before it exists)."""
    try:
        raw = path.read_bytes()
    except OSError:
        return 0
    return max(0, raw.count(b"\n") - 1)


def mavobs(args, out: Path, err: Path) -> subprocess.Popen:
    """``python -m mavobs ARGS`` as a subprocess in its own session (a signal to it reaches it
    alone), stdout to ``out``, stderr to ``err``."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    fo, fe = open(out, "w"), open(err, "w")
    try:
        return subprocess.Popen([sys.executable, "-m", "mavobs", *args], stdout=fo, stderr=fe,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=env)
    finally:
        fo.close()
        fe.close()
