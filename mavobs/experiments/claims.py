"""The claims table shared by the four experiments: one row per claim of a paper, our measured
number, and whether it holds. Printed as a text table or as JSON (keys experiment, claim,
paper, measured, holds)."""

from __future__ import annotations

import json
import textwrap
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class Claim:
    """One row. ``paper`` is what the paper states (or the threshold we test it with);
    ``measured`` our number in words; ``holds`` True/False. A claim that cannot be measured
    because a part is missing is ``holds=False`` with ``measured`` starting ``blocked:``."""

    experiment: str
    claim: str
    paper: str
    measured: str
    holds: bool

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Outcome:
    """What one experiment's ``run`` returns: its claims, extra text tables (e.g. paper 4's
    Table 3 beside ours), named numeric results for tests, and the runs for plotting."""

    experiment: str
    claims: list[Claim] = field(default_factory=list)
    tables: list[str] = field(default_factory=list)
    numbers: dict[str, Any] = field(default_factory=dict)
    runs: dict[str, Any] = field(default_factory=dict)

    def add(self, claim: str, paper: str, measured: str, holds: bool) -> Claim:
        c = Claim(self.experiment, claim, paper, measured, bool(holds))
        self.claims.append(c)
        return c

    def blocked(self, claim: str, paper: str, why: str) -> Claim:
        return self.add(claim, paper, f"blocked: {why}", False)


def yes_no(b: bool) -> str:
    return "yes" if b else "NO"


def format_table(claims: list[Claim], widths=(44, 30, 44)) -> str:
    """A plain-text table: claim | paper | measured | holds, wrapped to ``widths``."""
    head = ("claim", "paper", "measured", "holds")
    lines = []

    def emit(cells):
        wrapped = [textwrap.wrap(c, w) or [""] for c, w in zip(cells[:3], widths)]
        n = max(len(w) for w in wrapped)
        for i in range(n):
            parts = [(w[i] if i < len(w) else "").ljust(wd) for w, wd in zip(wrapped, widths)]
            last = cells[3] if i == 0 else ""
            lines.append(" | ".join(parts + [last]).rstrip())

    emit(head)
    lines.append("-+-".join("-" * w for w in widths) + "-+------")
    for c in claims:
        emit((c.claim, c.paper, c.measured, yes_no(c.holds)))
    return "\n".join(lines)


def to_json(claims: list[Claim]) -> str:
    return json.dumps([c.as_dict() for c in claims], indent=2)
