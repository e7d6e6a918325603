"""Resets of the autopilot's own estimate: steps of its position or yaw that no motion explains.

An autopilot's EKF sometimes moves its estimate at once: a lane switch, a GPS glitch recovered,
a yaw re-alignment to the magnetometer or the GPS velocity. The reported position then steps by
metres (4-5 m in 0.25 s while the reported speed is under 1 m/s) or the yaw by tens of degrees;
an observer fed that takes it as motion (15-20 m/s velocity spikes). :class:`ResetDetector`
finds them so a consumer (replay, the live companion) restarts its observers there instead.

Pure: no I/O, no clock. Time is the caller's integer microseconds (the autopilot's
``time_boot_ms * 1000``). Frames are the model's (:mod:`mavobs.model.state`): position and
velocity world NWU (m, m/s), psi the Z-Y-X yaw (rad, positive left), dpsi its Euler rate
(rad/s), exactly as in :class:`~mavobs.mavlink.measurement.Measurement` ``values``.

Three sources, merged into one :class:`Reset` per step:

- **Position step** (:meth:`ResetDetector.update`): between two fresh positions, the step
  minus what the reported velocities explain (trapezoid, ``(v0 + v1) / 2 * dt``) is the residual.
  It is a reset when the horizontal residual exceeds :data:`POS_STEP_XY_M` or the vertical
  exceeds :data:`POS_STEP_Z_M`, each plus what real motion can leave unexplained: an acceleration
  up to :data:`MAX_ACCEL_XY_M_S2` (:data:`MAX_ACCEL_Z_M_S2` vertically) between the two velocity samples (at most ``a dt^2 / 4`` with the
  trapezoid) and the timing of the fix (a position is seen at the ATTITUDE after it arrived, up
  to one ATTITUDE interval late at each end, so the step's span is off by at most the longer
  of the two intervals: ``|v| max(dt_att0, dt_att1)``).
- **Yaw step**: between two ATTITUDE samples, the psi step minus the integrated dpsi, beyond
  :data:`YAW_STEP_RAD` plus ``MAX_YAW_ACCEL_RAD_S2 dt^2 / 4``; not checked where the Euler yaw
  rate is ill-conditioned (tilt over :data:`MAX_TILT_RAD`: near pitch 90 deg or inverted).
- **The autopilot says so**: :meth:`ResetDetector.on_statustext` with ArduPilot's EKF texts
  (:data:`RESET_TEXTS`, from libraries/AP_NavEKF2/3: "EKF3 IMU0 MAG0 in-flight yaw alignment
  complete", "EKF3 IMU1 emergency yaw reset", "EKF3 lane switch 1", "... yaw aligned to GPS
  velocity", "... ground mag anomaly, yaw re-aligned"...) and :meth:`on_reset_counter` with a
  reset counter (MAVLink ODOMETRY.reset_counter, which PX4 increments at each reset of its
  local position). The next :meth:`update` reports the reset with the step it measures,
  however small (the autopilot's word is enough); texts within :data:`MERGE_S` of each other
  (every EKF lane sends its own) are one reset.

A change of the measurement's ``position_source`` (local <-> global), a new segment (reboot)
or a gap (``meas.gap``, or fresh positions further apart than :data:`MAX_BASELINE_S`) starts a
new baseline without a reset: the caller restarts its observers there anyway.

Thresholds (what real motion cannot do): a multirotor's horizontal acceleration stays under
2 g (:data:`MAX_ACCEL_XY_M_S2`, 20 m/s^2: a 63 deg lean, beyond ArduCopter's default angle
limit of 30 deg, 5.7 m/s^2), its vertical acceleration under 1 g (:data:`MAX_ACCEL_Z_M_S2`:
free fall down, a thrust-to-weight ratio of 2 up); ArduCopter's yaw acceleration limit ATC_ACCEL_Y_MAX defaults to 27000 cdeg/s^2
(4.7 rad/s^2), 20 rad/s^2 (:data:`MAX_YAW_ACCEL_RAD_S2`) covers acro flying. What is left
above that is the estimate's noise and its steps. Measured (residual / threshold, 1 = reset):
the sim helix flights (mavobs demo, 80 Hz) 0.06 horizontal, 0.26 vertical, 0.04 yaw; the 4.7 SITL
and PX4 SITL logs under 0.2; the real 2015 flight (3.5 Hz) 0.95 horizontal at the EKF's start of
GPS use on the ground before arming (1.8 m in 0.2 s at 0.7 m/s) and one reset, at its
touchdown (time_boot_ms 338077: the altitude 0.6 m up in 0.3 s while the vehicle reports
descending at 0.3 m/s, disarmed 0.3 s later), yaw 0.21. A 0.5 m vertical step at hover at 4 Hz
is 1.4 times the vertical threshold (tests/replay/test_replay_estimator_reset.py).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from mavobs.model.angles import wrap_pi as _wrap

from mavobs.model import state as S

#: horizontal / vertical residual (m) beyond the motion allowance that is a reset
POS_STEP_XY_M = 1.0
POS_STEP_Z_M = 0.2
#: yaw residual (rad) beyond the yaw-acceleration allowance that is a reset
YAW_STEP_RAD = 0.25
#: the most acceleration real flight has, horizontal and vertical (m/s^2), and yaw
#: acceleration (rad/s^2)
MAX_ACCEL_XY_M_S2 = 20.0
MAX_ACCEL_Z_M_S2 = 10.0
MAX_YAW_ACCEL_RAD_S2 = 20.0
#: the yaw check is skipped where |phi| or |theta| exceeds this (Euler yaw rate ill-conditioned)
MAX_TILT_RAD = math.radians(60.0)
#: fresh positions (or ATTITUDE samples) further apart than this start a new baseline (s)
MAX_BASELINE_S = 2.0
#: STATUSTEXTs / counter changes within this of the first one are the same reset (s)
MERGE_S = 1.0
#: a STATUSTEXT or counter reset not followed by a measurement within this is reported
#: without a measured step (s)
PENDING_MAX_S = 2.0

#: ArduPilot EKF2/EKF3 texts (AP_NavEKF2/3 *_MagFusion.cpp, AP_NavEKF3.cpp) that announce a
#: jump of the output estimate: yaw re-alignments, emergency yaw resets, lane switches (and
#: AP_AHRS's "EKF primary changed:N" that ArduPilot 4.x says at a lane switch)
RESET_TEXTS = re.compile(
    r"^EKF[23]?\b.*("
    r"in-flight yaw alignment complete|yaw re-aligned|yaw aligned to GPS|emergency yaw reset|"
    r"yaw reset|lane switch|primary changed|reset"
    r")", re.IGNORECASE)


@dataclass(frozen=True)
class Reset:
    """One reset of the autopilot's estimate.

    t_us      int        autopilot time of the sample after the step (us)
    dpos_m    (3,)       position step not explained by the reported velocity, world NWU, m
                         (zeros when only the yaw stepped or nothing was measured)
    dyaw_rad  float      yaw step not explained by the yaw rate, rad (model psi, positive left)
    cause     str        'position step', 'yaw step', the autopilot's text, or 'reset counter'
    """

    t_us: int
    dpos_m: np.ndarray
    dyaw_rad: float
    cause: str

    def as_dict(self) -> dict:
        """JSON-ready: t_us, dpos_m [x, y, z] (NWU), dyaw_rad, cause."""
        return {"t_us": int(self.t_us), "dpos_m": [float(v) for v in self.dpos_m],
                "dyaw_rad": float(self.dyaw_rad), "cause": self.cause}


class ResetDetector:
    """Feed it every measurement (:meth:`update`) and the autopilot's texts
    (:meth:`on_statustext`); it returns a :class:`Reset` on the measurement after a reset.

    One detector per vehicle. ``update(meas)`` reads ``meas.t_us``, ``meas.values`` (12,) in
    model order, ``meas.fresh`` (12,) bool, ``meas.segment``, ``meas.gap`` and
    ``meas.position_source`` (any object with those attributes)."""

    def __init__(self):
        self._pos: tuple[int, np.ndarray, np.ndarray, float, str] | None = None  # t, p, v, dt_att, src
        self._att: tuple[int, float, float] | None = None     # t, psi, dpsi
        self._last_t: int | None = None
        self._segment: int | None = None
        self._pending: tuple[int, str] | None = None          # t_us, cause
        self._last_said_us: int | None = None
        self._pending_dyaw = 0.0                              # yaw residual since the text
        self._last_reset_us: int | None = None

    # -- what the autopilot says -----------------------------------------------------------
    def on_statustext(self, text: str, t_us: int) -> bool:
        """A STATUSTEXT at autopilot time ``t_us`` (us: the latest time_boot_ms seen, a
        STATUSTEXT has none). True if it announces a reset (:data:`RESET_TEXTS`); the next
        :meth:`update` then reports it."""
        text = text.strip().rstrip("\x00").strip()
        if not RESET_TEXTS.search(text):
            return False
        self._announce(int(t_us), text)
        return True

    def on_reset_counter(self, counter: int, t_us: int, last: int | None) -> bool:
        """A reset counter (e.g. ODOMETRY.reset_counter) now ``counter``, previously ``last``
        (None: first seen, not a reset). True if it changed; the next :meth:`update` reports it."""
        if last is None or counter == last:
            return False
        self._announce(int(t_us), "reset counter")
        return True

    def _announce(self, t_us: int, cause: str) -> None:
        if self._last_said_us is not None and 0 <= t_us - self._last_said_us <= MERGE_S * 1e6:
            return                                    # another lane's text of the same reset
        self._last_said_us = t_us
        if self._last_reset_us is not None and 0 <= t_us - self._last_reset_us <= MERGE_S * 1e6:
            return                                    # the step was seen first, then the text
        if self._pending is None:
            self._pending = (t_us, cause)

    # -- the measurements -----------------------------------------------------------------
    def update(self, meas) -> Reset | None:
        """The reset that happened before this measurement, or None."""
        t = int(meas.t_us)
        v = meas.values
        fresh = meas.fresh
        restart = (self._segment is not None and meas.segment != self._segment) or bool(meas.gap) \
            or (self._last_t is not None and not 0 < t - self._last_t <= MAX_BASELINE_S * 1e6)
        self._segment = meas.segment
        dt_att = (t - self._last_t) * 1e-6 if self._last_t is not None and not restart else 0.0
        self._last_t = t
        if restart:
            self._pos = self._att = None
        dpos = np.zeros(3)
        dyaw = 0.0
        causes = []
        if fresh[S.X] and np.all(np.isfinite(v[S.POS])) and np.all(np.isfinite(v[S.VEL])):
            p1, v1 = np.asarray(v[S.POS], dtype=float), np.asarray(v[S.VEL], dtype=float)
            src = getattr(meas, "position_source", "")
            prev = self._pos
            if prev is not None and prev[4] == src and 0 < t - prev[0] <= MAX_BASELINE_S * 1e6:
                t0, p0, v0, dt_att0, _ = prev
                dt = (t - t0) * 1e-6
                r = p1 - p0 - 0.5 * (v0 + v1) * dt
                acc_xy, acc_z = MAX_ACCEL_XY_M_S2 * dt * dt / 4, MAX_ACCEL_Z_M_S2 * dt * dt / 4
                timing = max(dt_att0, dt_att)
                sp_xy = max(math.hypot(v0[0], v0[1]), math.hypot(v1[0], v1[1]))
                sp_z = max(abs(v0[2]), abs(v1[2]))
                rxy = math.hypot(r[0], r[1])
                if rxy > POS_STEP_XY_M + acc_xy + sp_xy * timing or \
                        abs(r[2]) > POS_STEP_Z_M + acc_z + sp_z * timing:
                    causes.append("position step")
                dpos = r
            self._pos = (t, p1, v1, dt_att, src)
        if fresh[S.PSI] and math.isfinite(v[S.PSI]) and math.isfinite(v[S.DPSI]):
            psi1, r1 = float(v[S.PSI]), float(v[S.DPSI])
            level = abs(v[S.PHI]) <= MAX_TILT_RAD and abs(v[S.THETA]) <= MAX_TILT_RAD
            prev = self._att
            if prev is not None and level:
                t0, psi0, r0 = prev
                dt = (t - t0) * 1e-6
                e = _wrap(psi1 - psi0 - 0.5 * (r0 + r1) * dt)
                if abs(e) > YAW_STEP_RAD + MAX_YAW_ACCEL_RAD_S2 * dt * dt / 4:
                    causes.append("yaw step")
                dyaw = e
            self._att = (t, psi1, r1) if level else None
        if causes:
            self._pending = None                      # the step is the announced reset
            self._pending_dyaw = 0.0
            self._last_reset_us = t
            return Reset(t, dpos if "position step" in causes else np.zeros(3),
                         dyaw if "yaw step" in causes else 0.0, ", ".join(causes))
        pending = self._pending
        if pending is None:
            return None
        self._pending_dyaw += dyaw
        if fresh[S.X] or t - pending[0] > PENDING_MAX_S * 1e6:
            # reported once the position after it is seen (its step measured, however small)
            self._pending = None
            self._last_reset_us = t
            out = Reset(t, dpos, self._pending_dyaw, pending[1])
            self._pending_dyaw = 0.0
            return out
        return None
