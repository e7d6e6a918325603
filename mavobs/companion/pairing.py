"""How long the receive pump waits for the position of a held ATTITUDE's instant."""

from __future__ import annotations

#: wall seconds an ATTITUDE held for the position of its instant waits for it (ArduCopter 4.x
#: sends the position after it, in the same burst: microseconds over UDP, ~7 ms per message
#: at 57600 baud; a loaded machine may deschedule the sender between two messages): four
#: times the longest of the last PAIR_DELAYS_N such waits that ended with the position,
#: within PAIR_WAIT_MIN_S..PAIR_WAIT_MAX_S (PAIR_WAIT_S before any). Only a lost position
#: costs the whole wait, and only when the next ATTITUDE is later (low rates, or an emulator
#: in lock-step that sends nothing until answered)
PAIR_WAIT_S = 0.05
PAIR_WAIT_MIN_S = 0.03
PAIR_WAIT_MAX_S = 0.1
PAIR_DELAYS_N = 32


class PairWait:
    """The ATTITUDE the measurement builder holds for its position: ``held`` is (its t_us,
    wall s it was held) or None; the waits that ended with the position (wall s) set how
    long the next one may take."""

    def __init__(self):
        self.held: tuple[int, float] | None = None
        self._delays: list[float] = []

    def update(self, pending_t_us: int | None, paired_by_position: bool, now: float) -> None:
        """After a message was fed at wall time ``now`` (s): ``pending_t_us`` is the t_us the
        builder holds now (None: none), ``paired_by_position`` says that message was a
        position that paired the held ATTITUDE."""
        if self.held is not None and pending_t_us != self.held[0]:
            if paired_by_position:
                self._delays.append(now - self.held[1])      # held until its position came
                del self._delays[:-PAIR_DELAYS_N]
            self.held = None
        if pending_t_us is not None and self.held is None:
            self.held = (pending_t_us, now)

    def wait_s(self) -> float:
        """How long a held ATTITUDE waits for its position (PAIR_WAIT_S)."""
        if not self._delays:
            return PAIR_WAIT_S
        return min(PAIR_WAIT_MAX_S, max(PAIR_WAIT_MIN_S, 4.0 * max(self._delays)))

    def remaining_s(self, clock) -> float:
        """Wall seconds (``clock``) the held ATTITUDE may still wait; 0 when none is held."""
        if self.held is None:
            return 0.0
        return max(0.0, self.held[1] + self.wait_s() - clock.now_s())
