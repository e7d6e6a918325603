"""Benchmark groups (``mavobs bench GROUP``); :func:`check_range` validates their numeric flags."""

from __future__ import annotations

import math

from mavobs.errors import UserError


def check_range(flag: str, value, lo: float, hi: float, unit: str = "", lo_open: bool = False):
    """``value`` if it is a finite number in [lo, hi] ((lo, hi] with ``lo_open``), else one
    :class:`UserError` line naming the flag and the range. None passes (an unset option)."""
    if value is None:
        return None
    ok = math.isfinite(value) and (lo < value if lo_open else lo <= value) and value <= hi
    if not ok:
        u = f" {unit}" if unit else ""
        low = f"> {_fmt(lo)}" if lo_open else f">= {_fmt(lo)}"
        raise UserError(f"{flag} {_fmt(value)}: choose a number {low} and <= {_fmt(hi)}{u}")
    return value


def _fmt(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"
