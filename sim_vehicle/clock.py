"""Time: real time (optionally sped up) or lock-step, per docs/lockstep.md.

Simulated time is integer microseconds from boot. The wall clock is read here only (and for
link-health timeouts), never by the physics or the autopilot.
"""

from __future__ import annotations

import time


class RealTime:
    """Simulated time tracks the wall clock times ``speedup``. If the simulation falls more
    than 0.5 s (wall) behind, the origin is moved instead of bursting to catch up."""

    lockstep = False

    def __init__(self, speedup: float = 1.0):
        if not speedup > 0:
            raise ValueError("speedup must be > 0")
        self.speedup = float(speedup)
        self.wall0 = None
        self.t0 = 0

    def start(self, t_us: int) -> None:
        self.wall0 = time.monotonic()
        self.t0 = t_us

    def wall_deadline(self, t_us: int) -> float:
        return self.wall0 + (t_us - self.t0) * 1e-6 / self.speedup

    def sim_now_us(self) -> int:
        return self.t0 + int((time.monotonic() - self.wall0) * 1e6 * self.speedup)

    def check_behind(self, t_us: int) -> None:
        if time.monotonic() - self.wall_deadline(t_us) > 0.5:
            self.start(t_us)


class Lockstep:
    """Lock-step peer tracking (docs/lockstep.md rules 2-4).

    A peer becomes the lock-step peer when it sends SET_ATTITUDE_TARGET or
    SET_POSITION_TARGET_LOCAL_NED; its period P is the difference of its last two setpoints'
    time_boot_ms, clamped to [1, 1000] ms (20 ms until two have arrived). After a telemetry
    frame carrying ATTITUDE whose time_boot_ms >= t_last + P, the simulation waits (wall
    clock, ``timeout_s``) for a setpoint from that peer with time_boot_ms >= the frame's.
    On timeout the peer is dropped until it sends a setpoint again.

    ``lossy`` (output link faults on): P is the shortest of the last PERIOD_WINDOW intervals
    and of the 20 ms default, instead of the last interval. A lost or overtaken frame makes
    one interval twice the peer's period; taken as P, the sim did not wait on the next frame
    the peer answered, and that answer was applied at whatever simulated time the sim had
    reached when it arrived (a wall-clock race: 36 ms late on average idle, up to 380 ms at
    load average 3.6). A rule-3b step (P too short: the peer is slower than estimated) forgets
    the intervals and the default."""

    lockstep = True
    DEFAULT_PERIOD_MS = 20
    #: intervals kept for the lossy period estimate: all of them longer than the period (a
    #: frame lost or overtaken each time) has probability ~0.34**16 at 20 % loss + 50 ms jitter
    PERIOD_WINDOW = 16

    def __init__(self, timeout_s: float = 1.0, lossy: bool = False):
        self.timeout_s = float(timeout_s)
        self.lossy = bool(lossy)
        self.peer = None
        self.sp_ms: list[int] = []
        self.intervals_ms: list[int] = []   # lossy: the last PERIOD_WINDOW setpoint intervals
        self.default_refuted = False        # lossy: a rule-3b step showed the peer is slower
        self.waiting_ms: int | None = None
        self.waits = 0
        self.timeouts = 0
        self.repeats = 0          # setpoints repeating the last one's time (rule 3a)
        self.steps = 0            # waits moved on to the next frame (rule 3b)
        self.step_next = False

    def start(self, t_us: int) -> None:
        pass

    def period_ms(self) -> int:
        if self.lossy:
            cands = self.intervals_ms if self.default_refuted else [*self.intervals_ms, self.DEFAULT_PERIOD_MS]
            if not cands:
                return self.DEFAULT_PERIOD_MS
            return min(max(min(cands), 1), 1000)
        if len(self.sp_ms) < 2:
            return self.DEFAULT_PERIOD_MS
        return min(max(self.sp_ms[-1] - self.sp_ms[-2], 1), 1000)

    def on_setpoint(self, peer, time_boot_ms: int) -> None:
        if peer != self.peer:
            self.peer = peer
            self.sp_ms = []
            self.intervals_ms = []
            self.default_refuted = False
        t = int(time_boot_ms)
        # a repeated answer (a duplicated packet, or the peer re-sending its answer on a
        # re-sent frame) or a late one says nothing of the period: with it counted, two equal
        # times made P = 1 ms and the next frame, which the peer does not answer, a stall
        if not self.sp_ms or t > self.sp_ms[-1]:
            if self.sp_ms:
                self.intervals_ms.append(t - self.sp_ms[-1])
                del self.intervals_ms[:-self.PERIOD_WINDOW]
            self.sp_ms.append(t)
            del self.sp_ms[:-2]
        elif t == self.sp_ms[-1]:
            self.repeats += 1
        if self.waiting_ms is not None and time_boot_ms >= self.waiting_ms:
            self.waiting_ms = None

    def frame_sent(self, frame_ms: int) -> bool:
        """After a frame with ATTITUDE: True if the simulation must now wait for an answer."""
        if self.peer is None or not self.sp_ms:
            return False
        if self.step_next or frame_ms >= self.sp_ms[-1] + self.period_ms():
            self.step_next = False
            self.waiting_ms = frame_ms
            self.waits += 1
            return True
        return False

    def step_to_next_frame(self) -> None:
        """Rule 3b: the peer is alive but not due at the awaited frame (P, estimated from its
        last two setpoints, is shorter than its real period: control start, after a gap):
        stop waiting here and wait on the next frame instead."""
        self.waiting_ms = None
        self.step_next = True
        self.steps += 1
        self.intervals_ms = []      # the shortest interval seen is shorter than the peer's period
        self.default_refuted = True

    @property
    def waiting(self) -> bool:
        return self.waiting_ms is not None

    def drop(self) -> None:
        """The peer timed out (rule 4)."""
        self.release()
        self.timeouts += 1

    def release(self) -> None:
        """Free-running again, the peer having left (rule 8), or timed out."""
        self.peer = None
        self.sp_ms = []
        self.intervals_ms = []
        self.default_refuted = False
        self.waiting_ms = None
        self.step_next = False
