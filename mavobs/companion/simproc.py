"""sim_vehicle as a child process (for ``mavobs demo``, ``mavobs bench link`` and tests): start
it with a UDP output to a free loopback port, always stop it (SIGINT, then kill)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

from mavobs.errors import UserError



def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bind port 0)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
    finally:
        s.close()


class SimProcess:
    """``python -m sim_vehicle ARGS`` sending to ``udpout:127.0.0.1:PORT``; a context manager
    that always stops it. ``url`` is what the companion connects to."""

    def __init__(self, args: list[str], port: int | None = None, log_path: str | None = None,
                 udp: bool = True):
        self.port = port or free_udp_port()
        self.url = f"udpin:127.0.0.1:{self.port}"
        out = ["--out", f"udpout:127.0.0.1:{self.port}"] if udp else []
        self.cmd = [sys.executable, "-m", "sim_vehicle", *out, *args]
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None
        self._log = None

    def start(self) -> "SimProcess":
        self._log = open(self.log_path, "w") if self.log_path else subprocess.DEVNULL
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        env["SIM_VEHICLE_PARENT_PID"] = str(os.getpid())     # it stops if we die (Linux)
        try:
            # its own session: a Ctrl-C at the terminal goes to the companion alone, which
            # lands the vehicle (the emulator must keep flying meanwhile) and then stops it;
            # SIM_VEHICLE_PARENT_PID has it stop if we die without stopping it
            self.proc = subprocess.Popen(self.cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, env=env,
                                         start_new_session=True)
        except OSError as exc:
            raise UserError(f"cannot start sim_vehicle: {exc}") from None
        return self

    def alive(self) -> bool:
        """Not started yet, or still running."""
        return self.proc is None or self.proc.poll() is None

    def check_alive(self, error: type[UserError] = UserError) -> None:
        """Raise ``error`` naming the exit code and the log's last line if it has exited."""
        if self.proc is not None and self.proc.poll() is not None:
            tail = ""
            if self.log_path:
                try:
                    with open(self.log_path) as f:
                        lines = [ln.strip() for ln in f if ln.strip()]
                    tail = f": {lines[-1]}" if lines else ""
                except OSError:
                    pass
            rc = self.proc.returncode
            how = f"exited with code {rc}"
            if rc < 0:
                try:
                    how = f"was killed by {signal.Signals(-rc).name} (exit code {rc})"
                except ValueError:
                    pass
            raise error(f"sim_vehicle {how}{tail}")

    def stop(self, timeout_s: float = 5.0) -> int | None:
        p = self.proc
        if p is None:
            return None
        if p.poll() is None:
            try:
                p.send_signal(signal.SIGINT)   # sim_vehicle closes its tlog / truth CSV cleanly
                p.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=timeout_s)
            except OSError:
                pass
        if self._log not in (None, subprocess.DEVNULL):
            self._log.close()
        return p.returncode

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def wait_for_file_line(path: str, prefix: str, timeout_s: float = 10.0, proc: SimProcess | None = None) -> str:
    """The first line of ``path`` containing ``prefix`` (e.g. sim_vehicle's ``serial /dev/pts/N``)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with open(path) as f:
                for ln in f:
                    if prefix in ln:
                        return ln.strip()
        except OSError:
            pass
        if proc is not None:
            proc.check_alive()
        time.sleep(0.05)
    raise UserError(f"sim_vehicle printed no '{prefix}' within {timeout_s:g} s")


def run_session_against_sim(opts, sim_args: list[str], sim_log: str | None = None, console=None):
    """Fly ``opts`` (a SessionOptions; its url is replaced) against a fresh sim_vehicle child:
    the companion's socket is bound and its kernels compiled before the emulator starts, and
    the emulator is always stopped. Returns (session, result, sim exit code)."""
    from mavobs.companion.session import Session
    from mavobs.mavlink.link import LinkError, open_link

    sim = SimProcess(sim_args, log_path=sim_log)
    opts.url = sim.url
    session = Session(opts, console=console)   # unknown names fail here, before anything starts
    link = open_link(sim.url)
    code = None
    try:
        session.link = link
        session.prepare()
        sim.start()
        session.peer_alive = sim.alive
        try:
            try:
                result = session.run()
            except LinkError:
                # the emulator itself died (killed, crashed): say that, not "link lost"; still
                # the link's exit code (3), as for any autopilot that goes away
                sim.check_alive(LinkError)
                raise
        finally:
            code = sim.stop()
    finally:
        link.close()
    return session, result, code
