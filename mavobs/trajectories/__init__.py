"""Reference trajectories (pure: functions of time only), each with ``sample(t) -> Reference``
and analytic derivatives up to snap: hold, point-to-point (minimum jerk), waypoint missions,
paper 3's helix. ``make_trajectory(spec)`` parses the CLI's mission specs."""

from mavobs.trajectories.base import Trajectory, reference
from mavobs.trajectories.helix import Helix
from mavobs.trajectories.hold import Hold
from mavobs.trajectories.parse import KINDS, make_trajectory
from mavobs.trajectories.quintic import PointToPoint, min_jerk
from mavobs.trajectories.waypoints import Mission, Waypoint, Waypoints, load_mission

__all__ = [
    "Trajectory", "reference", "Hold", "PointToPoint", "Helix", "Waypoints", "Mission",
    "Waypoint", "load_mission", "make_trajectory", "min_jerk", "KINDS",
]
