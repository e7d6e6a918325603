"""Decoded tlog messages -> one :class:`Track` of measurements per vehicle (system id).

Every vehicle in the log gets its own :class:`~mavobs.mavlink.measurement.MeasurementBuilder`
(the companion's telemetry -> measurement path: time from ``time_boot_ms``, reboots start a
segment, gaps flagged, LOCAL_POSITION_NED or GLOBAL_POSITION_INT about the first fix), with
``unwrap_yaw=True`` so an observer never sees a 2 pi step of psi.

Inputs seen at each measurement (the latest before it, held):

- SERVO_OUTPUT_RAW (port 0, servo1..4) through the vehicle's rotor model
  (:func:`~mavobs.mavlink.measurement.inputs_from_servo`) with ArduCopter's thrust curve
  MOT_THST_EXPO (given, else from the log's PARAM_VALUE, else 0): u (5,);
- ATTITUDE_TARGET thrust (:func:`~mavobs.mavlink.measurement.inputs_from_attitude_target`,
  hover at the vehicle's ``hover_throttle``): thrust only, torques 0.

Flight phase at each measurement (held from the latest message, see :mod:`mavobs.replay.phases`):
the vehicle's HEARTBEAT base_mode armed flag, EXTENDED_SYS_STATE.landed_state, and a crash
STATUSTEXT (ArduCopter's "Crash: Disarming", :data:`CRASH_TEXT`) that holds until the next arming.
A STATUSTEXT or HEARTBEAT carries no time_boot_ms: its time is that of the vehicle's latest
measurement. Resets of the autopilot's own estimate: every measurement, STATUSTEXT and
ODOMETRY.reset_counter goes through a :class:`~mavobs.mavlink.estimator_reset.ResetDetector`;
``Track.est_reset`` marks the sample after each reset, ``Track.autopilot_resets`` lists them.

:func:`select_track` picks the vehicle by system id, or names the candidates when the log
holds several and none was asked for.
"""

from __future__ import annotations

import re
from array import array
from dataclasses import dataclass, field

import numpy as np

from mavobs.mavlink.estimator_reset import Reset, ResetDetector
from mavobs.mavlink.requests import mode_name
from mavobs.mavlink.measurement import (MeasurementBuilder, servo_vehicle, TelemetryStats,
                                        inputs_from_attitude_target)
from mavobs.model import state as S
from mavobs.model.mixing import ARDUCOPTER_THST_EXPO
from mavobs.mavlink.vehicle_types import NON_VEHICLE_TYPES
from mavobs.model.params import VehicleParams
from mavobs.replay.reader import ReplayError
from mavobs.replay.servo_inputs import servo_inputs

#: a system id needs this many accepted ATTITUDE messages to count as a vehicle
MIN_ATTITUDE = 10
_MAV_TYPES = {1: "fixed wing", 2: "quadrotor", 3: "coaxial", 4: "helicopter", 13: "hexarotor",
              14: "octorotor", 15: "tricopter", 6: "GCS"}
_AUTOPILOTS = {3: "ArduPilot", 12: "PX4", 0: "generic", 8: "none"}
MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_INVALID = 8
#: PX4's THR_MDL_FAC default: a linear thrust model (ArduCopter's MOT_THST_EXPO is 0.65)
PX4_THR_MDL_FAC = 0.0
THRUST_CURVE_PARAMS = ("MOT_THST_EXPO", "THR_MDL_FAC")
FRAME_PARAMS = ("FRAME_CLASS", "FRAME_TYPE", "FRAME")
MAV_TYPE_QUADROTOR = 2
_WANTED = frozenset(("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "HEARTBEAT",
                     "SERVO_OUTPUT_RAW", "ATTITUDE_TARGET", "PARAM_VALUE", "STATUSTEXT",
                     "EXTENDED_SYS_STATE", "ODOMETRY"))
#: the types whose records go to the measurement builder (ATTITUDE makes a sample)
_STATE_TYPES = frozenset(("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"))
#: MAV_MODE_FLAG_SAFETY_ARMED in HEARTBEAT.base_mode
ARMED_FLAG = 128
#: a STATUSTEXT that says the vehicle crashed: ArduCopter's crash check ("Crash: Disarming",
#: 4.x "Crash: Disarming: AngErr=..."), PX4's "... crash detected ..." / "Free fall detected"
CRASH_TEXT = re.compile(r"^Crash\b|crash detected|free ?fall detected", re.IGNORECASE)
_POS_CODES = {"none": 0, "local": 1, "global": 2}
POS_NAMES = ("none", "local", "global")


