"""The wall clock a session's parts read: one object, so a test can give them a fake one."""

from __future__ import annotations

import time


class Clock:
    """Monotonic wall time in seconds (``time.monotonic`` unless ``now`` is given)."""

    def __init__(self, now=time.monotonic):
        self._now = now

    def now_s(self) -> float:
        """Seconds on a monotonic clock (arbitrary origin)."""
        return self._now()


class FakeClock(Clock):
    """A clock that moves only when told (:meth:`advance`), for tests."""

    def __init__(self, t0_s: float = 0.0):
        super().__init__(lambda: self.t_s)
        self.t_s = float(t0_s)

    def advance(self, dt_s: float) -> None:
        self.t_s += float(dt_s)
