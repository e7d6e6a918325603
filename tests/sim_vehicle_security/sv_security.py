"""Parsing what sim-vehicle prints at exit."""


def stats_of(out: str) -> dict:
    """The ``stats k=v ...`` line sim-vehicle prints at exit, as ints (t= dropped)."""
    line = out.split("stats ", 1)[1].splitlines()[0]
    return {k: int(v) for k, v in (kv.split("=") for kv in line.split()) if k != "t"}


def fault_counts(out: str, direction: str = "out") -> dict:
    line = next(ln for ln in out.splitlines() if f"faults {direction} " in ln)
    return {k: int(v) for k, v in (kv.split("=") for kv in line.split(": ", 2)[-1].split())}
