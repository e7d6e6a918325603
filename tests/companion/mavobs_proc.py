"""`mavobs run` as a child process for the signal and take-over tests: start it against a sim,
read its stdout up to a line, finish it (killed if it outlives its timeout).

stdout is read by a thread into a queue, so a child that goes silent fails the wait at its
deadline instead of blocking the suite in readline()."""

import queue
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
    goes to Popen (start_new_session=True: a process group to signal as a terminal does)."""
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
