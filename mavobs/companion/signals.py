"""Signals a session handles as Ctrl-C (SIGTERM, SIGHUP), and the take-over it stops on."""

from __future__ import annotations


class Terminated(KeyboardInterrupt):
    """SIGTERM (kill, timeout, systemd stop) or SIGHUP (the terminal or ssh session closed):
    handled as Ctrl-C is (land, disarm, restore the parameters), exit code 128 + the signal
    number, as a shell reports it. Raised by the handler :func:`terminate_as_interrupt`
    installs."""

    def __init__(self, signum: int = 15):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        import signal
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class TakenOver(Exception):
    """Someone else took the vehicle over while we fly it (the autopilot's HEARTBEAT left our
    mode, or reports it disarmed, and not by our command)."""


def terminate_as_interrupt():
    """Context manager: SIGTERM and SIGHUP raise :class:`Terminated` in the main thread while
    inside (the previous handlers are put back on exit; a no-op outside the main thread). On
    SIGHUP the terminal is gone, so standard output and error, when they were a terminal,
    are pointed at /dev/null first: the landing must not fail on a write to it."""
    import contextlib
    import os
    import signal
    import stat
    import threading

    @contextlib.contextmanager
    def cm():
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, frame):
            if signum == signal.SIGHUP:
                _detach_from_terminal()
            if hasattr(signal, "SIGHUP"):
                # a dropped ssh session can hang us up twice (bash passes it on, the kernel
                # sends its own): only a real second Ctrl-C may abandon the landing
                signal.signal(signal.SIGHUP, signal.SIG_IGN)
            raise Terminated(signum)
        sigs = [signal.SIGTERM]
        # (under nohup, SIGHUP is ignored on purpose: leave it so)
        if hasattr(signal, "SIGHUP") and signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
            sigs.append(signal.SIGHUP)
        old = {s: signal.signal(s, handler) for s in sigs}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def _detach_from_terminal():
        try:
            null = os.open(os.devnull, os.O_WRONLY)
        except OSError:
            return
        for fd in (1, 2):
            try:
                # a terminal (a hung-up pty no longer answers isatty) is a character device;
                # files and pipes (nohup, a log, journald) are kept
                if stat.S_ISCHR(os.fstat(fd).st_mode):
                    os.dup2(null, fd)
            except OSError:
                pass
        os.close(null)
    return cm()
