"""`mavobs run` as a child process for the signal and take-over tests: start it against a sim,
read its stdout up to a line, finish it (killed if it outlives its timeout)."""

import subprocess
import sys
import time


def start_run(sim, mission="hold@600", extra=(), arm=True):
    argv = [sys.executable, "-m", "mavobs", "run", "--connect", sim.url, "--quiet"]
    if arm:
        argv += ["--arm", "--mission", mission, "--thrust-expo", "1"]
    return subprocess.Popen(argv + list(extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def read_until(p, lines, needle, timeout):
    """Read lines into ``lines`` until one holds ``needle`` (True) or ``timeout`` s / exit."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and p.poll() is None:
        ln = p.stdout.readline()
        lines.append(ln)
        if needle in ln:
            return True
    return False


def kill(p):
    if p.poll() is None:
        p.kill()
        p.wait()


def finish(p, timeout):
    """(stdout, stderr) once ``p`` exits; killed if it has not within ``timeout`` s."""
    try:
        return p.communicate(timeout=timeout)
    finally:
        kill(p)
