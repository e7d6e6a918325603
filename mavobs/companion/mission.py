"""Mission phases for the companion, in telemetry time (seconds since control started).

Spec: phases joined by ``+``, each ``TRAJECTORY[@SECONDS]``::

    hold                     hold where control starts (default 10 s)
    helix@20                 paper 3's helix, started where the previous phase ended
    gust@10                  hold while a gust is applied (when the vehicle supports it)
    waypoints:square         a mission file (its own duration)
    helix@15+gust@10         the demo's mission

TRAJECTORY is anything :func:`mavobs.trajectories.make_trajectory` accepts. Relative
trajectories (hold without a point, p2p, helix) start at the end of the previous phase's
reference (the first at the vehicle's position when control starts); the helix is shifted so
its first sample is that point. Explicit points and waypoint files are absolute (world NWU,
the autopilot's local origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.config import ConfigError
from mavobs.controllers.base import Reference
from mavobs.trajectories import make_trajectory

DEFAULT_SECONDS = {"hold": 10.0, "gust": 10.0, "helix": 20.0, "p2p": None, "waypoints": None}


#: lowest point a phase may name (m, z up): clear of the ground
MIN_POINT_Z_M = 0.5
#: longest phase accepted (s): a day; longer is a typo, and overflows microsecond clocks
MAX_PHASE_S = 86400.0


@dataclass(frozen=True)
class Phase:
    spec: str            # trajectory spec (gust -> hold)
    kind: str            # hold, gust, helix, p2p, waypoints
    duration_s: float | None   # None: the trajectory's own duration
    gust: bool = False


def _check_clear_of_ground(kind: str, traj, part: str) -> None:
    """The points a phase names (a hold point, a p2p target, every waypoint) are at least
    MIN_POINT_Z_M up (model frame, z up from the autopilot's origin, which ArduPilot puts at
    home on the ground): a mission is flown between take-off and landing, and a point on
    the ground would fly the vehicle into it (the landing is the mission's end, not a phase)."""
    if kind == "waypoints":
        points = [(i + 1, wp.pos_m) for i, wp in enumerate(traj.mission.waypoints)]
    elif kind == "p2p":
        points = [("target", traj.end_m)]
    elif kind in ("hold", "gust") and getattr(traj, "pos_m", None) is not None and ":" in part:
        points = [("point", traj.pos_m)]
    else:
        return
    for name, pos in points:
        if float(pos[2]) < MIN_POINT_Z_M:
            what = f"waypoint {name}" if kind == "waypoints" else f"{kind} {name}"
            raise ConfigError(f"mission phase '{part}': {what} at z = {float(pos[2]):g} m is "
                              f"below {MIN_POINT_Z_M:g} m (z is up from the take-off point): "
                              "the mission would fly into the ground; the landing ends it")


def parse_mission(text: str) -> list[Phase]:
    """Phases of a mission spec (see module docstring); ConfigError with the accepted forms."""
    if not isinstance(text, str) or not text.strip():
        raise ConfigError("empty mission: e.g. hold, helix@20, gust@10, waypoints:FILE, helix@15+gust@10")
    phases = []
    for part in text.split("+"):
        part = part.strip()
        spec, at, secs = part.rpartition("@") if "@" in part else (part, "", "")
        if not at:
            spec = part
        kind = spec.partition(":")[0].strip().lower()
        if kind not in DEFAULT_SECONDS:
            raise ConfigError(f"unknown mission phase '{part}': choose hold, gust, helix, p2p:..., "
                              "waypoints:FILE (joined by '+', each with an optional @SECONDS)")
        dur = DEFAULT_SECONDS[kind]
        if at:
            try:
                dur = float(secs)
            except ValueError:
                raise ConfigError(f"mission phase '{part}': @SECONDS must be a number") from None
            if not (math.isfinite(dur) and 0 < dur <= MAX_PHASE_S):
                raise ConfigError(f"mission phase '{part}': @SECONDS must be > 0 and at most "
                                  f"{MAX_PHASE_S:g} (a day)")
        gust = kind == "gust"
        tspec = "hold" + spec.strip()[4:] if gust else spec.strip()
        traj = make_trajectory(tspec)  # validate now (a bad spec fails before the vehicle flies)
        _check_clear_of_ground(kind, traj, part)
        phases.append(Phase(tspec, kind, dur, gust))
    return phases


class MissionRunner:
    """References for a phase list, advanced by telemetry time."""

    def __init__(self, phases: list[Phase]):
        self.phases = phases
        self.index = -1
        self.t0_phase = 0.0
        self._traj = None
        self._offset = np.zeros(3)
        self._dur = 0.0
        self.done = False
        self.last_ref: Reference | None = None
        #: the autopilot's estimate moved by this much at its resets (world NWU m, yaw rad):
        #: every reference moves with it, as ArduCopter moves its own position and yaw targets
        #: at an EKF reset, so the vehicle does not fly the step
        self.shift_m = np.zeros(3)
        self.shift_yaw_rad = 0.0

    @property
    def phase(self) -> Phase | None:
        return self.phases[self.index] if 0 <= self.index < len(self.phases) else None

    def start(self, t_s: float, pos_m, yaw_rad: float) -> None:
        self.index = -1
        self.done = False
        self._begin_next(t_s, np.asarray(pos_m, dtype=float), float(yaw_rad))

    def _begin_next(self, t_s: float, pos: np.ndarray, yaw: float) -> None:
        self.index += 1
        if self.index >= len(self.phases):
            self.done = True
            return
        ph = self.phases[self.index]
        traj = make_trajectory(ph.spec, start_m=tuple(pos), start_yaw_rad=yaw)
        self._offset = np.zeros(3)
        if ph.kind == "helix":
            self._offset = pos - traj.sample(0.0).pos_m
        self._traj = traj
        self.t0_phase = t_s
        own = float(getattr(traj, "duration_s", math.inf))
        self._dur = ph.duration_s if ph.duration_s is not None else own
        if not math.isfinite(self._dur):
            self._dur = DEFAULT_SECONDS["hold"]

    def total_duration_s(self, start_m=None, start_yaw_rad: float = 0.0) -> float:
        """The whole mission's duration (s) flown from ``start_m`` (3,) model frame (z up), m
        (None: the origin):
        phases chained as :meth:`reference` chains them, so a waypoint mission's leg from
        where the previous phase ended to its first waypoint is counted."""
        r = MissionRunner(self.phases)
        r.start(0.0, np.zeros(3) if start_m is None else start_m, start_yaw_rad)
        end = 0.0
        for _ in range(len(self.phases) + 1):
            if r.done:
                break
            end = r.t0_phase + r._dur
            r.reference(end)
        return end

    def reference(self, t_s: float) -> Reference | None:
        """The reference at telemetry time ``t_s`` (None once every phase is done)."""
        # (t_s >= t0 + dur, not t_s - t0 >= dur: the next phase starts at t0 + dur, and with
        # decimal durations (a + b) - a rounds below b, so asking for that very time never
        # moved on: total_duration_s looped forever on hold@0.2+hold@0.5)
        while not self.done and t_s >= self.t0_phase + self._dur:
            end = self._sample(self.t0_phase + self._dur)
            self._begin_next(self.t0_phase + self._dur, end.pos_m, end.yaw_rad)
        if self.done:
            return None
        r = self._sample(t_s)
        if self.shift_m.any() or self.shift_yaw_rad:
            r = Reference(r.pos_m + self.shift_m, r.vel_m_s, r.acc_m_s2, r.jerk_m_s3, r.snap_m_s4,
                          r.yaw_rad + self.shift_yaw_rad, r.yaw_rate_rad_s, r.yaw_acc_rad_s2)
        self.last_ref = r
        return self.last_ref

    def shift(self, dpos_m, dyaw_rad: float = 0.0) -> None:
        """The autopilot's estimate stepped by ``dpos_m`` (3,) world NWU m and ``dyaw_rad``
        (an EKF reset): every reference from now on moves by as much."""
        self.shift_m = self.shift_m + np.asarray(dpos_m, dtype=float)
        self.shift_yaw_rad += float(dyaw_rad)

    def _sample(self, t_s: float) -> Reference:
        r = self._traj.sample(max(0.0, t_s - self.t0_phase))
        if not self._offset.any():
            return r
        return Reference(r.pos_m + self._offset, r.vel_m_s, r.acc_m_s2, r.jerk_m_s3, r.snap_m_s4,
                         r.yaw_rad, r.yaw_rate_rad_s, r.yaw_acc_rad_s2)


def align_gust(phases, t_control_s: float, windows, lead_s: float):
    """Gusts scheduled on the autopilot's clock (``windows``: (start_s, duration_s) in
    autopilot time) and a mission whose control starts at ``t_control_s``: the phases with a
    first hold long enough that the first 'gust' phase starts ``lead_s`` before the first
    window it can reach. Returns (phases, window met or None, notes: lines to say)."""
    phases = list(phases)
    gi = next((i for i, ph in enumerate(phases) if ph.gust), None)
    if gi is None or not windows or any(ph.duration_s is None for ph in phases[:gi]):
        return phases, None, []
    pre = sum(ph.duration_s for ph in phases[:gi])
    starts = sorted(w[0] for w in windows if w[0] >= t_control_s + pre + lead_s + 0.1)
    if not starts:
        return phases, None, ["no scheduled gust left to reach: gust phase flown as a plain hold"]
    notes = []
    align = starts[0] - lead_s - (t_control_s + pre)
    if align > 0.02:
        phases = [Phase("hold", "hold", align)] + phases
        notes.append(f"gust scheduled by the autopilot at t={starts[0]:.2f} s: holding {align:.1f} s "
                     "first so the gust phase meets it")
    early = [w for w in windows if w[0] < starts[0] and w[0] + w[1] > t_control_s]
    if early:
        notes.append(f"note: the autopilot's scheduled gust at t={early[-1][0]:.2f} s falls before "
                     "the gust phase (control started late)")
    return phases, (starts[0], next(w[1] for w in windows if w[0] == starts[0])), notes
