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


#: the pipes sim_vehicle reads its start-up protocol from (sim_vehicle/cli.py says what goes
#: through them): it tells us "compiling", "kernels SECONDS compiled|cached", "waiting",
#: "ready"; with ``hold`` it waits for our "go" before simulated time starts
NOTIFY_FD_ENV = "SIM_VEHICLE_NOTIFY_FD"
GO_FD_ENV = "SIM_VEHICLE_GO_FD"


class SimProcess:
    """``python -m sim_vehicle ARGS`` sending to ``udpout:127.0.0.1:PORT``; a context manager
    that always stops it. ``url`` is what the companion connects to.

    Its start-up is followed through a pipe (:meth:`poll`): :attr:`state` goes "starting" ->
    ("compiling" ->) "kernels" (-> "waiting") -> "ready", or "exited". With ``hold`` it waits,
    kernels ready, until :meth:`go`, so a parent can compile its own kernels meanwhile."""

    def __init__(self, args: list[str], port: int | None = None, log_path: str | None = None,
                 udp: bool = True, hold: bool = False):
        self.port = port or free_udp_port()
        self.url = f"udpin:127.0.0.1:{self.port}"
        out = ["--out", f"udpout:127.0.0.1:{self.port}"] if udp else []
        self.cmd = [sys.executable, "-m", "sim_vehicle", *out, *args]
        self.log_path = log_path
        self.hold = hold
        self.proc: subprocess.Popen | None = None
        self._log = None
        self.state = "starting"
        self.compiling = False          # it said it is compiling its kernels
        self.kernel_s: float | None = None
        self.kernels_compiled: bool | None = None
        self._notify: int | None = None
        self._go: int | None = None
        self._buf = b""

    def start(self) -> "SimProcess":
        self._log = open(self.log_path, "w") if self.log_path else subprocess.DEVNULL
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        env["SIM_VEHICLE_PARENT_PID"] = str(os.getpid())     # it stops if we die (Linux)
        nr, nw = os.pipe()
        fds = [nw]
        env[NOTIFY_FD_ENV] = str(nw)
        gr = None
        if self.hold:
            gr, self._go = os.pipe()
            fds.append(gr)
            env[GO_FD_ENV] = str(gr)
        else:
            env.pop(GO_FD_ENV, None)
        try:
            # its own session: a Ctrl-C at the terminal goes to the companion alone, which
            # lands the vehicle (the emulator must keep flying meanwhile) and then stops it;
            # SIM_VEHICLE_PARENT_PID has it stop if we die without stopping it
            self.proc = subprocess.Popen(self.cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, env=env,
                                         start_new_session=True, pass_fds=fds)
        except OSError as exc:
            for fd in (nr, nw, gr, self._go):
                if fd is not None:
                    os.close(fd)
            self._go = None
            raise UserError(f"cannot start sim_vehicle: {exc}") from None
        finally:
            if self.proc is not None:
                os.close(nw)            # the child's ends: ours closed, so EOF means it exited
                if gr is not None:
                    os.close(gr)
        os.set_blocking(nr, False)
        self._notify = nr
        return self

    def poll(self) -> str:
        """Read what it has said about its start-up (never blocks); returns :attr:`state`."""
        if self._notify is not None:
            while True:
                try:
                    chunk = os.read(self._notify, 4096)
                except BlockingIOError:
                    break
                except OSError:
                    chunk = b""
                if not chunk:          # every write end closed: it has exited (or exec'd away)
                    os.close(self._notify)
                    self._notify = None
                    break
                self._buf += chunk
            *lines, self._buf = self._buf.split(b"\n")
            for ln in lines:
                self._on_word(ln.decode(errors="replace").split())
        if self.proc is not None and self.proc.poll() is not None:
            self.state = "exited"
        return self.state

    def _on_word(self, words: list[str]) -> None:
        if not words:
            return
        w = words[0]
        if w == "compiling":
            self.compiling = True
            self.state = "compiling"
        elif w == "kernels":
            try:
                self.kernel_s = float(words[1])
            except (IndexError, ValueError):
                pass
            self.kernels_compiled = len(words) > 2 and words[2] == "compiled"
            self.state = "kernels"
        elif w in ("waiting", "ready"):
            self.state = w

    def go(self) -> None:
        """Let a ``hold`` emulator start its simulated time (once; nothing otherwise)."""
        if self._go is None:
            return
        try:
            os.write(self._go, b"go\n")
        except OSError:
            pass                        # it has exited: check_alive says how
        finally:
            os.close(self._go)
            self._go = None

    def alive(self) -> bool:
        """Not started yet, or still running."""
        return self.proc is None or self.proc.poll() is None

    def last_line(self) -> str:
        """The last non-empty line of its log ('' without one)."""
        if not self.log_path:
            return ""
        try:
            with open(self.log_path, errors="replace") as f:
                lines = [ln.strip() for ln in f if ln.strip()]
        except OSError:
            return ""
        return lines[-1] if lines else ""

    def check_alive(self, error: type[UserError] = UserError) -> None:
        """Raise ``error`` naming the exit code and the log's last line if it has exited."""
        if self.proc is not None and self.proc.poll() is not None:
            tail = self.last_line()
            tail = f": {tail}" if tail else ""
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
        if self._go is not None:
            os.close(self._go)          # a held emulator reads end of file: it exits
            self._go = None
        if p.poll() is None:
            try:
                p.send_signal(signal.SIGINT)   # sim_vehicle closes its tlog / truth CSV cleanly
                p.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=timeout_s)
            except OSError:
                pass
        if self._notify is not None:
            os.close(self._notify)
            self._notify = None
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


