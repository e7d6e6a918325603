"""Online hover-thrust refinement. MOT_THST_HOVER is only a start (on a real ArduCopter it is
often 10-20 % off, and a payload, a battery sag or a steady vertical force move it): the
throttle that holds hover is refined from the vertical tracking error by a slow integral,

    d(h)/dt = h0 * (k_i * e_z + k_v * e_vz),     e_z = z_ref - z,  e_vz = vz_ref - vz  (NWU, m)

bounded to h0 * [1 - max_dev, 1 + max_dev]. In acceleration terms the integral gain is
g * k_i (about 10 m/s^2 per m s with the default), well inside what the backstepping and SMC
altitude loops (stiffness ~ 60 1/s^2, damping ~ 16 1/s) keep stable, and it settles in a few
seconds. The speed term is off by default: an observer's velocity estimate is biased under an
unknown force (the HGO's by a1 d eps / a2), the measured altitude is not. It acts like the integral term a backstepping or
sliding-mode law lacks, so a constant vertical force (paper 1's 6 N gust) leaves no steady
altitude error. Time comes from telemetry (dt seconds); pure, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HoverConfig:
    k_i: float = 1.0           # 1/(m s): fraction of h0 per metre of altitude error per second
    k_v: float = 0.0           # 1/m: fraction of h0 per (m/s) of vertical speed error per second
    max_dev: float = 1.0       # bound on the relative change from the start value
    max_err_m: float = 1.0     # error clipped before integrating (a big step is no hover evidence)


class HoverThrust:
    """Refines the hover throttle ``value`` (0..1) from ``start`` (MOT_THST_HOVER)."""

    def __init__(self, start: float, config: HoverConfig = HoverConfig()):
        if not (math.isfinite(start) and 0.0 < start < 1.0):
            raise ValueError(f"hover throttle must be in (0, 1), got {start}")
        self.start = float(start)
        self.config = config
        self.value = float(start)
        self.frozen = False

    def update(self, dt: float, e_z_m: float, e_vz_m_s: float = 0.0) -> float:
        """One step of ``dt`` seconds with altitude error ``e_z_m`` (reference minus measured,
        z up) and vertical speed error; returns the refined hover throttle."""
        c = self.config
        if self.frozen or not (dt > 0 and math.isfinite(e_z_m) and math.isfinite(e_vz_m_s)):
            return self.value
        ez = max(-c.max_err_m, min(c.max_err_m, e_z_m))
        evz = max(-c.max_err_m, min(c.max_err_m, e_vz_m_s))
        self.value += self.start * (c.k_i * ez + c.k_v * evz) * dt
        lo, hi = self.start * (1 - c.max_dev), self.start * (1 + c.max_dev)
        self.value = min(hi, max(lo, self.value))
        return self.value
