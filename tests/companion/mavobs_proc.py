"""`mavobs run` as a child process for the signal and take-over tests: start it against a sim,
read its stdout up to a line, finish it (killed if it outlives its timeout).

stdout is read by a thread into a queue, so a child that goes silent fails the wait at its
deadline instead of blocking the suite in readline()."""

import contextlib
import os
import queue
import select
import signal
import subprocess
import sys
import threading
import time


def start_run(sim, mission="hold@600", extra=(), arm=True):
    argv = [sys.executable, "-m", "mavobs", "run", "--connect", sim.url, "--quiet"]
    if arm:
        argv += ["--arm", "--mission", mission, "--thrust-expo", "1"]
    return spawn(argv + list(extra))


def spawn(argv, **popen):
    """A child with piped stdout/stderr whose stdout a thread reads (see read_until); ``popen``
    goes to Popen (start_new_session=True: a process group to signal as a terminal does). It
    starts with the signals the tests send it at their defaults (:func:`default_signals`)."""
    with default_signals():
        p = subprocess.Popen(list(argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             **popen)
    p.lines = queue.Queue()

    def pump():
        for ln in p.stdout:
            p.lines.put(ln)
        p.lines.put(None)                    # end of output
    p.reader = threading.Thread(target=pump, daemon=True)
    p.reader.start()
    return p


def read_until(p, lines, needle, timeout):
    """Read lines into ``lines`` until one holds ``needle`` (True) or ``timeout`` s / exit."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        try:
            ln = p.lines.get(timeout=min(left, 0.5))
        except queue.Empty:
            continue
        if ln is None:
            p.lines.put(None)                # keep the end mark for finish()
            return False
        lines.append(ln)
        if needle in ln:
            return True


def kill(p):
    if p.poll() is None:
        p.kill()
        p.wait()


def finish(p, timeout):
    """(stdout not yet read, stderr) once ``p`` exits; killed if it has not within ``timeout``
    s (then raises subprocess.TimeoutExpired, as communicate() did)."""
    try:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            kill(p)
            raise
    finally:
        kill(p)
    p.reader.join(5)
    out = []
    while True:
        try:
            ln = p.lines.get_nowait()
        except queue.Empty:
            break
        if ln is None:
            break
        out.append(ln)
    err = p.stderr.read() if p.stderr is not None else ""
    return "".join(out), err


#: the signals the tests send their children (Ctrl-C, kill, a hang-up)
SENT_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def default_signals():
    """Children started inside get the default disposition of SIGINT, SIGTERM and SIGHUP,
    whatever the test runner's. An ignored signal stays ignored across exec, and the
    companion rightly keeps it so (nohup; a Python started with SIGINT ignored installs no
    KeyboardInterrupt). A suite started as ``nohup python -m pytest ... &`` (how a 20-minute
    run is made to outlive its session) gave every child SIGHUP ignored, and the hang-up
    test failed every time (the companion flew on: exit 1 or killed at the test's 60 s); one
    started as ``(python -m pytest ... &)`` gave them SIGINT ignored, and the Ctrl-C test
    failed 3 runs in 3 (killed at 90 s). Each passed alone in the foreground.

    Only an ignored signal is touched (a handler is reset by exec anyway), in the main
    thread only (signal.signal), and it is ignored again as soon as Popen has returned."""
    changed = {}
    if threading.current_thread() is threading.main_thread():
        for s in SENT_SIGNALS:
            if signal.getsignal(s) is signal.SIG_IGN:
                changed[s] = signal.signal(s, signal.SIG_DFL)
    try:
        yield
    finally:
        for s, old in changed.items():
            signal.signal(s, old)


def read_fd_until(fd, needle: bytes, timeout):
    """Bytes read from ``fd`` (a pty master) until they hold ``needle``, ``timeout`` s pass or
    the other end is gone (EOF or EIO): a silent child fails the wait at its deadline instead
    of blocking the test in read()."""
    seen = b""
    deadline = time.monotonic() + timeout
    while needle not in seen:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        r, _, _ = select.select([fd], [], [], min(left, 0.5))
        if not r:
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:           # EIO: every slave descriptor closed (the child exited)
            break
        if not chunk:
            break
        seen += chunk
    return seen
