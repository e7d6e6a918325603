"""``mavobs`` command line: argument parsing only. Each sub-command lives in
``mavobs/commands/<name>.py`` with ``add_parser(subparsers)`` and ``run(args) -> int``;
``main(argv)`` is called directly by the tests."""

from __future__ import annotations

import argparse
import importlib
import sys

from mavobs import __version__
from mavobs.errors import UserError
from mavobs import pipesafe

#: sub-command name -> module under mavobs.commands
COMMANDS = {
    "run": "run",
    "demo": "demo",
    "replay": "replay",
    "experiment": "experiment",
    "tune": "tune",
    "sweep": "sweep",
    "bench": "bench",
    "configs": "configs",
}


def _command_of(argv: list[str]) -> str | None:
    """The sub-command ``argv`` names (its first word that is not an option), or None."""
    for a in argv:
        if not a.startswith("-"):
            return a if a in COMMANDS else None
    return None


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole parser, or with ``only`` the parser of that one sub-command: each command's
    module (and what it imports) is loaded only when needed, so ``mavobs replay`` does not
    import the flight, demo, tuning and benchmark modules (start-up counts in a short replay)."""
    parser = argparse.ArgumentParser(
        prog="mavobs",
        description="Nonlinear state observers and controllers for quadrotors, beside a "
        "MAVLink autopilot (ArduPilot, PX4) or the sim_vehicle emulator.",
    )
    parser.add_argument("--version", action="version", version=f"mavobs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        if only is not None and name != only:
            continue
        try:
            mod = importlib.import_module(f"mavobs.commands.{modname}")
        except ModuleNotFoundError as exc:
            if exc.name != f"mavobs.commands.{modname}":
                raise
            continue  # command not built yet
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    with pipesafe.protected():      # a reader that goes away (| head) drops output, not the run
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    parser = build_parser(_command_of(sys.argv[1:] if argv is None else argv))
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
