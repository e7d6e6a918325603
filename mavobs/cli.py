"""``mavobs`` command line: argument parsing only. Each sub-command lives in
``mavobs/commands/<name>.py`` with ``add_parser(subparsers)`` and ``run(args) -> int``;
``main(argv)`` is called directly by the tests."""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys

from mavobs import __version__
from mavobs.errors import UserError

#: sub-command name -> module under mavobs.commands
COMMANDS = {
    "run": "run",
    "demo": "demo",
    "replay": "replay",
    "experiment": "experiment",
    "tune": "tune",
    "bench": "bench",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mavobs",
        description="Nonlinear state observers and controllers for quadrotors, beside a "
        "MAVLink autopilot (ArduPilot, PX4) or the sim_vehicle emulator.",
    )
    parser.add_argument("--version", action="version", version=f"mavobs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        try:
            mod = importlib.import_module(f"mavobs.commands.{modname}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mavobs.commands.{modname}":
                raise
            continue  # command not built yet
        mod.add_parser(sub)
    return parser


class PipeSafe:
    """A text stream whose reader may go away (``mavobs run | head``): the first broken pipe
    points the descriptor at /dev/null and everything after is dropped, so the command goes on
    (a flight is never cut short, its logs and plots are written) and exits with its own code."""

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
                if not (isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE):
                    raise
                self._break()
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._s.flush()
            except OSError as exc:
                if not (isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE):
                    raise
                self._break()

    def __getattr__(self, name):
        if name == "_s":              # a copy made without __init__ (pickle): no recursion
            raise AttributeError(name)
        return getattr(self._s, name)


def main(argv: list[str] | None = None) -> int:
    out, err = sys.stdout, sys.stderr
    sys.stdout = out if isinstance(out, PipeSafe) else PipeSafe(out)
    sys.stderr = err if isinstance(err, PipeSafe) else PipeSafe(err)
    try:
        return _main(argv)
    finally:
        sys.stdout, sys.stderr = out, err


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None) or not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"mavobs: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("mavobs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:      # a stream PipeSafe does not cover (one opened elsewhere)
        return 0


if __name__ == "__main__":
    sys.exit(main())
