"""The companion's per-message core: no sockets, no clock. Feed every received message to
:meth:`CompanionLoop.feed`; it returns the :class:`~mavobs.mavlink.setpoint.Setpoint` to send
when one is due (control mode), else None.

    telemetry -> MeasurementBuilder (the one telemetry -> measurement path) -> observer.step
              -> controller.update -> build_setpoint -> (caller sends it)

Timing is the autopilot's time_boot_ms only: the observer steps on every accepted ATTITUDE with
the real dt between samples; a setpoint is due every 1/rate seconds of telemetry time and
answers the frame that crossed that time (its time_boot_ms, LOCKSTEP.md item 5).

Faults handled here (reported through ``on_event``, never raised):
- a gap in telemetry time (the builder flags it), a reboot (new segment): observer reset from
  the measurement, control pauses for ``resume_after_s``;
- the observer refusing an input, returning NaN, or diverging from the measured channels:
  control stops (no setpoint: the autopilot's GUID_TIMEOUT levels it), the observer is reset
  and control resumes after ``resume_after_s`` of telemetry time; after ``max_faults`` the
  loop gives up controlling for good (``gave_up``), and the session lands.

Inputs u (5,) for the observer: ``servo`` (SERVO_OUTPUT_RAW through the vehicle's rotor model
and the autopilot's thrust curve MOT_THST_EXPO: what the motors are really told, including the
autopilot's own inner-loop torques), ``command`` (the controller's own wrench, thrust as sent:
the autopilot's inner loop realises different torques, so model-based observers drift) or
``auto`` (servo while fresh, else command while controlling, else hover thrust).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from mavobs.companion.hover import HoverThrust
from mavobs.companion.mission import MissionRunner
from mavobs.controllers.base import Command
from mavobs.mavlink.estimator_reset import ResetDetector
from mavobs.mavlink.measurement import Measurement, MeasurementBuilder, inputs_from_servo
from mavobs.mavlink.setpoint import Setpoint, SetpointLimits, ThrustModel, build_setpoint
from mavobs.model import mixing
from mavobs.model.angles import wrap_pi
from mavobs.model import state as S
from mavobs.model.params import VehicleParams

INPUT_SOURCES = ("auto", "command", "servo")
#: SERVO_OUTPUT_RAW older than this (telemetry time) is not used as the observer's input
SERVO_FRESH_US = 100_000
#: an input thrust below this fraction of the hover thrust means "on the ground" (replay's rule)
GROUND_THRUST = 0.1


@dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 50.0
    inputs: str = "auto"
    resume_after_s: float = 1.0
    settle_s: float = 0.5
    max_faults: int = 5
    divergence_pos_m: float = 3.0
    divergence_att_rad: float = 0.8
    divergence_vel_m_s: float = 30.0
    divergence_rate_rad_s: float = 30.0
    #: send the controller's body-rate feed-forward, bounded by ``limits`` (SetpointLimits:
    #: ArduCopter's input_quaternion keeps rotating its target by the last body rate until
    #: GUID_TIMEOUT when setpoints stop; the bound keeps that within limits.hold_tilt_rad)
    rate_ff: bool = True
    thrust_expo: float = 0.0
    #: telemetry sparser than this (s between accepted ATTITUDEs) is not flown on: a level
    #: hover setpoint answers it instead (a controller stepped at a few Hz throws the vehicle)
    max_control_dt_s: float = 0.15
    #: control lost: the measured position farther than this (m; 0 = never) from the
    #: reference for ``track_hold_s`` of controlled flight, not counting the first
    #: ``track_grace_s`` after control starts or resumes (after a link fault the vehicle is
    #: flown back from where the autopilot left it): :attr:`CompanionLoop.lost_track` says so
    max_track_error_m: float = 1.0
    track_hold_s: float = 2.0
    track_grace_s: float = 5.0
    limits: SetpointLimits = field(default_factory=SetpointLimits)

    def __post_init__(self):
        if not (math.isfinite(self.max_track_error_m) and self.max_track_error_m >= 0):
            raise ValueError(f"max track error must be >= 0 m (0: off), got {self.max_track_error_m}")
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 1000):
            raise ValueError(f"setpoint rate must be in (0, 1000] Hz, got {self.rate_hz}")
        if self.inputs not in INPUT_SOURCES:
            raise ValueError(f"inputs '{self.inputs}': choose one of {', '.join(INPUT_SOURCES)}")

    def with_guid_timeout(self, guid_timeout_s: float | None) -> "LoopConfig":
        """This config with the autopilot's GUID_TIMEOUT (s) as the feed-forward hold time
        (SetpointLimits.hold_s); None or a non-positive value (not readable) keeps the default."""
        if guid_timeout_s is None or not math.isfinite(guid_timeout_s) or guid_timeout_s <= 0:
            return self
        return dataclasses.replace(self, limits=dataclasses.replace(self.limits, hold_s=float(guid_timeout_s)))


def _beyond(values: list[float], limit: float) -> bool:
    """np.max(values) > limit, NaN included (np.max of a list with a NaN is NaN, never beyond;
    Python's max() would depend on where the NaN is). The values are >= 0, so their sum is NaN
    exactly when one is."""
    return max(values) > limit and not math.isnan(sum(values))


try:
    # the LAPACK gesv gufunc np.linalg.solve calls for a matrix and a vector (so the same
    # bits), without the wrapper's type checks and errstate, which cost twice the solve itself
    from numpy.linalg._umath_linalg import solve1 as _solve1

    def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _solve1(a, b, signature="dd->d")
except ImportError:   # (a numpy without it)
    _solve = np.linalg.solve


class _RotorMixer:
    """Om (rad/s) of the rotor speeds realising a wrench: mixing.rotor_speeds_from_inputs (its
    solve, clip and sqrt written here on floats) then mixing.rotor_residual itself, the same operations (so the same bits: a rotor at its minimum speed
    makes sqrt amplify any rounding difference of its squared speed to ~1e-6 rad/s) with the
    vehicle's mixer matrix and rotor signs built once instead of per frame."""

    def __init__(self, vehicle: VehicleParams):
        self.m = mixing.mixer_matrix(vehicle)
        np.linalg.inv(self.m)     # LinAlgError here for a singular mixer, as solve would per frame
        self.w2_min = vehicle.rotor_speed_min_rad_s**2
        self.w2_max = vehicle.rotor_speed_max_rad_s**2
        self.vehicle = vehicle

    def residual(self, wrench) -> float:
        w2 = _solve(self.m, np.asarray(wrench, dtype=float)[:4])
        lo, hi = self.w2_min, self.w2_max
        # np.clip and np.sqrt on floats (sqrt is correctly rounded in both)
        w = [math.sqrt(min(max(v, lo), hi)) for v in w2.tolist()]
        return mixing.rotor_residual(w, self.vehicle)


@dataclass
class LoopStats:
    measurements: int = 0
    observer_steps: int = 0
    observer_resets: int = 0
    observer_faults: int = 0
    control_faults: int = 0          # observer faults while controlling
    setpoints: int = 0
    hover_setpoints: int = 0
    skipped_no_position: int = 0
    controller_errors: int = 0
    sparse_steps: int = 0            # answered with a hover setpoint: telemetry too sparse
    resent_setpoints: int = 0        # the answer to a frame the autopilot sent again
    autopilot_resets: int = 0        # resets of the autopilot's own estimate seen
    # tracking (measured position - reference) and estimate - autopilot, sums of squares
    track_sq: np.ndarray = field(default_factory=lambda: np.zeros(3))
    track_n: int = 0
    est_sq: np.ndarray = field(default_factory=lambda: np.zeros(S.N_STATE))
    est_n: np.ndarray = field(default_factory=lambda: np.zeros(S.N_STATE))

    def tracking_rms(self) -> np.ndarray:
        return np.sqrt(self.track_sq / self.track_n) if self.track_n else np.full(3, np.nan)

    def est_rms(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.est_n > 0, np.sqrt(self.est_sq / np.maximum(self.est_n, 1)), np.nan)


class CompanionLoop:
    """See the module docstring.

    observer      built observer (mavobs.observers contract)
    vehicle       VehicleParams (rotor model for servo inputs, hover thrust)
    controller    built controller, or None (monitor)
    thrust        ThrustModel start (MOT_THST_HOVER, angle boost), needed to control
    hover         HoverThrust refiner (None: fixed hover throttle)
    log           object with ``row(loop, meas, est, sp)`` or None
    on_event      callable(str) for fault / phase messages
    """

    def __init__(self, observer, vehicle: VehicleParams, controller=None, mission: MissionRunner | None = None,
                 thrust: ThrustModel | None = None, hover: HoverThrust | None = None,
                 config: LoopConfig = LoopConfig(), builder: MeasurementBuilder | None = None,
                 log=None, on_event=None, on_phase=None):
        self.observer = observer
        self.mask = np.asarray(observer.mask, dtype=bool)
        self.vehicle = vehicle
        self.controller = controller
        self.mission = mission
        self.thrust = thrust
        self.hover = hover
        self.config = config
        self.builder = builder or MeasurementBuilder()
        self.log = log
        self.on_event = on_event or (lambda text: None)
        self.on_phase = on_phase or (lambda phase: None)
        self.stats = LoopStats()
        self.period_us = int(round(1e6 / config.rate_hz))
        self.hover_u = np.array([vehicle.hover_thrust_n, 0.0, 0.0, 0.0, 0.0])
        # per-frame constants (the divergence check and the rotor mixing run on floats)
        self._pos_idx = [i for i in range(S.N_STATE)[S.POS] if self.mask[i]]
        self._att_idx = [i for i in range(S.N_STATE)[S.ATT] if self.mask[i]]
        self._att_set = frozenset(range(S.N_STATE)[S.ATT])
        self._mixer = _RotorMixer(vehicle) if vehicle.frame in mixing.LAYOUTS else None
        # state
        self.initialised = False
        self.segment = -1
        self.last_meas: Measurement | None = None
        self.est = None
        self.u_servo: np.ndarray | None = None
        self.u_servo_t_us = None
        self.u_cmd: np.ndarray | None = None
        self.controlling = False
        self.gave_up = False
        self.lost_track: str | None = None      # why control was declared lost (see LoopConfig)
        self.paused_for_link = False
        self._ctrl_since_us: int | None = None
        self._track_last_us: int | None = None
        self._far: collections.deque = collections.deque()   # (t_us, dt_s) of samples too far
        self._far_s = 0.0
        self._sparse_said = 0
        self.paused_until_us: int | None = None
        self.next_send_us: int | None = None
        self.last_ctrl_us: int | None = None
        self.t_ctrl0_us: int | None = None
        self.last_sp: Setpoint | None = None
        self.last_ref = None
        self.last_cmd = None
        self._starting = False
        self.last_u = None
        self.att_target = None   # newest ATTITUDE_TARGET seen (thrust actually applied)
        self._phase_index = -1
        #: resets of the autopilot's own estimate (EKF lane switch, yaw re-alignment): found
        #: in the measurements and its STATUSTEXTs; each restarts the observer (a step of the
        #: estimate is not motion) and moves the mission's reference with it
        self.resets = ResetDetector()
        self.autopilot_resets: list = []

    # -- control on/off ----------------------------------------------------------------
    def start_control(self) -> None:
        """Begin the mission at the newest measurement (observer reset there)."""
        if self.controller is None or self.mission is None or self.thrust is None:
            raise RuntimeError("control needs a controller, a mission and a thrust model")
        m = self.last_meas
        if m is None:
            raise RuntimeError("no telemetry yet")
        self._reset_observer(m, "control start")
        self.controller.reset()
        self._phase_index = -1
        # the observer converges for settle_s under level hover setpoints; the mission (and
        # its clock) starts after that, where the vehicle then is
        self.paused_until_us = m.t_us + int(self.config.settle_s * 1e6)
        self.paused_for_link = False
        self.t_ctrl0_us = self.paused_until_us
        self._starting = True
        self.next_send_us = None       # the first controlled sample sends and anchors the grid
        self.last_ctrl_us = None
        self.controlling = True
        self.gave_up = False
        self.lost_track: str | None = None      # why control was declared lost (see LoopConfig)
        self._ctrl_since_us: int | None = None
        self._track_last_us: int | None = None
        self._far: collections.deque = collections.deque()   # (t_us, dt_s) of samples too far
        self._far_s = 0.0

    def stop_control(self) -> None:
        self.controlling = False
        self.next_send_us = None

    @property
    def mission_pending(self) -> bool:
        """Control started but the mission not yet: settling, or waiting for telemetry dense
        enough to fly on."""
        return self.controlling and self._starting

    @property
    def mission_time_s(self) -> float:
        if self.t_ctrl0_us is None or self.last_meas is None:
            return 0.0
        return (self.last_meas.t_us - self.t_ctrl0_us) * 1e-6

    @property
    def mission_done(self) -> bool:
        return self.mission is not None and self.mission.done

    # -- the per-message step ----------------------------------------------------------------
    def feed(self, msg) -> Setpoint | None:
        t = msg.get_type()
        if t == "SERVO_OUTPUT_RAW":
            if self.builder.sysid is None or msg.get_srcSystem() == self.builder.sysid:
                u = inputs_from_servo(msg, self.vehicle, self.config.thrust_expo)
                if u is not None:
                    self.u_servo = u
                    self.u_servo_t_us = self.last_meas.t_us if self.last_meas is not None else None
            return None
        if t == "ATTITUDE_TARGET":
            self.att_target = msg
            return None
        if t == "STATUSTEXT":
            if self.last_meas is not None and (self.builder.sysid is None
                                               or msg.get_srcSystem() == self.builder.sysid):
                text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "ignore")
                self.resets.on_statustext(text, self.last_meas.t_us)
            return None
        n_dup = self.builder.stats.duplicates
        meas = self.builder.feed(msg)
        if meas is None:
            if self.builder.stats.duplicates != n_dup:
                return self._answer_again(msg)
            return None
        sp = self.on_measurement(meas)
        later = self.builder.take()      # this ATTITUDE's own, after the one it released
        return sp if later is None else self.on_measurement(later)

    def flush(self) -> Setpoint | None:
        """Answer the ATTITUDE the builder holds for its position (the caller waited long
        enough: the position was lost), with the position there is."""
        meas = self.builder.flush()
        return None if meas is None else self.on_measurement(meas)

    def _answer_again(self, msg) -> Setpoint | None:
        """A copy of a frame at or after the one last answered: a lock-stepped autopilot sends
        the frame it waits on again when no answer came (docs/lockstep.md rules 3a, 3b). Our
        last setpoint is sent again, its time_boot_ms unchanged: for the frame we answered, the
        answer was lost and this is it; for a later frame we were not due at, it tells the
        autopilot we are alive and to wait on its next frame (its period estimate, from our
        last two setpoints, was short: control start at 30 Hz waited on +20 ms, we send every
        30). A copy of an older frame is not answered."""
        sp = self.last_sp
        tb = getattr(msg, "time_boot_ms", None)
        if not self.controlling or sp is None or self.gave_up or tb is None or tb < sp.time_boot_ms:
            return None
        self.stats.resent_setpoints += 1
        return sp

    def _servo_fresh(self) -> bool:
        if self.u_servo is None or self.u_servo_t_us is None or self.last_meas is None:
            return False
        return self.last_meas.t_us - self.u_servo_t_us <= SERVO_FRESH_US

    def _input(self) -> np.ndarray:
        u = self._raw_input()
        # the papers' model has no ground contact: a vehicle idling or disarmed on the ground
        # (thrust under GROUND_THRUST of hover) would be "seen" in free fall, a fake ~1 m/s
        # descent estimate; the hover input stands for the ground's reaction (as replay does)
        if u[S.U_THRUST] < GROUND_THRUST * self.vehicle.hover_thrust_n:
            return self.hover_u
        return u

    def _raw_input(self) -> np.ndarray:
        src = self.config.inputs
        if src in ("servo", "auto") and self._servo_fresh():
            return self.u_servo
        if src == "servo" and self.u_servo is not None:
            return self.u_servo
        if self.controlling and self.u_cmd is not None:
            return self.u_cmd
        return self.u_servo if self.u_servo is not None else self.hover_u

    def _x0(self, m: Measurement) -> np.ndarray:
        x0 = np.zeros(S.N_STATE)
        ok = self.mask & np.isfinite(m.values)
        x0[ok] = m.values[ok]
        return x0

    def _reset_observer(self, m: Measurement, why: str) -> None:
        self.observer.reset(self._x0(m))
        self.stats.observer_resets += 1
        self.initialised = True
        self.segment = m.segment
        self.est = None

    def _pause(self, m: Measurement, why: str, link: bool = False) -> None:
        """Stop the setpoints for resume_after_s; ``link``: the pause is for lost telemetry (a
        gap, a reboot), when the autopilot, not we, flies the vehicle meanwhile."""
        if not self.controlling:
            return  # counted in the builder's / loop's stats; reported only while flying
        self.on_event(why)
        if self.controlling:
            self.paused_until_us = m.t_us + int(self.config.resume_after_s * 1e6)
            self.paused_for_link = link

    @property
    def flown_by_us(self) -> bool:
        """Our setpoints fly the vehicle now, or would but for a pause of our own making (an
        observer fault, a refused controller step): not while the autopilot flies it after lost
        telemetry, nor before control or after giving up."""
        return (self.controlling and not self.gave_up
                and (self.paused_until_us is None or not self.paused_for_link))

    def on_measurement(self, m: Measurement) -> Setpoint | None:
        self.stats.measurements += 1
        self.last_meas = m
        y = m.values
        if not m.have[self.mask].all():
            self.stats.skipped_no_position += 1
            return None
        jump = self.resets.update(m)
        if jump is not None:
            self._on_autopilot_reset(m, jump)
        if self.controller is not None and not self.controlling:
            return None   # control mode before/after the mission: the observer starts with it
        if self.initialised and m.segment != self.segment:
            self._pause(m, link=True, why=f"autopilot rebooted (time_boot_ms went back): observer reset at "
                        f"t={m.t_us * 1e-6:.2f} s")
            self.initialised = False
        elif self.initialised and (m.gap or m.dt_s is None):
            self._pause(m, link=True, why=f"telemetry gap before t={m.t_us * 1e-6:.2f} s "
                        f"(telemetry time): observer reset")
            self.initialised = False
        if not self.initialised:
            # (re)start from a sample whose measured channels are all fresh: after a gap the
            # ATTITUDE that ends it may still carry the position from before
            if m.fresh[self.mask].all() or self.stats.observer_resets == 0:
                self._reset_observer(m, "start")
            return self._answer_unflown(m)
        u = self._input()
        self.last_u = u
        try:
            est = self.observer.step(y, u, m.dt_s)
        except ValueError as exc:  # ObserverInputError is a ValueError
            self._observer_fault(m, f"observer refused a sample ({exc})")
            return self._answer_unflown(m)
        self.stats.observer_steps += 1
        bad = self._diverged(est.x, y)
        if bad:
            self._observer_fault(m, f"observer {bad}")
            return self._answer_unflown(m)
        self.est = est
        if self.controlling or self.controller is None:
            self._score(est.x, y)   # control mode: scored while flying the mission only
        sp = None
        if self.controlling:
            sp = self._control(m, est)
        if self.log is not None:
            self.log.row(self, m, est, sp)
        return sp

    def _on_autopilot_reset(self, m: Measurement, jump) -> None:
        """The autopilot's estimate stepped (``jump``: estimator_reset.Reset): not motion and
        not a divergence. The observer restarts at the new estimate; while flying, the
        reference moves by the step (ArduCopter moves its own targets likewise), so the
        vehicle does not fly it, and the step is not counted as a tracking error."""
        self.stats.autopilot_resets += 1
        self.autopilot_resets.append(jump)
        d = jump.dpos_m
        self.on_event(f"autopilot's estimate reset at t={m.t_us * 1e-6:.2f} s ({jump.cause}): "
                      f"position {d[0]:+.2f} {d[1]:+.2f} {d[2]:+.2f} m, yaw "
                      f"{math.degrees(jump.dyaw_rad):+.1f} deg; observer restarted"
                      + (", reference moved with it" if self.controlling else ""))
        if self.initialised and m.fresh[self.mask].all():
            self._reset_observer(m, "autopilot reset")
        else:
            self.initialised = False      # restarted at the next sample whose channels are fresh
        if self.controlling and self.mission is not None:
            self.mission.shift(d, jump.dyaw_rad)
            self._far.clear()
            self._far_s = 0.0

    def _answer_unflown(self, m: Measurement) -> Setpoint | None:
        """A frame the controller cannot fly on (observer reset after a gap, a reboot or a
        fault) still gets its level hover setpoint when one is due: a lock-stepped autopilot
        waits for the answer to exactly that frame (docs/lockstep.md item 3), and without one
        it stalled 1 s, dropped us from lock-step and we reported our own silence as
        "telemetry stale" (2 runs in 5 at control start, where the 4 Hz set-up telemetry
        trips the gap detector, and after every observer fault)."""
        if not self.controlling or self.gave_up or self.thrust is None:
            return None
        if self.next_send_us is not None and m.t_us < self.next_send_us:
            return None
        self.next_send_us = m.t_us + self.period_us - self.period_us // 4
        return self._hover_setpoint(m)

    def _diverged(self, x: np.ndarray, y: np.ndarray) -> str | None:
        """Why the estimate ``x`` has diverged from the measurement ``y``, or None. On Python
        floats (numpy on these 3-vectors was 13 % of a frame); np.max's rule that a NaN
        compares as not beyond the limit is kept (_beyond)."""
        c = self.config
        xl = x.tolist()
        for v in xl:
            if not math.isfinite(v):
                return "estimate is NaN or inf"
        yl = y.tolist()
        if self._pos_idx and _beyond([abs(xl[i] - yl[i]) for i in self._pos_idx], c.divergence_pos_m):
            return f"diverged: position off the measurement by more than {c.divergence_pos_m:g} m"
        if self._att_idx:
            d = [0.0, 0.0, 0.0]
            i0 = S.ATT.start
            for i in self._att_idx:
                d[i - i0] = abs(wrap_pi(xl[i] - yl[i]))
            if _beyond(d, c.divergence_att_rad):
                k = d.index(max(d))
                return (f"diverged: {S.STATE_NAMES[S.PHI + k]} {d[k]:.2f} rad off the measurement "
                        f"(limit {c.divergence_att_rad:g})")
        if max(abs(v) for v in xl[S.VEL]) > c.divergence_vel_m_s:
            return f"diverged: velocity estimate beyond {c.divergence_vel_m_s:g} m/s"
        if max(abs(v) for v in xl[S.RATE]) > c.divergence_rate_rad_s:
            return f"diverged: rate estimate beyond {c.divergence_rate_rad_s:g} rad/s"
        return None

    def _observer_fault(self, m: Measurement, why: str) -> None:
        self.stats.observer_faults += 1
        if self.controlling:
            self.stats.control_faults += 1
        ctrl = self.controlling and not self.gave_up
        if ctrl and self.stats.control_faults >= self.config.max_faults:
            self.gave_up = True
            self.on_event(f"{why} at t={m.t_us * 1e-6:.2f} s: {self.stats.control_faults} "
                          "observer faults, control given up")
        elif ctrl:
            self._pause(m, f"{why} at t={m.t_us * 1e-6:.2f} s: setpoints stopped, observer reset")
        else:
            self.on_event(f"{why} at t={m.t_us * 1e-6:.2f} s: observer reset")
        self._reset_observer(m, "fault")

    def _score(self, x: np.ndarray, y: np.ndarray) -> None:
        """est_sq[ok] += d[ok]**2, est_n[ok] += 1 with ok = y finite and d = x - y (angles
        wrapped), on floats (the numpy form was ~15 small-array calls a frame); adding 0.0 where
        y is not finite leaves a sum unchanged."""
        xl, yl = x.tolist(), y.tolist()
        sq = [0.0] * S.N_STATE
        n = [0.0] * S.N_STATE
        for i in range(S.N_STATE):
            yv = yl[i]
            if math.isfinite(yv):
                d = xl[i] - yv
                if i in self._att_set:
                    d = wrap_pi(d)
                sq[i] = d * d
                n[i] = 1.0
        self.stats.est_sq += sq
        self.stats.est_n += n

    # -- control -------------------------------------------------------------------------
    def _control(self, m: Measurement, est) -> Setpoint | None:
        if self.gave_up:
            return None
        if self.next_send_us is None:
            self.next_send_us = m.t_us
        if m.t_us < self.next_send_us:
            return None
        # the next setpoint is due one period (less a quarter, for telemetry stamps that
        # jitter about the grid) after this one: re-anchored on every send, so after a lost
        # frame the gap between two setpoints is never shorter than that. A lock-stepped
        # autopilot estimates our period from our last two setpoints and waits for the frame
        # one period on (docs/lockstep.md item 3); with a fixed grid a late send followed by an
        # on-grid one looked like a shorter period and it waited for a frame we never answer.
        self.next_send_us = m.t_us + self.period_us - self.period_us // 4
        if m.dt_s is not None and m.dt_s > self.config.max_control_dt_s:
            self.stats.sparse_steps += 1
            # (not said while control is starting: the set-up's 4 Hz is still what arrives
            # until the rate request for flight takes effect; START_WAIT_S bounds that wait)
            self._sparse_said += 0 if self._starting else 1
            if not self._starting and self._sparse_said in (1, 10, 100, 1000, 10000):
                self.on_event(f"telemetry too sparse to fly on ({m.dt_s * 1e3:.0f} ms between "
                              f"samples at t={m.t_us * 1e-6:.2f} s): level hover setpoint "
                              f"({self.stats.sparse_steps} so far)")
            return self._hover_setpoint(m)
        if self.paused_until_us is not None:
            if m.t_us < self.paused_until_us:
                return self._hover_setpoint(m)
            self.paused_until_us = None
            if self._starting:
                self._starting = False
                self.t_ctrl0_us = m.t_us
                self.mission.start(0.0, m.values[S.POS], float(m.values[S.PSI]))
            else:
                self.on_event(f"control resumed at t={m.t_us * 1e-6:.2f} s")
            self._ctrl_since_us = m.t_us
            self._far.clear()
            self._far_s = 0.0
            self.controller.reset()
            self.last_ctrl_us = None
        t_s = (m.t_us - self.t_ctrl0_us) * 1e-6
        ref = self.mission.reference(t_s)
        if self.mission.index != self._phase_index:
            self._phase_index = self.mission.index
            self.on_phase(self.mission.phase)
        if ref is None:
            return None
        dt = self.period_us * 1e-6 if self.last_ctrl_us is None else (m.t_us - self.last_ctrl_us) * 1e-6
        self.last_ctrl_us = m.t_us
        if self.hover is not None:
            prev = self.last_sp if self.last_ref is not None else None
            if prev is not None:
                c = math.cos(m.values[S.PHI]) * math.cos(m.values[S.THETA])
                a_pred = prev.thrust_n * c / self.vehicle.mass_kg - self.vehicle.g_m_s2
                self.hover.update(dt, a_pred, float(m.values[S.VZ]))
            else:
                self.hover.reset_accel()
                self.hover.update(dt, 0.0, float(m.values[S.VZ]))
            thrust = ThrustModel(self.hover.value, self.thrust.hover_thrust_n, self.thrust.angle_boost)
        else:
            thrust = self.thrust
        try:
            cmd = self.controller.update(t_s, est.x, ref, dt)
            prev = self.last_sp.body_rates_frd if self.last_sp is not None else None
            sp = build_setpoint(cmd, m.t_us // 1000, thrust, self.config.limits, self.config.rate_ff,
                                prev_rates_frd=prev, dt_s=dt)
        except ValueError as exc:  # ControllerInputError is a ValueError
            self.stats.controller_errors += 1
            self._pause(m, f"controller refused ({exc}): setpoints stopped")
            return None
        u = np.empty(S.N_INPUT)
        u[:4] = cmd.wrench
        u[S.U_THRUST] = sp.thrust_n
        if self._mixer is not None:
            u[S.U_OMEGA_R] = self._mixer.residual(cmd.wrench)
        else:   # no rotor layout: mixing says so (ConfigError), as before
            w = mixing.rotor_speeds_from_inputs(cmd.wrench, self.vehicle)
            u[S.U_OMEGA_R] = mixing.rotor_residual(w, self.vehicle)   # the layout w was solved in
        self.u_cmd = u
        self.last_ref, self.last_cmd, self.last_sp = ref, cmd, sp
        e = m.values[S.POS] - ref.pos_m
        self.stats.track_sq += e * e
        self.stats.track_n += 1
        self.stats.setpoints += 1
        self._check_track(m, e)
        return sp

    def _check_track(self, m: Measurement, e: np.ndarray) -> None:
        """Control lost (see LoopConfig.max_track_error_m): farther than the bound for
        ``track_hold_s`` in all within the last ``3 track_hold_s`` (so a growing swing, in and
        out of the bound, counts as well as a steady drift); sets :attr:`lost_track`."""
        cfg = self.config
        lim = cfg.max_track_error_m
        if lim <= 0 or self.lost_track is not None or self._ctrl_since_us is None:
            return
        prev, self._track_last_us = self._track_last_us, m.t_us
        if m.t_us - self._ctrl_since_us < cfg.track_grace_s * 1e6:
            self._far.clear()
            self._far_s = 0.0
            return
        err = math.sqrt(float(e.dot(e)))   # = np.linalg.norm(e), without its checks
        if math.isfinite(err) and err > lim and prev is not None and m.t_us > prev:
            dt = min(m.t_us - prev, 200_000) * 1e-6
            self._far.append((m.t_us, dt))
            self._far_s += dt
        window_us = 3.0 * cfg.track_hold_s * 1e6
        while self._far and self._far[0][0] < m.t_us - window_us:
            self._far_s -= self._far.popleft()[1]
        if self._far_s >= cfg.track_hold_s - 1e-9:
            self.lost_track = (f"control lost: the vehicle was more than {lim:g} m from the "
                               f"reference for {self._far_s:.1f} s of the last "
                               f"{3.0 * cfg.track_hold_s:g} s (now {err:.1f} m, "
                               f"t={m.t_us * 1e-6:.2f} s)")

    def _hover_setpoint(self, m: Measurement) -> Setpoint:
        """Level attitude at the measured heading, hover thrust: what is sent while the
        observer (re)converges (control start, after a gap or an observer fault), instead of
        leaving the autopilot on the last setpoint until its GUID_TIMEOUT."""
        mg = self.vehicle.hover_thrust_n
        psi = float(m.values[S.PSI]) if np.isfinite(m.values[S.PSI]) else 0.0
        cmd = Command(np.array([mg, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, psi]), np.zeros(3), mg)
        h = self.hover.value if self.hover is not None else self.thrust.hover_thrust_norm
        thrust = ThrustModel(h, self.thrust.hover_thrust_n, self.thrust.angle_boost)
        sp = build_setpoint(cmd, m.t_us // 1000, thrust, self.config.limits, rate_ff=False)
        self.u_cmd = self.hover_u.copy()
        self.last_sp, self.last_ref, self.last_cmd = sp, None, cmd
        self.stats.setpoints += 1
        self.stats.hover_setpoints += 1
        return sp

    def warm_up(self) -> None:
        """One observer and controller step on a hover state (compiles numba kernels before a
        lock-stepped autopilot would wait for us), then reset."""
        x0 = S.hover_state((0.0, 0.0, 1.0))
        self.observer.reset(x0)
        for _ in range(3):
            self.observer.step(x0, self.hover_u, 0.01)
        self.observer.reset(x0)
        if self.controller is not None:
            from mavobs.trajectories import make_trajectory
            ref = make_trajectory("hold", start_m=(0.0, 0.0, 1.0)).sample(0.0)
            self.controller.reset()
            self.controller.update(0.0, x0, ref, 0.02)
            self.controller.reset()
