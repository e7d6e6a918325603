"""The golden replay regression: a short replay of a sim-recorded log written to a committed
CSV, compared with a tolerance, so any change in the numbers is made on purpose.

    python -m mavobs.replay.golden --check        # compare (exit 1 on a difference)
    python -m mavobs.replay.golden --regenerate   # rewrite tests/data/golden-replay.csv

The replay: the shipped sample mavobs/data/sim-guided-20hz.tlog (recorded by tests/data/record_sim.py), observers
GOLDEN_OBSERVERS on vehicle ekbf_smc, default inputs and mask, autopilot time 0..GOLDEN_TO_S.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import tempfile
from pathlib import Path

from mavobs.data import SAMPLE_TLOG

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
GOLDEN_LOG = SAMPLE_TLOG
GOLDEN_CSV = DATA / "golden-replay.csv"
GOLDEN_OBSERVERS = ("hgo", "smo", "iecon2006")
GOLDEN_TO_S = 12.0
RTOL = 1e-6
ATOL = 1e-8


def generate(path: str | Path) -> int:
    """Write the golden replay's CSV to ``path``; returns the number of rows."""
    from mavobs.model.params import load_vehicle
    from mavobs.replay import output
    from mavobs.replay.session import replay_file

    res = replay_file(GOLDEN_LOG, list(GOLDEN_OBSERVERS), load_vehicle("ekbf_smc"),
                      t_to=GOLDEN_TO_S, progress=False)
    return output.write_csv(path, [(GOLDEN_LOG.name, res.replay)])


def _close(a: str, b: str) -> bool:
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    if math.isnan(x) and math.isnan(y):
        return True
    return abs(x - y) <= ATOL + RTOL * abs(y)


def compare(new: str | Path, golden: str | Path = GOLDEN_CSV, limit: int = 10) -> list[str]:
    """Differences between two replay CSVs (header, row count, cells beyond the tolerance)."""
    with open(new, newline="") as f:
        a = list(csv.reader(f))
    with open(golden, newline="") as f:
        b = list(csv.reader(f))
    out = []
    if a[:1] != b[:1]:
        return [f"header differs: {a[:1]} vs {b[:1]}"]
    if len(a) != len(b):
        out.append(f"{len(a) - 1} rows, golden has {len(b) - 1}")
    head = b[0]
    for i, (ra, rb) in enumerate(zip(a[1:], b[1:]), start=1):
        for j, (x, y) in enumerate(zip(ra, rb)):
            if not _close(x, y):
                out.append(f"row {i} {head[j]}: {x} vs golden {y}")
                if len(out) >= limit:
                    return out
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mavobs.replay.golden", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--regenerate", action="store_true", help=f"rewrite {GOLDEN_CSV}")
    g.add_argument("--check", action="store_true", help="compare a fresh replay with it")
    args = p.parse_args(argv)
    if args.regenerate:
        n = generate(GOLDEN_CSV)
        print(f"wrote {GOLDEN_CSV} ({n} rows)")
        return 0
    with tempfile.TemporaryDirectory() as d:
        new = Path(d) / "replay.csv"
        generate(new)
        diffs = compare(new)
    print("\n".join(diffs) if diffs else f"golden replay matches {GOLDEN_CSV}")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
