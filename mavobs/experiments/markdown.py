"""The claim rows as a Markdown document: per experiment, the claims that hold / the claims,
then every row of the paper with its quote, figure, pass mark, our number, readings,
condition, 95 % interval, envelope and why, then the rows beyond the paper in one table.

``mavobs experiment NAME --markdown`` prints it for a run; ``python -m
mavobs.experiments.markdown ROWS.json...`` renders rows saved by ``--json`` (several runs, e.g.
one ``--envelope`` run per paper, joined in the order given)."""

from __future__ import annotations

import json
import sys

from mavobs.errors import UserError


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _reading(rd) -> str:
    if not rd:
        return ""
    return ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                     for k, v in rd.items())


def _row(r: dict) -> list[str]:
    mark = "holds" if r["holds"] else "does not hold"
    out = [f"### {r['claim']} — {mark}", ""]
    if r.get("quote"):
        out.append(f"> {r['quote']}" + (f" ({r['where']})" if r.get("where") else ""))
        out.append("")
    items = [("pass mark", r.get("paper")), ("measured", r.get("measured")),
             ("readings", _reading(r.get("reading"))), ("condition", r.get("condition")),
             ("95 % interval", None if r.get("ci95") is None
              else "[" + ", ".join(f"{v:.4g}" for v in r["ci95"]) + "]"),
             ("envelope", (r.get("envelope") or {}).get("text")),
             ("why", r.get("why"))]
    out += [f"- **{k}**: " + str(v).replace("\n", " ") for k, v in items if v]
    return out + [""]


def render(rows: list[dict], titles: dict[str, str] | None = None) -> str:
    """The document of ``rows`` (dicts as ``--json`` prints them), experiments in the order
    they first appear; ``titles`` {experiment: one-line description}."""
    titles = titles or {}
    names = list(dict.fromkeys(r["experiment"] for r in rows))
    out = []
    for n in names:
        mine = [r for r in rows if r["experiment"] == n]
        paper = [r for r in mine if not r.get("beyond")]
        beyond = [r for r in mine if r.get("beyond")]
        held = sum(bool(r["holds"]) for r in paper)
        out += [f"## {n}" + (f": {titles[n]}" if n in titles else ""), "",
                f"{held}/{len(paper)} claims of the paper hold"
                + (f" ({len(beyond)} rows beyond the paper, not counted)." if beyond else "."), ""]
        for r in paper:
            out += _row(r)
        if beyond:
            out += ["#### Beyond the paper (not counted)", "",
                    "| row | measured | holds |", "|---|---|---|"]
            out += [f"| {_cell(r['claim'])} | {_cell(r['measured'])} | "
                    f"{'yes' if r['holds'] else 'no'} |" for r in beyond]
            out.append("")
    return "\n".join(out).rstrip() + "\n"


def load_rows(paths: list[str]) -> list[dict]:
    """The rows of the ``--json`` files ``paths``, joined; a file that is not such a list is
    one :class:`UserError`."""
    rows: list[dict] = []
    for p in paths:
        try:
            with open(p, encoding="utf-8") as f:
                doc = json.load(f)
        except OSError as exc:
            raise UserError(f"{p}: cannot read ({exc.strerror})") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise UserError(f"{p}: not the JSON of `mavobs experiment --json` ({exc})") from None
        if not isinstance(doc, list) or not all(
                isinstance(r, dict) and {"experiment", "claim", "holds"} <= r.keys() for r in doc):
            raise UserError(f"{p}: not the rows of `mavobs experiment --json` (a list of "
                            "objects with experiment, claim, holds)")
        rows += doc
    return rows


def main(argv: list[str] | None = None) -> int:
    from mavobs.experiments import EXPERIMENTS

    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: python -m mavobs.experiments.markdown ROWS.json... "
              "(rows printed by `mavobs experiment NAME --json`)")
        return 0 if argv else 2
    try:
        print(render(load_rows(argv), EXPERIMENTS), end="")
    except UserError as exc:
        print(f"mavobs: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
