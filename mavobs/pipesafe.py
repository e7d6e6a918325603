"""Standard streams whose reader may go away (``mavobs run | head``, ``sim-vehicle | head``):
used by both command lines so that a closed pipe never changes what a command does."""

from __future__ import annotations

import contextlib
import errno
import os
import sys


#: errors of a stream whose reader is gone: a closed pipe, a terminal hung up (its pty master
#: closed: an ssh session dropped while SIGHUP was ignored, as under nohup)
_GONE = (errno.EPIPE, errno.EIO)


class PipeSafe:
    """A text stream whose reader may go away (``mavobs run | head``, ``sim-vehicle | head``):
    the first broken pipe points the descriptor at /dev/null and everything after is dropped,
    so the command goes on (a flight is never cut short, its logs and plots are written) and
    exits with its own code."""

    def __init__(self, stream):
        self._s = stream
        self.broken = False

    def _break(self) -> None:
        self.broken = True
        try:
            fd = self._s.fileno()
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, fd)         # what is still buffered goes there, at exit too
            os.close(null)
        except (OSError, ValueError, AttributeError):
            pass

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._s.write(text)
            except OSError as exc:
                if not (isinstance(exc, BrokenPipeError) or exc.errno in _GONE):
                    raise
                self._break()
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._s.flush()
            except OSError as exc:
                if not (isinstance(exc, BrokenPipeError) or exc.errno in _GONE):
                    raise
                self._break()

    def __getattr__(self, name):
        if name == "_s":              # a copy made without __init__ (pickle): no recursion
            raise AttributeError(name)
        return getattr(self._s, name)


@contextlib.contextmanager
def protected():
    """``with protected(): return main(argv)``: a command line's whole run with both streams
    wrapped, restored after (tests call main() in-process)."""
    saved = install()
    try:
        yield
    finally:
        restore(saved)


def install() -> tuple:
    """Wrap sys.stdout and sys.stderr (once); returns the originals for :func:`restore`."""
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _wrap(out), _wrap(err)
    return out, err


def _wrap(stream):
    # None: started with the descriptor closed (`>&-`, some launchers); print() then writes
    # nothing, as it should
    return stream if stream is None or isinstance(stream, PipeSafe) else PipeSafe(stream)


def restore(saved: tuple) -> None:
    sys.stdout, sys.stderr = saved
