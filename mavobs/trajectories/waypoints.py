"""Waypoint missions: a chain of minimum-jerk segments (see :mod:`quintic`), at rest at each
waypoint for its ``hold_s``. A :class:`Mission` is built by the caller; the shipped ones are
TOML files in ``configs/missions/``, read at the edge (:func:`mavobs.config.load_mission`)::

    name = "square"
    max_speed_m_s = 1.0          # each segment's duration keeps its peak speed below this
    [[waypoints]]
    pos_m = [0.0, 0.0, 1.0]      # world NWU, z up, metres
    yaw_deg = 0.0
    hold_s = 2.0                 # rest here before moving on (optional)
    duration_s = 0.0             # segment duration to reach this waypoint; 0 = from speed

The mission starts at the first waypoint (or at ``start_m`` when given to
:class:`Waypoints`, which then flies to the first waypoint first).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path

from mavobs.controllers.base import Reference
from mavobs.trajectories.base import check_point, check_time, wrap_pi
from mavobs.trajectories.quintic import PointToPoint, duration_for


#: fastest mission speed accepted (m/s): 50 m/s is past any multirotor these papers model
#: (ArduCopter's own WPNAV_SPEED stops at 20 m/s); faster would make every segment its 0.5 s
#: floor, whatever its length
MAX_SPEED_M_S = 50.0
#: longest hold and segment (s): a day, as mission.MAX_PHASE_S caps @SECONDS (longer is a typo
#: and overflows microsecond clocks)
MAX_HOLD_S = 86400.0
#: most waypoints in one file
MAX_WAYPOINTS = 10_000


def _seconds(value: float, key: str) -> None:
    if not 0.0 <= value <= MAX_HOLD_S:
        raise ValueError(f"{key}: must be in 0..{MAX_HOLD_S:g} s (a day), got {value:g}")


@dataclass(frozen=True)
class Waypoint:
    pos_m: tuple[float, float, float]
    yaw_deg: float = 0.0
    hold_s: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self):
        check_point(self.pos_m, "pos_m")
        _seconds(self.hold_s, "hold_s")
        _seconds(self.duration_s, "duration_s")
        if not -3600.0 <= self.yaw_deg <= 3600.0:
            raise ValueError(f"yaw_deg: must be in -3600..3600 deg, got {self.yaw_deg:g}")


@dataclass(frozen=True)
class Mission:
    waypoints: tuple[Waypoint, ...]
    name: str = ""
    max_speed_m_s: float = 1.0
    notes: str = ""

    def __post_init__(self):
        if not self.waypoints:
            raise ValueError("a mission needs at least one waypoint")
        if len(self.waypoints) > MAX_WAYPOINTS:
            raise ValueError(f"waypoints: at most {MAX_WAYPOINTS}, got {len(self.waypoints)}")
        if not 0.0 < self.max_speed_m_s <= MAX_SPEED_M_S:
            raise ValueError(f"max_speed_m_s: must be > 0 and at most {MAX_SPEED_M_S:g} m/s, "
                             f"got {self.max_speed_m_s:g}")


def load_mission(name_or_path: str | Path) -> Mission:
    """:func:`mavobs.config.load_mission` (the edge reads the TOML), kept here for its callers;
    the loader is imported when this is called, never when this module is."""
    from mavobs.config import load_mission as load_at_edge

    return load_at_edge(name_or_path)


class Waypoints:
    """The mission as a trajectory: segments back to back, each a :class:`PointToPoint`."""

    def __init__(self, mission: Mission, start_m=None, start_yaw_rad: float | None = None):
        self.mission = mission
        wps = list(mission.waypoints)
        pos = tuple(float(v) for v in (start_m if start_m is not None else wps[0].pos_m))
        yaw = math.radians(wps[0].yaw_deg) if start_yaw_rad is None else float(start_yaw_rad)
        t = 0.0
        self._segments: list[PointToPoint] = []
        self._starts: list[float] = []
        for wp in wps:
            end = tuple(float(v) for v in wp.pos_m)
            dist = math.dist(pos, end)
            move = wp.duration_s or duration_for(dist, mission.max_speed_m_s)
            seg = PointToPoint(pos, end, move, t0_s=t, start_yaw_rad=yaw,
                               end_yaw_rad=math.radians(wp.yaw_deg))
            self._segments.append(seg)
            self._starts.append(t)
            t += move + wp.hold_s
            pos, yaw = end, seg.start_yaw_rad + wrap_pi(seg.end_yaw_rad - seg.start_yaw_rad)
        self.duration_s = t

    def sample(self, t: float) -> Reference:
        t = check_time(t)
        i = max(0, bisect.bisect_right(self._starts, t) - 1)
        return self._segments[i].sample(t)

