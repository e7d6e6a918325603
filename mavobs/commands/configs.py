"""``mavobs configs``: the configs shipped inside the package (vehicles, observers, controllers,
missions, experiments), listed, printed, or copied out to be edited and passed back by path.

    mavobs configs                          # every kind and name
    mavobs configs observers                # the names of one kind
    mavobs configs show observers/hgo       # print the TOML
    mavobs configs copy observers/hgo       # write ./hgo.toml (then: --observer-config hgo.toml)
    mavobs configs copy vehicles/ekbf_smc my_quad.toml
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from mavobs import config as _config
from mavobs.errors import UserError

ACTIONS = ("list", "show", "copy", "path")

DESCRIPTION = """\
The configs shipped with mavobs. Every option that takes a config (--vehicle, --observer-config,
--gains, --mission waypoints:NAME, experiment --config) accepts a shipped NAME or a path to your
own TOML file: copy a shipped one, edit it, pass its path.

examples:
  mavobs configs
  mavobs configs show controllers/smc_flight
  mavobs configs copy vehicles/ekbf_smc my_quad.toml && sim-vehicle --vehicle my_quad.toml
"""


def add_parser(sub) -> None:
    import argparse
    p = sub.add_parser("configs", help="list, show or copy the shipped configs",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("args", nargs="*", metavar="ARG",
                   help="nothing or KIND: list; show KIND/NAME; copy KIND/NAME [DEST]; path: "
                   f"the folder they live in. Kinds: {', '.join(_config.KINDS)}")
    p.add_argument("--force", action="store_true", help="copy: overwrite DEST if it exists")
    p.add_argument("--json", action="store_true", help="list: print {kind: [names]} as JSON")
    p.set_defaults(func=run)


def _kind(text: str) -> str:
    if text not in _config.KINDS:
        raise UserError(f"unknown config kind '{text}': choose one of {', '.join(_config.KINDS)}")
    return text


def _named(text: str) -> Path:
    """The shipped file named ``KIND/NAME`` (``.toml`` optional)."""
    kind, sep, name = text.partition("/")
    if not sep or not name:
        raise UserError(f"'{text}': name a shipped config as KIND/NAME, e.g. observers/hgo "
                        "(`mavobs configs` lists them)")
    kind = _kind(kind)
    name = name.removesuffix(".toml")
    path = _config.CONFIG_DIR / kind / f"{name}.toml"
    if "/" in name or not path.is_file():
        names = ", ".join(_config.available(kind))
        raise UserError(f"no shipped {kind[:-1]} '{name}': choose one of {names}")
    return path


def _list(kinds: tuple[str, ...], as_json: bool) -> int:
    table = {k: _config.available(k) for k in kinds}
    if as_json:
        print(json.dumps(table, indent=2))
        return 0
    width = max(len(k) for k in kinds)
    for k, names in table.items():
        print(f"{k:<{width}}  {', '.join(names)}")
    if len(kinds) > 1:
        print(f"\n(in {_config.CONFIG_DIR}; `mavobs configs copy KIND/NAME` writes one out to edit)")
    return 0


def _copy(src: Path, dest_text: str | None, force: bool) -> int:
    dest = Path(dest_text) if dest_text else Path(src.name)
    if dest.is_dir():
        dest = dest / src.name
    if dest.exists() and not force:
        raise UserError(f"{dest}: exists; choose another name or add --force")
    try:
        shutil.copyfile(src, dest)
    except OSError as exc:
        raise UserError(f"cannot write {dest}: {exc.strerror or exc}") from None
    print(f"wrote {dest} (a copy of {src.parent.name}/{src.name}): edit it and pass its path")
    return 0


def run(args) -> int:
    words = list(args.args)
    action = words.pop(0) if words and words[0] in ACTIONS else "list"
    if action == "list":
        if len(words) > 1:
            raise UserError("configs: list takes at most one KIND")
        kinds = (_kind(words[0]),) if words else _config.KINDS
        return _list(kinds, args.json)
    if action == "path":
        if words:
            raise UserError("configs path takes no argument")
        print(_config.CONFIG_DIR)
        return 0
    if not words:
        raise UserError(f"configs {action}: name a config as KIND/NAME, e.g. observers/hgo")
    src = _named(words[0])
    if action == "show":
        if len(words) > 1:
            raise UserError("configs show takes one KIND/NAME")
        sys.stdout.write(src.read_text())
        return 0
    if len(words) > 2:
        raise UserError("configs copy takes KIND/NAME and at most one DEST")
    return _copy(src, words[1] if len(words) > 1 else None, args.force)
