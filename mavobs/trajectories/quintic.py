"""Smooth point-to-point motion: the minimum-jerk (quintic) profile with rest at both ends.

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,   tau = (t - t0) / T in [0, 1]

so that position, velocity and acceleration are continuous and zero-rate at both ends; jerk
and snap are the analytic derivatives (snap jumps at the ends, as for every quintic). The peak
speed is 15/8 * distance / T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.controllers.base import Reference
from mavobs.trajectories.base import check_time, reference, wrap_pi

#: peak of ds/dtau of the minimum-jerk profile
PEAK_RATE = 15.0 / 8.0


def min_jerk(tau: float) -> tuple[float, float, float, float, float]:
    """(s, s', s'', s''', s'''') of the minimum-jerk profile in tau, clamped outside [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    t2 = tau * tau
    t3 = t2 * tau
    return (
        10 * t3 - 15 * t3 * tau + 6 * t3 * t2,
        30 * t2 - 60 * t3 + 30 * t2 * t2,
        60 * tau - 180 * t2 + 120 * t3,
        60 - 360 * tau + 360 * t2,
        -360 + 720 * tau,
    )


def duration_for(distance_m: float, max_speed_m_s: float, min_duration_s: float = 0.5) -> float:
    """The shortest quintic duration whose peak speed stays below ``max_speed_m_s``."""
    if not max_speed_m_s > 0:
        raise ValueError(f"max speed must be > 0 m/s, got {max_speed_m_s}")
    return max(min_duration_s, PEAK_RATE * distance_m / max_speed_m_s)


@dataclass(frozen=True)
class PointToPoint:
    """From ``start_m`` (heading ``start_yaw_rad``) at ``t0_s`` to ``end_m`` (``end_yaw_rad``)
    in ``move_s`` seconds along a straight line with the minimum-jerk profile; at rest before
    and after. Yaw turns the short way round."""

    start_m: tuple[float, float, float]
    end_m: tuple[float, float, float]
    move_s: float
    t0_s: float = 0.0
    start_yaw_rad: float = 0.0
    end_yaw_rad: float = 0.0
    duration_s: float = math.inf

    def __post_init__(self):
        vals = [*self.start_m, *self.end_m, self.t0_s, self.start_yaw_rad, self.end_yaw_rad]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("point-to-point: positions, yaws and t0 must be finite")
        if not (math.isfinite(self.move_s) and self.move_s > 0):
            raise ValueError(f"point-to-point: move_s must be > 0, got {self.move_s}")

    @property
    def end_s(self) -> float:
        return self.t0_s + self.move_s

    def sample(self, t: float) -> Reference:
        t = check_time(t)
        T = self.move_s
        s = min_jerk((t - self.t0_s) / T)
        p0 = np.asarray(self.start_m, dtype=float)
        d = np.asarray(self.end_m, dtype=float) - p0
        dyaw = wrap_pi(self.end_yaw_rad - self.start_yaw_rad)
        k = [1.0, 1.0 / T, 1.0 / T**2, 1.0 / T**3, 1.0 / T**4]
        return reference(
            p0 + d * s[0], d * s[1] * k[1], d * s[2] * k[2], d * s[3] * k[3], d * s[4] * k[4],
            yaw=self.start_yaw_rad + dyaw * s[0], yaw_rate=dyaw * s[1] * k[1],
            yaw_acc=dyaw * s[2] * k[2],
        )