@dataclass
class _Acc:
    """Growing per-vehicle columns, compact (about 150 bytes a sample, so hour-long 50 Hz logs
    fit): floats and flags in flat arrays, inputs as indices into the distinct input vectors."""

    builder: MeasurementBuilder
    t_us: array = field(default_factory=lambda: array("q"))
    segment: array = field(default_factory=lambda: array("l"))
    gap: bytearray = field(default_factory=bytearray)
    values: array = field(default_factory=lambda: array("d"))
    fresh: bytearray = field(default_factory=bytearray)
    have: bytearray = field(default_factory=bytearray)
    pos_src: bytearray = field(default_factory=bytearray)
    u_target: array = field(default_factory=lambda: array("l"))
    inputs: list = field(default_factory=list)
    servo_i: int = -1                   # index into servo_pwm (4 per entry), -1 none
    servo_pwm: array = field(default_factory=lambda: array("l"))
    u_servo_pwm: array = field(default_factory=lambda: array("l"))
    thrust_expo: float | None = None    # MOT_THST_EXPO or THR_MDL_FAC from the log's PARAM_VALUE
    thrust_expo_param: str = ""
    frame_params: dict = field(default_factory=dict)   # FRAME_CLASS, FRAME_TYPE, FRAME (<= 3.4)
    target_i: int = -1
    servo_msg: object = None            # latest SERVO_OUTPUT_RAW not yet converted
    n_servo: int = 0
    n_target: int = 0
    # flight phase, per sample: armed -1 unknown / 0 / 1, landed_state (MAV_LANDED_STATE, 0
    # unknown), crashed 0/1; and the current values, held from the latest message
    armed: array = field(default_factory=lambda: array("b"))
    landed: bytearray = field(default_factory=bytearray)
    crashed: bytearray = field(default_factory=bytearray)
    armed_now: int = -1
    landed_now: int = 0
    crashed_now: int = 0
    events: list = field(default_factory=list)      # (t_us, what) arming, disarming, crash texts
    detector: ResetDetector = field(default_factory=ResetDetector)
    est_reset: bytearray = field(default_factory=bytearray)
    resets: list = field(default_factory=list)      # Reset, in time order
    odo_counter: int | None = None
    last_t_us: int = 0                              # the latest measurement's time
    modes: list = field(default_factory=list)       # (t_us, name) at each change of flight mode
    mode_now: str | None = None

    def add_input(self, u) -> int:
        if u is None:
            return -1
        self.inputs.append(np.asarray(u, dtype=float))
        return len(self.inputs) - 1


@dataclass
class Track:
    """One vehicle's measurements, N samples (one per accepted ATTITUDE).

    t_us (N,) int64 autopilot time; segment (N,) int; gap (N,) bool; values/fresh/have (N, 12)
    as :class:`~mavobs.mavlink.measurement.Measurement`; pos_src (N,) int (POS_NAMES index);
    u_servo, u_target (N, 5) inputs held from the latest message (NaN before the first).
    """

    sysid: int
    t_us: np.ndarray
    segment: np.ndarray
    gap: np.ndarray
    values: np.ndarray
    fresh: np.ndarray
    have: np.ndarray
    pos_src: np.ndarray
    u_servo: np.ndarray
    u_target: np.ndarray
    n_servo: int
    n_target: int
    stats: TelemetryStats
    heartbeat: tuple[int, int] | None = None   # (MAV_TYPE, MAV_AUTOPILOT) of its last HEARTBEAT
    thrust_expo: float = 0.0                   # thrust curve used for the servo inputs
    thrust_expo_source: str = ""
    frame: str = ""                            # rotor layout used for the servo inputs
    frame_source: str = ""
    armed: np.ndarray | None = None            # (N,) int -1 unknown, 0, 1 (HEARTBEAT)
    landed_state: np.ndarray | None = None     # (N,) int MAV_LANDED_STATE, 0 unknown
    crashed: np.ndarray | None = None          # (N,) bool after a crash text, until re-armed
    phase_events: list = field(default_factory=list)   # (t_us, text): arm, disarm, crash
    est_reset: np.ndarray | None = None        # (N,) bool the sample after an estimate reset
    autopilot_resets: list = field(default_factory=list)   # Reset (mavobs.mavlink.estimator_reset)
    modes: list = field(default_factory=list)  # (t_us, name): the flight mode from each change on

    @property
    def n(self) -> int:
        return int(self.t_us.size)

    def describe(self) -> str:
        what = ""
        if self.heartbeat is not None:
            t, a = self.heartbeat
            what = f", {_AUTOPILOTS.get(a, f'autopilot {a}')} {_MAV_TYPES.get(t, f'type {t}')}"
        return f"sysid {self.sysid}: {self.n} ATTITUDE{what}"


