"""Online hover-thrust refinement. MOT_THST_HOVER is only a start (on a real ArduCopter it is
often 10-20 % off, and a payload, a battery sag or a steady vertical force move it).

The refinement is a vertical-force balance, not an integral on the altitude error (which would
have to be tuned against each controller's altitude loop: paper 2's GA-tuned SMC altitude
gains are an order of magnitude softer than backstepping's). With the throttle h in use, the
controller's thrust U1 (N) stands for the acceleration it expects,

    a_pred = U1 cos(phi) cos(theta) / m - g          (z up, paper 1 eq. 13 without drag)

while the autopilot reports a_meas (its vertical velocity, differentiated and low-passed). The
throttle that would have produced the expected acceleration is

    h_target = h (g + a_pred) / (g + a_meas)

and h follows h_target through a first-order filter of time constant ``tau_s``, bounded to
[min_ratio, max_ratio] times the start. A steady vertical force (paper 1's gust) shows up as a
thrust shortfall and is compensated, so the altitude error vanishes without an integral term;
once hovering, h is the throttle that hovers. Pure, no clock: dt comes from telemetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HoverConfig:
    tau_s: float = 1.0         # time constant of the refinement, s
    accel_tau_s: float = 0.1   # low-pass of the differentiated vertical velocity, s
    min_ratio: float = 0.5     # bounds on value / start (a 6 N gust on the default vehicle
    max_ratio: float = 2.0     # needs 1.85; MOT_THST_HOVER itself is rarely 20 % off)
    g_m_s2: float = 9.81


class HoverThrust:
    """Refines the hover throttle ``value`` (0..1) from ``start`` (MOT_THST_HOVER)."""

    def __init__(self, start: float, config: HoverConfig = HoverConfig()):
        if not (math.isfinite(start) and 0.0 < start < 1.0):
            raise ValueError(f"hover throttle must be in (0, 1), got {start}")
        self.start = float(start)
        self.config = config
        self.value = float(start)
        self._vz = None
        self.a_meas = 0.0

    def reset_accel(self) -> None:
        """Forget the velocity history (after a gap: no derivative across it)."""
        self._vz = None

    def update(self, dt: float, a_pred_m_s2: float, vz_meas_m_s: float) -> float:
        """One step of ``dt`` s: ``a_pred_m_s2`` the vertical acceleration the thrust sent
        ``dt`` ago stood for, ``vz_meas_m_s`` the autopilot's vertical velocity (z up) now."""
        c = self.config
        if not (dt > 0 and math.isfinite(a_pred_m_s2) and math.isfinite(vz_meas_m_s)):
            return self.value
        if self._vz is None:
            self._vz = vz_meas_m_s
            return self.value
        a_raw = (vz_meas_m_s - self._vz) / dt
        self._vz = vz_meas_m_s
        k = dt / (c.accel_tau_s + dt)
        self.a_meas += k * (a_raw - self.a_meas)
        den = c.g_m_s2 + self.a_meas
        if den < 0.2 * c.g_m_s2:          # free fall or a bad sample: no evidence
            return self.value
        target = self.value * (c.g_m_s2 + a_pred_m_s2) / den
        lo, hi = self.start * c.min_ratio, self.start * c.max_ratio
        target = min(hi, max(lo, target))
        self.value += dt / (c.tau_s + dt) * (target - self.value)
        return self.value
