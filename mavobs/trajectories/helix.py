"""Paper 3's vertical helix (iecon2006, section IV.B), continuous in time with k = t / Ts::

    Xref = r cos(w k),  Yref = r sin(w k),  Zref = c k + z0,  psi_ref = yaw

defaults r = 0.2 m, w = 0.12 rad per sample, c = 0.01 m per sample, z0 = -0.1 m,
yaw = pi/4, Ts = 1/14 s. Derivatives up to snap are analytic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavobs.controllers.base import Reference
from mavobs.trajectories.base import check_time, reference


@dataclass(frozen=True)
class Helix:
    radius_m: float = 0.2
    rad_per_sample: float = 0.12
    climb_m_per_sample: float = 0.01
    z0_m: float = -0.1
    yaw_rad: float = math.pi / 4
    ts_s: float = 1.0 / 14.0
    duration_s: float = math.inf

    def __post_init__(self):
        for k in ("radius_m", "rad_per_sample", "climb_m_per_sample", "z0_m", "yaw_rad"):
            if not math.isfinite(getattr(self, k)):
                raise ValueError(f"helix: {k} must be finite")
        if not (math.isfinite(self.ts_s) and self.ts_s > 0):
            raise ValueError(f"helix: ts_s must be > 0, got {self.ts_s}")

    @property
    def omega_rad_s(self) -> float:
        return self.rad_per_sample / self.ts_s

    def sample(self, t: float) -> Reference:
        t = check_time(t)
        w = self.omega_rad_s
        r = self.radius_m
        c, s = math.cos(w * t), math.sin(w * t)
        vz = self.climb_m_per_sample / self.ts_s
        return reference(
            (r * c, r * s, vz * t + self.z0_m),
            (-r * w * s, r * w * c, vz),
            (-r * w**2 * c, -r * w**2 * s, 0.0),
            (r * w**3 * s, -r * w**3 * c, 0.0),
            (r * w**4 * c, r * w**4 * s, 0.0),
            yaw=self.yaw_rad,
        )
