"""What the companion prints: one-line events, the live status line, the summary table."""

from __future__ import annotations

import sys
import time

import math

import numpy as np

from mavobs.model import state as S


class Console:
    """Events as lines; the status line rewritten in place on a terminal (every
    ``status_every_s`` wall seconds as a plain line otherwise, or never when quiet)."""

    def __init__(self, stream=None, quiet: bool = False, status_every_s: float = 0.5):
        self.stream = stream or sys.stdout
        self.quiet = quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every = status_every_s if self.tty else max(status_every_s, 5.0)
        self._next = 0.0
        self._dirty = False
        self.events: list[str] = []

    def event(self, text: str) -> None:
        self.events.append(text)
        self._clear()
        self._write(f"mavobs: {text}\n")

    def _write(self, text: str) -> None:
        """Write and flush; a stream that has gone away (a closed pipe such as ``| head``, a
        hung-up terminal) is dropped for good rather than stopping the flight: the events are
        still kept in :attr:`events`, and the CSV log and tlog are unaffected."""
        if self.stream is None:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):
            self.stream = None

    def _clear(self) -> None:
        if self._dirty:
            self._write("\r\033[K")
            self._dirty = False

    def status(self, text_fn) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.every
        text = text_fn()
        if self.tty:
            self._write("\r\033[K" + text)
            self._dirty = True
        else:
            self._write(text + "\n")

    def done(self) -> None:
        self._clear()


class RateMeter:
    """Rate of events per second of *telemetry* time over a sliding window of samples."""

    def __init__(self, n: int = 50):
        self.t: list[float] = []
        self.n = n

    def add(self, t_s: float) -> None:
        self.t.append(t_s)
        if len(self.t) > self.n:
            del self.t[0]

    def hz(self) -> float:
        if len(self.t) < 2 or self.t[-1] <= self.t[0]:
            return float("nan")
        return (len(self.t) - 1) / (self.t[-1] - self.t[0])


def status_text(loop, meas_rate: RateMeter, sp_rate: RateMeter, phase: str) -> str:
    m, est = loop.last_meas, loop.est
    t = f"t={m.t_us * 1e-6:7.2f}s" if m is not None else "t=   -   "
    hz = meas_rate.hz()
    parts = [t, phase, f"obs {hz:5.1f} Hz" if math.isfinite(hz) else "obs     - Hz"]
    if est is not None and m is not None and np.all(np.isfinite(m.values[S.VEL])):
        ev = float(np.linalg.norm(est.x[S.VEL] - m.values[S.VEL]))
        parts.append(f"|v^-v_ap| {ev:5.3f} m/s")
    if loop.controlling and loop.last_sp is not None:
        sp = loop.last_sp
        att = np.degrees(sp.att_model_rad)
        sph = sp_rate.hz()
        parts.append(f"sp {f'{sph:4.1f}' if math.isfinite(sph) else '   -'} Hz r/p/y {att[0]:5.1f} {att[1]:5.1f} {att[2]:6.1f} deg "
                     f"thr {sp.thrust_norm:.3f}")
        if loop.last_ref is not None:
            e = float(np.linalg.norm(m.values[S.POS] - loop.last_ref.pos_m))
            parts.append(f"|e_pos| {e:5.3f} m")
    return "  ".join(parts)


def fmt(v, width=8, prec=4) -> str:
    if v is None or not np.isfinite(v):
        return "-".rjust(width)
    return f"{v:{width}.{prec}f}"


def summary_table(title: str, rows: list[tuple[str, str]]) -> str:
    w = max(len(k) for k, _ in rows) if rows else 0
    lines = [title, "-" * len(title)]
    lines += [f"  {k.ljust(w)}  {v}" for k, v in rows]
    return "\n".join(lines)


def per_state_line(values: np.ndarray, idx) -> str:
    return "  ".join(f"{S.STATE_NAMES[i]} {fmt(values[i], 0, 4).strip()}" for i in idx)
