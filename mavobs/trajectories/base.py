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
__all__ = ["Trajectory", "reference", "check_time", "wrap_pi"]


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


def check_time(t) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"trajectory time must be finite, got {t}")
    return t

