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
thrust shortfall and is compensated, so the altitude error vanishes without an integral term.

A disturbance is not a hover throttle, though: h (``value``, the throttle in use) is the hover
throttle *plus* whatever vertical force is being compensated, and a force balance cannot tell
the two apart at any instant. What tells them apart is time: MOT_THST_HOVER's error (a payload,
the battery) is there from take-off and changes slowly; a gust comes and goes. So the hover
throttle proper (``hover``) is learnt apart, slowly (``learn_tau_s``) and only while the
throttle in use stays within ``learn_band`` of it (nothing large is being compensated), bounded
to [hover_min_ratio, hover_max_ratio] times the start (MOT_THST_HOVER is rarely 20 % off). The
rest, value / hover - 1, is the compensated vertical force as a fraction of the weight
(``force_ratio``; ``peak_force_ratio`` its largest). Under paper 1's 6 N gust on the default
vehicle the throttle in use goes 0.31 -> 0.56 while the hover throttle stays 0.31 and the
compensated force reads +6 N (it used to be reported as a refined hover throttle of 0.56).
Pure, no clock: dt comes from telemetry.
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
    learn_tau_s: float = 20.0  # time constant of the hover throttle proper, s
    learn_band: float = 0.2    # learnt only while |value / hover - 1| is within this
    hover_min_ratio: float = 0.8    # bounds on hover / start
    hover_max_ratio: float = 1.25


class HoverThrust:
    """The throttle in use ``value`` (0..1), refined from ``start`` (MOT_THST_HOVER), and apart
    from it the hover throttle ``hover`` and the compensated vertical force ``force_ratio``."""

    def __init__(self, start: float, config: HoverConfig = HoverConfig()):
        if not (math.isfinite(start) and 0.0 < start < 1.0):
            raise ValueError(f"hover throttle must be in (0, 1), got {start}")
        self.start = float(start)
        self.config = config
        self.value = float(start)
        self.hover = float(start)
        self.peak_force_ratio = 0.0
        self._vz = None
        self.a_meas = 0.0

    @property
    def force_ratio(self) -> float:
        """The vertical force compensated now, as a fraction of the weight (positive: a force
        pushing down, answered with more thrust)."""
        return self.value / self.hover - 1.0

    def force_n(self, weight_n: float) -> float:
        """:attr:`force_ratio` in newtons for a vehicle of weight ``weight_n`` (m g)."""
        return self.force_ratio * weight_n

    def _learn(self, dt: float) -> None:
        c = self.config
        r = self.force_ratio
        if abs(r) > abs(self.peak_force_ratio):
            self.peak_force_ratio = r
        if abs(r) <= c.learn_band:
            self.hover += dt / (c.learn_tau_s + dt) * (self.value - self.hover)
            self.hover = min(self.start * c.hover_max_ratio,
                             max(self.start * c.hover_min_ratio, self.hover))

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
        self._learn(dt)
        return self.value
