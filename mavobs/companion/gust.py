"""The mission's gust phases: a gust force the autopilot applies, switched through a runtime
parameter (sim_vehicle's SIM_GUST_FD) or scheduled on the autopilot's own clock (windows the
mission's first gust phase is aligned to)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.mission import MissionRunner, align_gust
from mavobs.mavlink import requests as rq

#: parameters a sim_vehicle offers for a live gust force: name -> sign turning the gust's
#: downward magnitude (SessionOptions.gust_n, N) into the parameter's value (SIM_GUST_FD is NED
#: down, positive downwards)
GUST_PARAMS = {"SIM_GUST_FD": 1.0}


class Gusts:
    """``gust_n``: the gust's downward magnitude (N); ``windows``: gusts the autopilot applies
    on its own clock, (start_s, duration_s) in autopilot time; ``lead_s``: how long before a
    window the aligned gust phase starts (s); ``say(text)`` reports.

    ``param``: the runtime gust parameter found (None: none); ``on``: a gust phase is flown;
    ``window``: the scheduled window the gust phase was aligned to, (start_s, duration_s)."""

    def __init__(self, gust_n: float, windows: tuple, lead_s: float, say):
        self.gust_n = gust_n
        self.windows = windows
        self.lead_s = lead_s
        self.say = say
        self.param: str | None = None
        self.on = False
        self.window = None

    def probe(self, link, phases, on_other=None) -> None:
        """The vehicle's runtime gust parameter (GUST_PARAMS), when ``phases`` (the mission's)
        have gust phases."""
        if any(ph.gust for ph in phases) and not self.windows:
            # (probing an absent parameter costs its whole timeout: skipped when the gusts are
            # scheduled on the autopilot's clock anyway)
            for name in GUST_PARAMS:
                if rq.param_read(link, name, timeout_s=0.3, on_other=on_other, retries=0) is not None:
                    self.param = name
                    break

    def set(self, link, on: bool) -> None:
        """The gust on or off (its parameter set, not waiting for the echo)."""
        if self.param is None:
            if on and self.window is not None:
                g0, gd = self.window
                self.say(f"gust phase: the autopilot applies its scheduled gust at t={g0:.2f} s "
                         f"for {gd:g} s")
                self.on = True
                return
            if on:
                self.say("this vehicle offers no gust parameter (looked for "
                         f"{', '.join(GUST_PARAMS)}) and no gust was scheduled: gust phase "
                         "flown as a plain hold")
            self.on = on
            return
        value = GUST_PARAMS[self.param] * self.gust_n if on else 0.0
        # no wait for the echo: a lock-stepped autopilot must keep getting setpoints
        link.mav.param_set_send(link.target_system, link.target_component,
                                self.param.encode(), float(value), mavlink2.MAV_PARAM_TYPE_REAL32)
        self.on = on
        self.say(f"gust {'on' if on else 'off'}: {self.param}={value:g} N")

    def align(self, loop) -> None:
        """With gusts scheduled on the autopilot's clock (no runtime gust parameter): the
        mission's first gust phase meets the first window it can reach (mission.align_gust);
        ``loop``'s mission is replaced by the aligned one."""
        if self.param is not None or not self.windows:
            return
        t_c = loop.last_meas.t_us * 1e-6 + loop.config.settle_s
        phases, window, notes = align_gust(loop.mission.phases, t_c, self.windows, self.lead_s)
        for text in notes:
            self.say(text)
        if window is not None:
            loop.mission = MissionRunner(phases)
            self.window = window
