"""The session's parameter protocol: reads, the flight's guard (what a flight sets is put
back on exit), and the probe that tells an autopilot ignoring our unsigned requests."""

from __future__ import annotations

from mavobs.errors import UserError
from mavobs.mavlink import requests as rq


class Parameters:
    """``on_other(msg)`` takes every message that is not the awaited answer (the session's
    dispatch); ``say(text)`` reports. ``guard``: the flight's ParamGuard, once made."""

    def __init__(self, on_other, say):
        self.on_other = on_other
        self.say = say
        self.guard: rq.ParamGuard | None = None

    def read(self, link, name: str) -> float | None:
        """``name``'s value, or None when it is not answered."""
        return rq.param_read(link, name, on_other=self.on_other)

    def new_guard(self, link) -> rq.ParamGuard:
        """The parameter guard of the flight: what it sets is put back on exit."""
        self.guard = rq.ParamGuard(link, on_other=self.on_other)
        return self.guard

    def check_signing(self, link, probe_param: str, hint: str | None) -> None:
        """An autopilot that signs its packets while we have no key (``hint`` says so, None:
        not the case) most likely ignores our unsigned requests (ArduPilot does, except on
        USB): one read of ``probe_param`` decides before anything else waits on answers that
        never come."""
        if hint is None:
            return
        if rq.param_read(link, probe_param, timeout_s=1.0, on_other=self.on_other,
                         retries=1) is None:
            raise UserError(hint)
        self.say("the autopilot signs its messages but answers unsigned requests (a USB "
                 "link?): going on unsigned")

    def restore(self, link, link_lost: bool) -> None:
        """What the guard set, put back (with the link alive), or named (``link_lost``)."""
        guard = self.guard
        if guard is not None and link is not None and link_lost and guard.saved:
            self.say("could not restore parameters (link lost): "
                     + ", ".join(f"{n} (was {v:g})" for n, v in guard.saved.items())
                     + " left as we set them; set them back once the link is up")
        elif guard is not None and link is not None:
            try:
                failed = guard.restore()
                if failed:
                    self.say(f"could not restore {', '.join(failed)}")
                else:
                    self.say("parameters restored")
            except (UserError, OSError):
                self.say("could not restore parameters (link lost)")
