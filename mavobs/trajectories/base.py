"""The trajectory contract: ``traj.sample(t) -> controllers.base.Reference``.

A trajectory is a pure function of time ``t`` (seconds since the mission start): position,
velocity, acceleration, jerk and snap (world NWU, z up, SI) and yaw with its first two
derivatives, all analytic (tests compare them with finite differences). No clock, no I/O.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from mavobs.controllers.base import Reference
from mavobs.controllers.common import wrap_pi

_Z3 = np.zeros(3)
__all__ = ["Trajectory", "reference", "check_time", "check_point", "wrap_pi", "MAX_XY_M", "MAX_Z_M"]

#: the largest mission coordinates a user may give (world NWU from the local origin, metres): a
#: small quadrotor's mission stays within a few km of home and ArduPilot's fence caps altitude
#: at 1000 m; a point beyond is a typo, not a mission
MAX_XY_M = 10_000.0
MAX_Z_M = 1_000.0


class Trajectory(Protocol):
    """Anything with ``sample(t) -> Reference`` and a ``duration_s`` (inf for endless)."""

    duration_s: float

    def sample(self, t: float) -> Reference: ...


def reference(pos, vel=_Z3, acc=_Z3, jerk=_Z3, snap=_Z3, yaw=0.0, yaw_rate=0.0,
              yaw_acc=0.0) -> Reference:
    """A :class:`Reference` with fresh float arrays (callers may keep it)."""
    return Reference(
        pos_m=np.array(pos, dtype=float), vel_m_s=np.array(vel, dtype=float),
        acc_m_s2=np.array(acc, dtype=float), jerk_m_s3=np.array(jerk, dtype=float),
        snap_m_s4=np.array(snap, dtype=float), yaw_rad=float(yaw),
        yaw_rate_rad_s=float(yaw_rate), yaw_acc_rad_s2=float(yaw_acc),
    )


def check_point(pos, what: str = "point") -> tuple[float, float, float]:
    """``pos`` (3,) as floats if finite and within :data:`MAX_XY_M` / :data:`MAX_Z_M` of the
    origin, else ``ValueError`` naming the limit."""
    p = tuple(float(v) for v in pos)
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise ValueError(f"{what} must be 3 finite numbers, got {pos}")
    if abs(p[0]) > MAX_XY_M or abs(p[1]) > MAX_XY_M:
        raise ValueError(f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}): |x|, |y| must be <= {MAX_XY_M:g} m")
    if abs(p[2]) > MAX_Z_M:
        raise ValueError(f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}): |z| must be <= {MAX_Z_M:g} m")
    return p


def check_time(t) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"trajectory time must be finite, got {t}")
    return t