#: where numba cannot tell us that it compiles (no event API): wall seconds of start-up after
#: which we say that kernels are being compiled. A warm start takes 1-3 s on a loaded 2-core
#: machine (up to 13 s at load 15), a cold one 7-40 s
SLOW_START_S = 5.0


def _compile_watch():
    """(flag, context manager): the flag (a threading.Event) is set once numba starts compiling
    anything in this process while the context is entered, i.e. a kernel that its cache did not
    hold (numba counts a cache miss, then compiles under a "numba:compile" event). (None, a
    no-op context) when this numba has no event API."""
    import contextlib
    import threading

    try:
        from numba.core import event as ev
    except ImportError:
        return None, contextlib.nullcontext()
    flag = threading.Event()

    class _Compiling(ev.Listener):
        def on_start(self, event):
            flag.set()

        def on_end(self, event):
            pass

    try:
        return flag, ev.install_listener("numba:compile", _Compiling())
    except Exception:          # an event API of another shape: cannot tell
        return None, contextlib.nullcontext()
#: once the emulator has said that its link is up: wall seconds for its first packet to reach
#: us before that is reported (as the emulator's problem, not the user's link)
FIRST_PACKET_S = 20.0


def _first_packet(link, sim: SimProcess, timeout_s: float) -> bool:
    """Wait (without reading it) until a packet is waiting on ``link``'s socket, while the
    emulator lives; False after ``timeout_s``. A link without a socket answers True."""
    import select

    try:
        fd = link.conn.port.fileno()
    except (AttributeError, OSError, ValueError):
        return True
    from mavobs.mavlink.link import LinkError

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sim.check_alive(LinkError)
        r, _, _ = select.select([fd], [], [], 0.1)
        if r:
            return True
    return False


