"""The claims table shared by the four experiments: one row per claim of a paper, in the
paper's words, our measured number, and whether it holds; rows that are not claims of the
paper (extensions, diagnostics) in a second "beyond the paper" table that does not count.

Printed as a text table or as JSON: one object per row with the keys of :class:`Claim`
(``experiment``, ``key``, ``claim``, ``quote``, ``where``, ``paper``, ``measured``, ``holds``,
``reading``, ``envelope``, ``ci95``, ``condition``, ``why``, ``beyond``)."""

from __future__ import annotations

import dataclasses
import json
import re
import textwrap
from dataclasses import asdict, dataclass, field
from typing import Any

#: the three kinds of reason a claim of the paper does not hold (``Claim.why`` starts with one)
WHY_KINDS = ("the paper's omission", "a contradiction in the paper", "our deviation")


@dataclass(frozen=True)
class Claim:
    """One row.

    ``claim``: the claim in one line (ours); ``quote``: the paper's own words; ``where``: its
    figure, table, section or equation ("Fig. 2", "Table 3", "Sec. 4, eq. (24)"); ``paper``:
    the paper's number where it prints one, else how we test its words; ``measured``: our
    number in words; ``holds``. ``reading``: {name: value} of the declared readings
    (numbers the paper does not print) this row depends on, or None; ``envelope``: None or
    {"text": ..., "ranges": {name: {"grid", "holds", "fails"}}} (the range of each reading
    over which the row holds, from :mod:`mavobs.experiments.envelope`); ``ci95``: None or
    [lo, hi], the 95 % interval of the measured number over seeds; ``condition``: the run
    in words (duration, noise, seeds); ``why``: for a row that does not hold, one line that
    starts with one of :data:`WHY_KINDS`; ``beyond``: True for a row that is not a claim of
    the paper (it goes in the "beyond the paper" table and does not count); ``key``: a stable
    id of the row across runs (the envelope matches rows by it).

    A claim that cannot be measured because a part is missing is ``holds=False`` with
    ``measured`` starting ``blocked:``."""

    experiment: str
    claim: str
    paper: str
    measured: str
    holds: bool
    key: str = ""
    quote: str = ""
    where: str = ""
    reading: dict | None = None
    envelope: dict | None = None
    ci95: list | None = None
    condition: str = ""
    why: str = ""
    beyond: bool = False

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def slug(text: str) -> str:
    """A key from a claim's text: lower case words joined by '-' (numbers kept)."""
    return "-".join(re.findall(r"[a-z0-9]+", text.lower()))[:60]


@dataclass
class Outcome:
    """What one experiment's ``run`` returns: its claims, extra text tables (e.g. paper 4's
    Table 3 beside ours), named numeric results for tests, and the runs for plotting."""

    experiment: str
    claims: list[Claim] = field(default_factory=list)
    tables: list[str] = field(default_factory=list)
    numbers: dict[str, Any] = field(default_factory=dict)
    runs: dict[str, Any] = field(default_factory=dict)

    def add(self, claim: str, paper: str, measured: str, holds: bool, **kw) -> Claim:
        """A claim of the paper; ``kw``: the other fields of :class:`Claim` (``key``,
        ``quote``, ``where``, ``reading``, ``ci95``, ``condition``, ``why``)."""
        taken = {o.key for o in self.claims}
        if "key" not in kw:
            base = key = slug(claim)
            i = 2
            while key in taken:
                key, i = f"{base}-{i}", i + 1
            kw["key"] = key
        elif kw["key"] in taken:
            raise ValueError(f"{self.experiment}: two rows with the key '{kw['key']}'")
        if kw.get("ci95") is not None:
            kw["ci95"] = [float(v) for v in kw["ci95"]]
        c = Claim(self.experiment, claim, paper, measured, bool(holds), **kw)
        self.claims.append(c)
        return c

    def beyond(self, claim: str, paper: str, measured: str, holds: bool, **kw) -> Claim:
        """A row that is not a claim of the paper (an extension or a diagnostic)."""
        return self.add(claim, paper, measured, holds, beyond=True, **kw)

    def blocked(self, claim: str, paper: str, why: str, **kw) -> Claim:
        kw.setdefault("why", f"our deviation: {why}")
        return self.add(claim, paper, f"blocked: {why}", False, **kw)

    def paper_claims(self) -> list[Claim]:
        return [c for c in self.claims if not c.beyond]

    def extra_rows(self) -> list[Claim]:
        return [c for c in self.claims if c.beyond]

    def with_envelopes(self, envelopes: dict[str, dict]) -> None:
        """Attach ``envelopes`` (key -> envelope) to the rows with those keys."""
        self.claims = [dataclasses.replace(c, envelope=envelopes[c.key]) if c.key in envelopes
                       else c for c in self.claims]

    def summary(self) -> str:
        """"h/n claims of the paper hold" (and the beyond-the-paper rows, not counted)."""
        own = self.paper_claims()
        s = f"{sum(c.holds for c in own)}/{len(own)} claims of the paper hold"
        extra = self.extra_rows()
        if extra:
            s += f" ({len(extra)} rows beyond the paper, not counted)"
        return s


def yes_no(b: bool) -> str:
    return "yes" if b else "NO"


def _fmt_reading(reading: dict | None) -> str:
    if not reading:
        return ""
    return ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                     for k, v in reading.items())


def format_table(claims: list[Claim], widths=(44, 30, 44), details: bool = True) -> str:
    """A plain-text table: claim | paper | measured | holds, wrapped to ``widths``; with
    ``details`` each row is followed by its quote and where, reading, 95 % interval, envelope
    and why, indented."""
    head = ("claim", "paper", "measured", "holds")
    lines = []
    total = sum(widths) + 3 * len(widths) + 3

    def emit(cells):
        wrapped = [textwrap.wrap(c, w) or [""] for c, w in zip(cells[:3], widths)]
        n = max(len(w) for w in wrapped)
        for i in range(n):
            parts = [(w[i] if i < len(w) else "").ljust(wd) for w, wd in zip(wrapped, widths)]
            last = cells[3] if i == 0 else ""
            lines.append(" | ".join(parts + [last]).rstrip())

    def detail(label: str, text: str):
        if text:
            lines.extend(textwrap.wrap(f"{label}: {text}", total, initial_indent="    ",
                                       subsequent_indent="      "))

    emit(head)
    lines.append("-+-".join("-" * w for w in widths) + "-+------")
    for c in claims:
        emit((c.claim, c.paper, c.measured, yes_no(c.holds)))
        if not details:
            continue
        if c.quote:
            detail("paper", f'"{c.quote}"' + (f" ({c.where})" if c.where else ""))
        elif c.where:
            detail("where", c.where)
        detail("condition", c.condition)
        detail("reading", _fmt_reading(c.reading))
        if c.ci95 is not None:
            detail("95 % interval", f"[{c.ci95[0]:.4g}, {c.ci95[1]:.4g}]")
        if c.envelope:
            detail("envelope", c.envelope.get("text", ""))
        if not c.holds:
            detail("why", c.why)
    return "\n".join(lines)


def _jsonable(v):
    if isinstance(v, float) and v != v:
        return None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def to_json(claims: list[Claim]) -> str:
    return json.dumps([_jsonable(c.as_dict()) for c in claims], indent=2)
