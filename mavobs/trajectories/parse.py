"""``make_trajectory(spec)``: the CLI's mission specs.

    hold                  hold the start position (the current one, or the origin)
    hold:X,Y,Z[,YAW_DEG]  hold that point (world NWU, z up, metres)
    p2p:X,Y,Z[,SECONDS]   minimum-jerk move from the start position (default 2 m/s peak)
    helix[:k=v,...]       paper 3's helix; keys radius_m, rad_per_sample, climb_m_per_sample,
                          z0_m, yaw_deg, ts_s
    waypoints:FILE        a mission TOML (a path, or a name in configs/missions/); with a
                          start position it first flies from there to its first waypoint
                          (its duration then includes that leg), without one it starts at
                          its first waypoint

Errors are :class:`mavobs.config.ConfigError` (one line naming the accepted forms).
``make_trajectory`` is this package's edge: ``waypoints:FILE`` is the one spec that reads a
file (:func:`mavobs.config.load_mission`, imported for that spec only).
"""

from __future__ import annotations

import math

from mavobs.model.validate import ConfigError
from mavobs.trajectories.base import MAX_XY_M, MAX_Z_M, check_point
from mavobs.trajectories.helix import Helix
from mavobs.trajectories.hold import Hold
from mavobs.trajectories.quintic import PointToPoint, duration_for
from mavobs.trajectories.waypoints import Waypoints, load_mission

KINDS = ("hold", "p2p", "helix", "waypoints")
FORMS = "hold, hold:X,Y,Z[,YAW_DEG], p2p:X,Y,Z[,SECONDS], helix[:key=value,...], waypoints:FILE"
P2P_SPEED_M_S = 2.0


def _numbers(text: str, spec: str, counts: tuple[int, ...]) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"mission '{spec}': expected numbers separated by commas") from None
    if len(vals) not in counts or not all(math.isfinite(v) for v in vals):
        want = " or ".join(str(c) for c in counts)
        raise ConfigError(f"mission '{spec}': expected {want} finite numbers, got {len(vals)}")
    return vals


def make_trajectory(spec: str, start_m=None, start_yaw_rad: float = 0.0):
    """A trajectory from a mission spec (see module docstring); ``start_m`` (3,) is where the
    vehicle is (world NWU; None: the origin) for ``hold`` and ``p2p``."""
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError(f"empty mission: choose one of {FORMS}")
    kind, _, arg = spec.strip().partition(":")
    kind = kind.lower()
    given = start_m is not None
    start = tuple(float(v) for v in start_m) if given else (0.0, 0.0, 0.0)
    if len(start) != 3 or not all(math.isfinite(v) for v in start):
        raise ConfigError(f"mission '{spec}': start position must be 3 finite numbers")
    try:
        if kind == "hold":
            if not arg:
                return Hold(start, start_yaw_rad)
            v = _numbers(arg, spec, (3, 4))
            yaw = math.radians(v[3]) if len(v) == 4 else start_yaw_rad
            return Hold(check_point(v[:3], "hold point"), yaw)
        if kind == "p2p":
            v = _numbers(arg, spec, (3, 4)) if arg else None
            if v is None:
                raise ConfigError(f"mission '{spec}': p2p needs a target, e.g. p2p:1,0,2")
            end = check_point(v[:3], "p2p target")
            move = v[3] if len(v) == 4 else duration_for(math.dist(start, end), P2P_SPEED_M_S)
            return PointToPoint(start, end, move, start_yaw_rad=start_yaw_rad,
                                end_yaw_rad=start_yaw_rad)
        if kind == "helix":
            return Helix(**_helix_kwargs(arg, spec))
        if kind == "waypoints":
            if not arg:
                raise ConfigError(f"mission '{spec}': give a file, e.g. waypoints:square")
            # from where the vehicle is to the first waypoint first (as ArduPilot's AUTO does):
            # no step in the reference when the phase begins
            return (Waypoints(load_mission(arg), start_m=start, start_yaw_rad=start_yaw_rad)
                    if given else Waypoints(load_mission(arg)))
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"mission '{spec}': {exc}") from None
    raise ConfigError(f"unknown mission '{spec}': choose one of {FORMS}")


def _helix_kwargs(arg: str, spec: str) -> dict:
    keys = {"radius_m", "rad_per_sample", "climb_m_per_sample", "z0_m", "yaw_deg", "ts_s"}
    out = {}
    for item in filter(None, arg.split(",")):
        k, eq, v = item.partition("=")
        k = k.strip()
        if not eq or k not in keys:
            raise ConfigError(f"mission '{spec}': helix takes key=value with keys "
                              f"{', '.join(sorted(keys))}")
        try:
            x = float(v)
        except ValueError:
            raise ConfigError(f"mission '{spec}': {k} must be a number, got {v!r}") from None
        if not math.isfinite(x):
            raise ConfigError(f"mission '{spec}': {k} must be finite, got {v!r}")
        limit = {"radius_m": MAX_XY_M, "z0_m": MAX_Z_M}.get(k)
        if limit is not None and abs(x) > limit:
            raise ConfigError(f"mission '{spec}': |{k}| must be <= {limit:g} m, got {x:g}")
        if k == "yaw_deg":
            out["yaw_rad"] = math.radians(x)
        else:
            out[k] = x
    return out
