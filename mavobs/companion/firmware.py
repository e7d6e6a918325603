"""ArduCopter SITL (the real firmware) beside ``sim-vehicle --physics json`` as child processes,
for ``mavobs demo --autopilot ardupilot-json BINARY``: find and check the binary and its
defaults file, start both, wait until the firmware serves MAVLink, fly a companion session
against it over TCP, and always stop both.

What the firmware is started as (ArduPilot ``libraries/AP_HAL_SITL/SITL_cmdline.cpp`` at
4.7.0-dev, the options ``Tools/autotest/sim_vehicle.py -v ArduCopter --model JSON`` passes)::

    BINARY --model JSON:127.0.0.1 --speedup N --defaults copter.parm -I I -w

in a scratch working directory of its own (SITL writes eeprom.bin, logs/ and terrain/ in its
current directory; ``-w`` wipes the parameters a previous run there left, so each demo starts
from the defaults file). ``-I I`` adds 10 x I to every port: MAVLink SERIAL0 on TCP 5760 + 10 I
(``_base_port``), the JSON physics on UDP 9002 + 10 I (``simulator_port_out``), which is where
the backend listens (``--json-port``). SITL's SERIAL0 waits for its first TCP client before it
boots (``tcp:0:wait``: it prints ``SERIAL0 on TCP port P`` then ``Waiting for connection``), so
the firmware's own start-up (parameters, EKF3, GPS) begins when the companion connects.

The binary is checked before anything starts: it must exist and be executable; an ELF must
hold ArduCopter's firmware string (``THISFIRMWARE "ArduCopter V..."``, ``ArduCopter/version.h``)
and SITL's command-line help (a board build has none). A script (a user's wrapper) is judged
by what it does: if it exits or says nothing of TCP before :data:`SERVE_WAIT_S`, that is one
line naming it, exit 2.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time

from mavobs.errors import UserError

#: how a user gets an ArduCopter SITL build (ArduPilot's BUILD.md)
HOW_TO_GET = ("get one with: git clone --recurse-submodules https://github.com/ArduPilot/ardupilot "
              "&& cd ardupilot && ./waf configure --board sitl && ./waf copter "
              "(the binary is build/sitl/bin/arducopter)")
#: ArduPilot's copter defaults, relative to the root of an ArduPilot tree
DEFAULTS_REL = os.path.join("Tools", "autotest", "default_params", "copter.parm")
MAVLINK_BASE_PORT = 5760
JSON_BASE_PORT = 9002
#: wall seconds a started firmware has to say it serves MAVLink on TCP (the real one: about
#: 0.1 s; it loads nothing before that)
SERVE_WAIT_S = 30.0
#: wall seconds of silence in the log of sim-vehicle --physics json before it listens that are
#: called a hang: it loads or compiles its numba kernels first without a word (cold: 7-41 s
#: measured for the emulator's at load 5-9), so the bound is wide
BACKEND_WAIT_S = 300.0

_OTHER_FIRMWARES = (b"ArduPlane V", b"ArduRover V", b"ArduSub V", b"AntennaTracker V", b"Blimp V",
                    b"AP_Periph")
#: SITL's own command-line help: in every SITL build, in no board build
_SITL_MARK = b"set simulation model"


def mavlink_port(instance: int) -> int:
    return MAVLINK_BASE_PORT + 10 * instance


def json_port(instance: int) -> int:
    return JSON_BASE_PORT + 10 * instance


def _scan(path: str, needles: tuple[bytes, ...]) -> set[bytes]:
    """Which of ``needles`` the file holds (read in 1 MiB pieces, overlapping)."""
    found: set[bytes] = set()
    keep = max(len(n) for n in needles)
    tail = b""
    with open(path, "rb") as f:
        while True:
            chunk = f.read(1 << 20)
            if not chunk:
                return found
            buf = tail + chunk
            found.update(n for n in needles if n in buf)
            if len(found) == len(needles):
                return found
            tail = buf[-keep:]


def check_binary(path: str | None) -> str:
    """The absolute path of an ArduCopter SITL binary (or a script, judged later), else one
    line saying what is wrong and how to get one (UserError, exit 2)."""
    if not path:
        raise UserError("--autopilot ardupilot-json needs the ArduCopter SITL binary: mavobs demo "
                        "--autopilot ardupilot-json PATH/TO/ardupilot/build/sitl/bin/arducopter; "
                        + HOW_TO_GET)
    if not os.path.exists(path):
        raise UserError(f"{path}: no such file (the ArduCopter SITL binary); {HOW_TO_GET}")
    if os.path.isdir(path):
        raise UserError(f"{path}: is a directory, not the ArduCopter SITL binary (in an ArduPilot "
                        f"tree it is build/sitl/bin/arducopter); {HOW_TO_GET}")
    if not os.access(path, os.X_OK):
        raise UserError(f"{path}: not executable (is it the ArduCopter SITL binary? "
                        f"chmod +x it if so); {HOW_TO_GET}")
    try:
        with open(path, "rb") as f:
            elf = f.read(4) == b"\x7fELF"
        if elf:
            found = _scan(path, (b"ArduCopter V", _SITL_MARK) + _OTHER_FIRMWARES)
        else:
            found = None
    except OSError as exc:
        raise UserError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    if found is not None:
        if b"ArduCopter V" not in found:
            other = [n.decode().rstrip(" V") for n in _OTHER_FIRMWARES if n in found]
            what = f"an ArduPilot {other[0]} build" if other else "a program"
            raise UserError(f"{path}: {what}, not ArduCopter (no 'ArduCopter V' firmware string in "
                            f"it); build the copter with ./waf copter, or {HOW_TO_GET}")
        if _SITL_MARK not in found:
            raise UserError(f"{path}: an ArduCopter build for a board, not SITL (no SITL command "
                            f"line in it); build it with ./waf configure --board sitl && ./waf copter")
    return os.path.abspath(path)


def find_defaults(binary: str) -> str | None:
    """ArduPilot's copter.parm in the tree the binary was built in (build/sitl/bin/arducopter
    lies three levels below the root), looked for in every parent folder of the binary as given
    and as resolved through symbolic links; None if there is none."""
    seen = set()
    for start in (os.path.abspath(binary), os.path.realpath(binary)):
        d = os.path.dirname(start)
        while d not in seen:
            seen.add(d)
            cand = os.path.join(d, DEFAULTS_REL)
            if os.path.isfile(cand):
                return cand
            parent = os.path.dirname(d)
            if parent == d:
                break
            d = parent
    return None


def resolve_defaults(binary: str, given: str | None) -> str:
    """``--defaults FILE`` if given (it must be a readable file), else copter.parm found beside
    the binary's tree, else one line."""
    if given:
        if not os.path.isfile(given) or not os.access(given, os.R_OK):
            raise UserError(f"--defaults {given}: no such readable file (ArduPilot's "
                            f"{DEFAULTS_REL})")
        return os.path.abspath(given)
    found = find_defaults(binary)
    if found is None:
        raise UserError(f"no {DEFAULTS_REL} found in the folders above {binary} (the ArduPilot tree "
                        f"it was built in has it): give it with --defaults FILE")
    return found