class Collector:
    """Feed it every decoded message (:meth:`feed`); :meth:`tracks` builds the arrays."""

    def __init__(self, vehicle: VehicleParams, position_source: str = "auto", gap_s: float = 1.0,
                 thrust_expo: float | None = None):
        self.vehicle = vehicle
        self.thrust_expo = thrust_expo      # None: MOT_THST_EXPO from the log, else ArduCopter's 0.65
        self.position_source = position_source
        self.gap_s = gap_s
        self._acc: dict[int, _Acc] = {}
        self._hb: dict[int, tuple[int, int]] = {}        # the vehicle's, per system id
        self._hb_other: dict[int, tuple[int, int]] = {}  # a GCS's or companion's

    def _get(self, sysid: int, compid: int | None = None) -> _Acc:
        acc = self._acc.get(sysid)
        if acc is None:
            # locked to the component of the vehicle's first state message (the autopilot;
            # a gimbal or companion of the same system sending ATTITUDE is not mixed in)
            b = MeasurementBuilder(sysid=sysid, compid=compid, position_source=self.position_source,
                                   gap_s=self.gap_s, unwrap_yaw=True, hold="always")
            acc = self._acc[sysid] = _Acc(b)
        elif acc.builder.compid is None and compid is not None:
            acc.builder.compid = compid      # created by an input message: lock now
        return acc

    def feed(self, msg) -> None:
        t = msg._type
        if t in _STATE_TYPES:               # most records: the measurement builder's
            acc = self._get(msg.get_srcSystem(), msg.get_srcComponent())
            m = acc.builder.feed(msg)
            if m is not None:
                self._add(acc, m)
            return
        if t not in _WANTED:
            return
        sysid = msg.get_srcSystem()
        if t == "HEARTBEAT":
            # a companion shares its vehicle's system id (mavobs run: component 191, MAV_TYPE
            # ONBOARD_CONTROLLER): its heartbeat must not make the system a ground station
            hb = (msg.type, msg.autopilot)
            if msg.type in NON_VEHICLE_TYPES or msg.autopilot == MAV_AUTOPILOT_INVALID:
                self._hb_other[sysid] = hb
            else:
                self._hb[sysid] = hb
                self._on_armed(sysid, msg)
                self._on_mode(sysid, msg)
            return
        if t in ("STATUSTEXT", "EXTENDED_SYS_STATE", "ODOMETRY"):
            acc = self._acc.get(sysid)
            if acc is not None and acc.builder.compid in (None, msg.get_srcComponent()):
                self._on_phase_or_reset(acc, t, msg)
            return
        if t == "SERVO_OUTPUT_RAW":
            if getattr(msg, "port", 0) == 0:
                acc = self._get(sysid)
                acc.n_servo += 1
                acc.servo_msg = msg          # converted when a measurement needs it
            return
        if t == "PARAM_VALUE":
            # ArduCopter's MOT_THST_EXPO and PX4's THR_MDL_FAC are the same curve,
            # thrust = (1 - k) x + k x^2 of the normalised motor command x
            if msg.param_id in THRUST_CURVE_PARAMS and 0.0 <= msg.param_value <= 1.0:
                acc = self._get(sysid)
                acc.thrust_expo, acc.thrust_expo_param = float(msg.param_value), msg.param_id
            elif msg.param_id in FRAME_PARAMS:
                self._get(sysid).frame_params[msg.param_id] = float(msg.param_value)
            return
        if t == "ATTITUDE_TARGET":
            acc = self._get(sysid)
            acc.n_target += 1
            acc.target_i = acc.add_input(
                inputs_from_attitude_target(msg, self.vehicle, self.vehicle.hover_throttle))

    def _on_armed(self, sysid: int, msg) -> None:
        acc = self._get(sysid)
        if acc.builder.compid not in (None, msg.get_srcComponent()):
            return                              # armed state only from the vehicle's autopilot
        armed = 1 if msg.base_mode & ARMED_FLAG else 0
        if armed != acc.armed_now:
            if acc.armed_now != -1 or armed:
                acc.events.append((acc.last_t_us, "armed" if armed else "disarmed"))
            if armed:
                acc.crashed_now = 0             # a new flight
            acc.armed_now = armed

    def _on_mode(self, sysid: int, msg) -> None:
        """The flight mode of the vehicle's HEARTBEAT (mavobs.mavlink.requests.mode_name:
        ArduCopter's numbers or PX4's main/sub modes; a ULog's HEARTBEAT names its nav_state),
        recorded where it changes."""
        acc = self._acc[sysid]
        if acc.builder.compid not in (None, msg.get_srcComponent()):
            return
        name = getattr(msg, "mode_name", None) or mode_name(msg)
        if name != acc.mode_now:
            acc.modes.append((acc.last_t_us, name))
            acc.mode_now = name

    @staticmethod
    def _on_phase_or_reset(acc: _Acc, t: str, msg) -> None:
        if t == "STATUSTEXT":
            text = str(msg.text).rstrip("\x00").strip()
            if CRASH_TEXT.search(text):
                acc.crashed_now = 1
                acc.events.append((acc.last_t_us, text))
            acc.detector.on_statustext(text, acc.last_t_us)
        elif t == "EXTENDED_SYS_STATE":
            acc.landed_now = int(msg.landed_state) if 0 <= msg.landed_state <= 4 else 0
        else:                                   # ODOMETRY: PX4 counts its estimate's resets
            counter = getattr(msg, "reset_counter", None)
            if counter is not None:
                acc.detector.on_reset_counter(int(counter), acc.last_t_us, acc.odo_counter)
                acc.odo_counter = int(counter)

    @staticmethod
    def _add(acc: _Acc, m) -> None:
        acc.last_t_us = m.t_us
        r = acc.detector.update(m)
        acc.est_reset.append(r is not None)
        if r is not None:
            acc.resets.append(r)
        acc.armed.append(acc.armed_now)
        acc.landed.append(acc.landed_now)
        acc.crashed.append(acc.crashed_now)
        acc.t_us.append(m.t_us)
        acc.segment.append(m.segment)
        acc.gap.append(m.gap)
        acc.values.frombytes(np.asarray(m.values, dtype=float).tobytes())
        acc.fresh.extend(m.fresh.tobytes())
        acc.have.extend(m.have.tobytes())
        acc.pos_src.append(_POS_CODES.get(m.position_source, 0))
        if acc.servo_msg is not None:
            sm = acc.servo_msg
            acc.servo_pwm.extend((sm.servo1_raw, sm.servo2_raw, sm.servo3_raw, sm.servo4_raw))
            acc.servo_i = len(acc.servo_pwm) // 4 - 1
            acc.servo_msg = None
        acc.u_servo_pwm.append(acc.servo_i)
        acc.u_target.append(acc.target_i)

    def _servo_vehicle(self, a: _Acc, sysid: int) -> tuple[VehicleParams, str]:
        """The vehicle whose rotor layout reads this log's SERVO_OUTPUT_RAW: from its FRAME_CLASS
        / FRAME_TYPE, or ArduCopter <= 3.4's FRAME (a quad build: FRAME_TYPE took over its
        numbers, 0 plus, 1 X), else ``--vehicle``'s frame. The real 2015 fixture is an X."""
        fp = a.frame_params
        fc, ft = fp.get("FRAME_CLASS"), fp.get("FRAME_TYPE")
        if ft is None and "FRAME" in fp and self._hb.get(sysid, (None,))[0] == MAV_TYPE_QUADROTOR:
            fc, ft = 1.0, fp["FRAME"]
        if ft is None:
            return self.vehicle, f"vehicle {self.vehicle.name}'s, no FRAME_TYPE in the log"
        v, line = servo_vehicle(self.vehicle, fc, ft, monitor=True)
        return v, line

    def _servo_inputs(self, a: _Acc, expo: float, vehicle: VehicleParams) -> np.ndarray:
        """u (N, 5) of each sample's latest SERVO_OUTPUT_RAW through inputs_from_servo (in one
        pass: :func:`mavobs.replay.servo_inputs.servo_inputs`) with the thrust curve known at the end of the log (its PARAM_VALUE may come after the outputs)."""
        pwm = np.asarray(a.servo_pwm, dtype=np.int64).reshape(-1, 4)
        table = np.full((pwm.shape[0] + 1, S.N_INPUT), np.nan)   # last row: none yet
        table[:-1] = servo_inputs(pwm, vehicle, expo)
        return table[np.asarray(a.u_servo_pwm, dtype=np.int64)]

    @staticmethod
    def _inputs(a: _Acc, ix: array) -> np.ndarray:
        table = np.vstack([*a.inputs, np.full(S.N_INPUT, np.nan)])   # index -1: NaN row
        return table[np.asarray(ix, dtype=np.int64)]

    def tracks(self) -> dict[int, Track]:
        out = {}
        for a in self._acc.values():     # the end of the log: an ATTITUDE still held for its position
            m = a.builder.flush()
            if m is not None:
                self._add(a, m)
        for sysid, a in self._acc.items():
            if sysid not in self._hb and sysid in self._hb_other:
                continue
            n = len(a.t_us)
            if self.thrust_expo is not None:
                expo, expo_src = self.thrust_expo, "given"
            elif a.thrust_expo is not None:
                expo, expo_src = a.thrust_expo, f"{a.thrust_expo_param} in the log"
            elif self._hb.get(sysid, (None, None))[1] == MAV_AUTOPILOT_PX4:
                expo, expo_src = PX4_THR_MDL_FAC, "PX4's default THR_MDL_FAC, not in the log"
            else:
                expo, expo_src = ARDUCOPTER_THST_EXPO, "ArduCopter's default, not in the log"
            sv, frame_src = self._servo_vehicle(a, sysid)
            out[sysid] = Track(
                sysid=sysid, t_us=np.frombuffer(a.t_us, dtype=np.int64).copy(),
                segment=np.asarray(a.segment, dtype=int),
                gap=np.frombuffer(bytes(a.gap), dtype=bool).copy(),
                values=np.frombuffer(a.values, dtype=float).reshape(n, S.N_STATE).copy(),
                fresh=np.frombuffer(bytes(a.fresh), dtype=bool).reshape(n, S.N_STATE).copy(),
                have=np.frombuffer(bytes(a.have), dtype=bool).reshape(n, S.N_STATE).copy(),
                pos_src=np.frombuffer(bytes(a.pos_src), dtype=np.uint8).astype(int),
                u_servo=self._servo_inputs(a, expo, sv), u_target=self._inputs(a, a.u_target),
                frame=sv.frame, frame_source=frame_src,
                n_servo=a.n_servo, n_target=a.n_target, stats=a.builder.stats,
                thrust_expo=expo, thrust_expo_source=expo_src,
                heartbeat=self._hb.get(sysid),
                armed=np.frombuffer(a.armed, dtype=np.int8).astype(int),
                landed_state=np.frombuffer(bytes(a.landed), dtype=np.uint8).astype(int),
                crashed=np.frombuffer(bytes(a.crashed), dtype=bool).copy(),
                phase_events=list(a.events),
                est_reset=np.frombuffer(bytes(a.est_reset), dtype=bool).copy(),
                autopilot_resets=list(a.resets),
                modes=list(a.modes),
            )
        return out


def select_track(tracks: dict[int, Track], path: str, sysid: int | None = None) -> Track:
    """The vehicle to replay: ``sysid`` if given, else the only vehicle with at least
    MIN_ATTITUDE ATTITUDE messages; one clear ReplayError naming the candidates otherwise."""
    cands = {s: t for s, t in tracks.items() if t.n >= MIN_ATTITUDE}
    listing = "; ".join(t.describe() for _, t in sorted(cands.items())) or "none"
    if sysid is not None:
        if sysid in tracks and tracks[sysid].n > 0:
            return tracks[sysid]
        raise ReplayError(f"{path}: no ATTITUDE from sysid {sysid}; vehicles in the log: {listing}")
    if not cands:
        raise ReplayError(f"{path}: no vehicle sends ATTITUDE (need {MIN_ATTITUDE}): nothing to replay")
    if len(cands) > 1:
        raise ReplayError(f"{path}: several vehicles ({listing}): choose one with --sysid N")
    return next(iter(cands.values()))