def start_beside(session, sim: SimProcess, link, say=None) -> float:
    """Start ``sim`` (made with ``hold=True``) and compile ``session``'s kernels meanwhile, in
    parallel with the emulator's own; let it start once both are ready, and return when its
    first packet is here. No deadline while it compiles: the time a cold numba cache takes
    depends on the machine and its load (1 s warm, 7-40 s cold). ``say(text)`` is told
    "compiling kernels (first run only)" once when the emulator says it compiles (it reads
    numba's cache index) or numba starts compiling ours (:func:`_compile_watch`), and how long
    the start took. A dead emulator is named at once, with its exit code and last log line.
    Returns the wall seconds taken."""
    import threading

    from mavobs.mavlink.link import LinkError

    t0 = time.monotonic()
    sim.start()
    failure: list[BaseException] = []

    def prepare():
        try:
            session.prepare()
        except BaseException as exc:      # re-raised in the caller's thread
            failure.append(exc)

    compiling, watching = _compile_watch()
    told = False
    with watching:
        worker = threading.Thread(target=prepare, name="companion-kernels", daemon=True)
        worker.start()
        while True:
            state = sim.poll()
            sim.check_alive(LinkError)       # exit 3, as for any autopilot that goes away
            if not worker.is_alive():
                if failure:
                    raise failure[0]
                if state == "waiting":
                    sim.go()
                elif state == "ready":
                    break
            if not told and say is not None and (
                    sim.compiling or (compiling.is_set() if compiling is not None
                                      else time.monotonic() - t0 > SLOW_START_S)):
                told = True
                say("compiling kernels (first run only: they are cached for the next start)...")
            time.sleep(0.05)
    if not _first_packet(link, sim, FIRST_PACKET_S):
        raise LinkError(f"sim_vehicle said its link was up, but none of its packets reached "
                        f"{link.url} within {FIRST_PACKET_S:g} s (its log: "
                        f"{sim.log_path or 'not kept'})")
    took = time.monotonic() - t0
    if told:
        say(f"kernels ready, emulator started in {took:.1f} s")
    return took


def run_session_against_sim(opts, sim_args: list[str], sim_log: str | None = None, console=None,
                            say=None, before_start=None, info: dict | None = None):
    """Fly ``opts`` (a SessionOptions; its url is replaced) against a fresh sim_vehicle child:
    the companion's socket is bound before the emulator starts, both compile (or load) their
    kernels in parallel, and simulated time starts once both are ready (:func:`start_beside`;
    ``say`` is told about a slow, compiling start). ``before_start()`` is called once the
    session is built (every name checked), before anything starts; ``info`` (a dict) receives
    ``startup_s`` and ``kernels_compiled`` (the emulator's). The emulator is always stopped.
    Returns (session, result, sim exit code); a UserError raised after the session was built
    carries it as ``exc.session`` (what was flown can still be shown)."""
    from mavobs.companion.session import Session
    from mavobs.mavlink.link import LinkError, open_link

    sim = SimProcess(sim_args, log_path=sim_log, hold=True)
    opts.url = sim.url
    session = Session(opts, console=console)   # unknown names fail here, before anything starts
    if before_start is not None:
        before_start()
    link = open_link(sim.url)
    code = None
    try:
        session.link = link
        try:
            took = start_beside(session, sim, link, say=say)
            if info is not None:
                info["startup_s"] = took
                info["kernels_compiled"] = sim.kernels_compiled
            session.peer_alive = sim.alive
            try:
                result = session.run()
            except LinkError:
                # the emulator itself died (killed, crashed): say that, not "link lost"; still
                # the link's exit code (3), as for any autopilot that goes away
                sim.check_alive(LinkError)
                if link.autopilot_heartbeat is None:
                    # it runs, its packets arrived, but no HEARTBEAT did: ours to explain,
                    # not the user's link
                    raise LinkError(f"sim_vehicle runs and its packets arrive on {sim.url}, but "
                                    f"no HEARTBEAT came within {opts.heartbeat_timeout_s:g} s "
                                    f"(its log: {sim_log or 'not kept'})") from None
                raise
        finally:
            code = sim.stop()
    except UserError as exc:
        exc.session = session
        raise
    finally:
        link.close()
    return session, result, code