def check_ports_free(instance: int) -> None:
    """The firmware's TCP and the backend's UDP port are free on 127.0.0.1, else one line (a
    SITL or a backend of another run still has them)."""
    for kind, port in ((socket.SOCK_STREAM, mavlink_port(instance)), (socket.SOCK_DGRAM, json_port(instance))):
        s = socket.socket(socket.AF_INET, kind)
        try:
            if kind == socket.SOCK_STREAM:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # as SITL binds it
            s.bind(("127.0.0.1", port))
        except OSError as exc:
            proto = "tcp" if kind == socket.SOCK_STREAM else "udp"
            raise UserError(f"{proto} port {port} is in use ({exc.strerror}): another ArduPilot SITL "
                            f"or physics backend runs with instance {instance}; stop it or choose "
                            f"another --instance") from None
        finally:
            s.close()


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the demo dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)
    except Exception:
        pass


def exit_words(rc: int) -> str:
    if rc < 0:
        try:
            return f"was killed by {signal.Signals(-rc).name} (exit code {rc})"
        except ValueError:
            pass
    return f"exited with code {rc}"


def last_line(path: str | None) -> str:
    """The last non-empty line of a log ('' without one)."""
    if not path:
        return ""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 8192))
            lines = [ln.strip() for ln in f.read().decode(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1] if lines else ""


class FirmwareProcess:
    """``BINARY --model JSON:127.0.0.1 --speedup N --defaults FILE -I I -w`` in ``workdir``,
    its standard output and error to ``log_path``; a context manager that always stops it (its
    whole process group: a wrapper script's children too). ``url`` is its MAVLink SERIAL0."""

    def __init__(self, binary: str, defaults: str, workdir: str, log_path: str, instance: int = 0,
                 speedup: float = 1.0):
        self.binary = binary
        self.instance = instance
        self.port = mavlink_port(instance)
        self.json_port = json_port(instance)
        self.url = f"tcp:127.0.0.1:{self.port}"
        self.workdir = workdir
        self.log_path = log_path
        self.cmd = [binary, "--model", "JSON:127.0.0.1", "--speedup", f"{speedup:g}", "--defaults",
                    defaults, "-I", str(instance), "-w"]
        self.proc: subprocess.Popen | None = None
        self._log = None

    def start(self) -> "FirmwareProcess":
        os.makedirs(self.workdir, exist_ok=True)
        self._log = open(self.log_path, "wb")
        try:
            # its own session: a Ctrl-C at the terminal reaches the companion alone, which lands
            # (the firmware must keep flying meanwhile) and then stops it
            self.proc = subprocess.Popen(self.cmd, cwd=self.workdir, stdout=self._log,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         start_new_session=True, preexec_fn=_die_with_parent)
        except OSError as exc:
            self._log.close()
            raise UserError(f"cannot start {self.binary}: {exc.strerror or exc} (is it an ArduCopter "
                            f"SITL binary?); {HOW_TO_GET}") from None
        return self

    def alive(self) -> bool:
        return self.proc is None or self.proc.poll() is None

    def last_line(self) -> str:
        return last_line(self.log_path)

    def death(self) -> str | None:
        """'BINARY exited with code N: its last line' once it has exited, else None."""
        if self.proc is None or self.proc.poll() is None:
            return None
        tail = self.last_line()
        return f"the firmware {self.binary} {exit_words(self.proc.returncode)}" + (f": {tail}" if tail else "")

    def check_alive(self, error: type[UserError] = UserError) -> None:
        d = self.death()
        if d is not None:
            raise error(d)

    def wait_serving(self, others=(), timeout_s: float = SERVE_WAIT_S) -> float:
        """Until its log says ``SERIAL0 on TCP port P``; one line (exit 2) if it exits first
        or says nothing of it within ``timeout_s``. ``others()`` is called meanwhile (the
        backend's own check). Returns the wall seconds taken."""
        t0 = time.monotonic()
        want = f"on TCP port {self.port}".encode()
        while True:
            try:
                with open(self.log_path, "rb") as f:
                    if want in f.read():
                        return time.monotonic() - t0
            except OSError:
                pass
            d = self.death()
            if d is not None:
                raise UserError(f"{d} (before it served MAVLink on tcp {self.port}): not an ArduCopter "
                                f"SITL build? {HOW_TO_GET}")
            for check in others:
                check()
            if time.monotonic() - t0 > timeout_s:
                tail = self.last_line()
                raise UserError(f"{self.binary} runs but did not say 'SERIAL0 on TCP port {self.port}' within "
                                f"{timeout_s:g} s (its last line: {tail or 'none'}; log {self.log_path}): "
                                f"not an ArduCopter SITL build? {HOW_TO_GET}")
            time.sleep(0.05)

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM to its process group, SIGKILL after ``timeout_s``; its exit code."""
        p = self.proc
        if p is None:
            return None
        if p.poll() is None:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(p.pid, sig)
                except OSError:
                    pass
                try:
                    p.wait(timeout=timeout_s)
                    break
                except subprocess.TimeoutExpired:
                    continue
        else:
            try:
                os.killpg(p.pid, signal.SIGKILL)     # what a wrapper script left behind
            except OSError:
                pass
        if self._log is not None:
            self._log.close()
            self._log = None
        return p.returncode

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def wait_backend_listening(backend, timeout_s: float = BACKEND_WAIT_S) -> None:
    """Until ``sim-vehicle --physics json`` (a :class:`~mavobs.companion.simproc.SimProcess`)
    says it listens; a dead backend is one line with its exit code and last line (its own
    error: a port in use, a bad option). Its kernels load or compile before it listens: the
    deadline counts only while its log grows no more."""
    t0 = time.monotonic()
    size = -1
    while True:
        backend.check_alive()
        try:
            with open(backend.log_path, "rb") as f:
                text = f.read()
        except OSError:
            text = b""
        if b"physics json: listening" in text:
            return
        if len(text) != size:
            size = len(text)
            t0 = time.monotonic()
        if time.monotonic() - t0 > timeout_s:
            raise UserError(f"sim-vehicle --physics json said nothing for {timeout_s:g} s and does not "
                            f"listen (its log: {backend.log_path})")
        time.sleep(0.05)


def run_session_against_firmware(opts, fw: FirmwareProcess, backend_args: list[str], backend_log: str,
                                 console=None, say=None, before_start=None, info: dict | None = None):
    """Fly ``opts`` (a SessionOptions; its url is replaced by the firmware's) against ``fw``
    with ``sim-vehicle --physics json BACKEND_ARGS`` as its physics: the backend first (it
    listens on the firmware's JSON port), then the firmware, the companion's kernels compiled
    meanwhile; once the firmware serves MAVLink on TCP the session connects and flies (the
    firmware boots only then, and needs about 40 s of its own time before it can arm: the
    session's arming wait says what it waits for). Both processes are always stopped (firmware
    first). ``info`` receives ``startup_s``, ``firmware_exit``, ``backend_exit``. Returns
    (session, result); a UserError raised after the session was built carries it as
    ``exc.session``; the firmware's death is named with its exit code and last line (exit 3)."""
    from mavobs.companion.session import Session
    from mavobs.companion.simproc import SimProcess
    from mavobs.mavlink.link import LinkError, open_link

    say = say or (lambda s: None)
    info = {} if info is None else info
    backend = SimProcess(["--physics", "json", "--json-port", str(fw.json_port), *backend_args],
                         log_path=backend_log, udp=False)
    opts.url = fw.url
    session = Session(opts, console=console)   # unknown names fail here, before anything starts
    if before_start is not None:
        before_start()
    link = None
    try:
        try:
            check_ports_free(fw.instance)
            t0 = time.monotonic()
            backend.start()
            failure: list[BaseException] = []

            def prepare():
                try:
                    session.prepare()
                except BaseException as exc:      # re-raised in the caller's thread
                    failure.append(exc)

            wait_backend_listening(backend)
            fw.start()
            # after the fork (prctl in the child is safe only without other threads)
            worker = threading.Thread(target=prepare, name="companion-kernels", daemon=True)
            worker.start()
            fw.wait_serving(others=(backend.check_alive,))
            while worker.is_alive():
                fw.check_alive()
                backend.check_alive()
                worker.join(0.1)
            if failure:
                raise failure[0]
            info["startup_s"] = time.monotonic() - t0
            say(f"the firmware serves MAVLink on {fw.url} ({info['startup_s']:.1f} s); it boots now and "
                "needs about 40 s of its own time (EKF3 aligned with a GPS origin, home set) before "
                "ArduCopter can arm: the companion waits for its pre-arm checks to pass")
            link = open_link(fw.url)
            session.link = link
            session.peer_alive = lambda: fw.alive() and backend.alive()
            try:
                result = session.run()
            except UserError:
                # the firmware or the backend died (whatever the session met first: a lost
                # link, an unanswered request): say that, exit 3 as for any autopilot that goes
                # away
                # (a lost link is often the firmware exiting: give it a moment to be seen so)
                try:
                    if fw.proc is not None:
                        fw.proc.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    pass
                fw.check_alive(LinkError)
                backend.check_alive(LinkError)
                raise
        finally:
            info["firmware_exit"] = fw.stop()
            info["backend_exit"] = backend.stop()
    except UserError as exc:
        exc.session = session
        raise
    finally:
        if link is not None:
            link.close()
    return session, result
