"""Telemetry -> measurements: the one path from MAVLink messages to observer inputs, shared by
the live companion and tlog replay (a log and a link are read by the same code).

Feed every decoded pymavlink message to :meth:`MeasurementBuilder.feed`; it returns a
:class:`Measurement` on each accepted ATTITUDE (the trigger), else None.

- Time is the autopilot's ``time_boot_ms`` (never the tlog or wall clock): integer
  microseconds ``t_us``. An ATTITUDE older than the last one is out of order (dropped, counted);
  equal time is a duplicate (dropped, counted); a jump back of more than ``reset_back_s`` is a
  reboot and starts a new ``segment``; a forward jump over ``gap_s`` is counted as a gap and
  flagged on the measurement (``gap=True``) so consumers can reset their observer.
- Attitude from ATTITUDE (roll, pitch, yaw, body rates FRD) -> model Euler angles and Euler
  rates (frames.py). Position from LOCAL_POSITION_NED, or from GLOBAL_POSITION_INT about the
  first fix when LOCAL_POSITION_NED is absent, stale or sparse (``position_source='auto'``:
  GLOBAL_POSITION_INT is preferred while it arrives clearly more often than
  LOCAL_POSITION_NED over the last ``RATE_WINDOW_MS``, with hysteresis, so two frames are not
  interleaved and a local position that starts late takes over within seconds); NED -> NWU.
  A jump of GLOBAL_POSITION_INT.alt that the reported vertical speed cannot explain (the
  altitude datum changing, e.g. ArduPilot reporting relative altitude as ``alt`` until the
  EKF origin is set, then AMSL) re-anchors the origin's altitude so the position stays
  continuous (counted as ``datum_jumps``).
- In 'auto', when LOCAL_POSITION_NED goes stale (or sparse) and GLOBAL_POSITION_INT takes over
  from it, the global position is shifted by the local - global offset measured last, until
  local is used again, so the fallback does not step the position by the two frames'
  difference (counted as ``aligned_fallbacks``). A log that is global from the start is not
  shifted. ``source_switches`` counts genuine switches: the segment's first
  LOCAL_POSITION_NED taking over from GLOBAL_POSITION_INT (which often arrives first) is
  start-up, not counted.
- GLOBAL_POSITION_INT.vz is positive down by the spec; a log whose altitude rises while vz
  is positive (ArduCopter 3.2/3.3 sent it positive up) is detected by a vote over clear climbs
  and sinks and the sign is flipped from then on (``global_vz_flipped``).
- Pairing by time: ArduCopter 4.x sends ATTITUDE *before* GLOBAL_POSITION_INT and
  LOCAL_POSITION_NED of the same ``time_boot_ms`` (GCS_MAVLINK::update_send sends a cycle's
  messages in ap_message order: MSG_ATTITUDE 3, MSG_LOCATION 5, MSG_LOCAL_POSITION 56);
  sim_vehicle's old order and some other autopilots send the position first. An ATTITUDE
  whose position of the same instant (within ``PAIR_MS``) is already there is a measurement at
  once; otherwise it may be *held* (``hold``) until the next position in use arrives: that
  position, when of its instant, is paired with it (``pos_t_us == t_us``); a later one, or the
  next ATTITUDE, releases it with the position there was (as without holding): a position can
  return the held ATTITUDE's measurement, and an ATTITUDE that releases one and is not held
  itself (``hold='auto'``) leaves its own for :meth:`take`.
  ``hold='always'`` (logs: holding costs no latency, the result is exact whatever the order)
  holds every ATTITUDE whose position is not there yet; ``hold='auto'`` (live) holds only once
  positions have been seen arriving after their ATTITUDE and the position stream is due at
  this one (its period learnt from its last intervals). Holding starts after ``need``
  positions in a row came after their ATTITUDE (1 at first) and stops at one that came
  before, or after ``MAX_MISSES`` releases in a row without a pair, which also doubles
  ``need`` (up to ``MAX_NEED``): a link whose positions only sometimes follow their ATTITUDE
  (per-packet jitter) stops costing waits. A live caller that waits no longer calls
  :meth:`flush`.
  ``hold='never'``: the latest position, whatever its time.
- ``unwrap_yaw=True`` (optional) keeps psi continuous within a segment instead of wrapped
  to [-pi, pi), for observers that must not see a 2 pi step.
- ``values`` (12,) holds the autopilot's own estimate of every state in model order (its
  positions, velocities, angles and Euler rates): observers read only their measured channels
  from it, scoring uses the rest as the reference. ``fresh`` (12,) marks entries updated since
  the previous measurement; ``have`` (12,) entries received at least once.
- Inputs: :func:`inputs_from_servo` rebuilds u (5,) from SERVO_OUTPUT_RAW through the vehicle's
  rotor model; :func:`inputs_from_attitude_target` gives thrust only from ATTITUDE_TARGET.

Messages from other systems than ``sysid`` (when set) are ignored and counted; messages with
NaN/inf or physically impossible fields (``MAX_*`` bounds) are dropped and counted. Nothing here raises on bad telemetry.
"""

from __future__ import annotations

import bisect
import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from mavobs.mavlink import frames
from mavobs.model import mixing
from mavobs.model import state as S
from mavobs.model.params import VehicleParams

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius, for the local tangent plane about the first fix


@dataclass(frozen=True)
class Measurement:
    """One observer-ready sample.

    t_us     int        autopilot time (time_boot_ms * 1000)
    values   (12,)      autopilot-reported state, model order and frame (NaN where never received)
    fresh    (12,) bool entries updated since the previous measurement
    have     (12,) bool entries received at least once
    segment  int        increments on a time_boot_ms reset (reboot)
    gap      bool       a forward time gap over the threshold preceded this sample
    dt_s     float|None seconds since the previous measurement of the same segment (None first)
    position_source str "local", "global" or "none"
    pos_t_us int|None   time_boot_ms * 1000 of the position in ``values`` (= t_us when paired)
    """

    t_us: int
    values: np.ndarray
    fresh: np.ndarray
    have: np.ndarray
    segment: int
    gap: bool
    dt_s: float | None
    position_source: str
    pos_t_us: int | None = None


@dataclass
class TelemetryStats:
    """Counters of what the builder saw and dropped (per reason)."""

    accepted: Counter = field(default_factory=Counter)
    dropped: Counter = field(default_factory=Counter)
    out_of_order: int = 0       # messages older than the newest of their stream (ATTITUDE, positions)
    duplicates: int = 0
    resets: int = 0
    gaps: int = 0
    other_system: int = 0
    nonfinite: int = 0
    max_gap_s: float = 0.0
    datum_jumps: int = 0
    source_switches: int = 0
    global_vz_flipped: bool = False
    aligned_fallbacks: int = 0
    paired: int = 0       # measurements whose position is of their instant (PAIR_MS)
    held: int = 0         # ATTITUDEs held for the position of their instant
    unpaired: int = 0     # held ones released without it (lost, slower stream, end of log)

    def as_dict(self) -> dict:
        return {
            "accepted": dict(self.accepted), "dropped": dict(self.dropped),
            "out_of_order": self.out_of_order, "duplicates": self.duplicates,
            "resets": self.resets, "gaps": self.gaps, "other_system": self.other_system,
            "nonfinite": self.nonfinite, "max_gap_s": self.max_gap_s,
            "datum_jumps": self.datum_jumps, "source_switches": self.source_switches,
            "global_vz_flipped": self.global_vz_flipped, "aligned_fallbacks": self.aligned_fallbacks,
            "paired": self.paired, "held": self.held, "unpaired": self.unpaired,
        }


def _finite(*vals) -> bool:
    for v in vals:   # (a loop, not all() over a generator: this runs for every message)
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            return False
    return True


#: physical bounds beyond which a field is corrupt or hostile, not a measurement
MAX_ANGLE_RAD = 2 * math.pi + 0.01     # some autopilots report yaw in [0, 2 pi)
MAX_RATE_RAD_S = 100.0                 # ~5700 deg/s, far beyond any multirotor gyro range
MAX_POS_M = 1.0e6                      # local frame extent
MAX_VEL_M_S = 300.0
#: a GLOBAL_POSITION_INT altitude step this much beyond what vz explains is a datum change
DATUM_JUMP_M = 50.0
#: in 'auto', GLOBAL_POSITION_INT wins once it has this many samples and this ratio over local
DENSER_MIN_COUNT = 10
#: GLOBAL_POSITION_INT.vz sign check: votes while both climb rates exceed VZ_SIGN_MIN_M_S over
#: fixes at most VZ_SIGN_MAX_DT_S apart; VZ_SIGN_VOTES net disagreements latch the flip
VZ_SIGN_MIN_M_S = 0.5
VZ_SIGN_MAX_DT_S = 2.0
VZ_SIGN_VOTES = 5
#: until the vote has latched either way, a fix with |vz| over VZ_PROVISIONAL_M_S whose
#: altitude changed by more than VZ_PROVISIONAL_M over the last VZ_SIGN_WINDOW_S gets the sign
#: that change shows; a LOCAL_POSITION_NED (NED by the spec) within ALIGN_MAX_MS moving faster
#: than VZ_SIGN_MIN_M_S votes too (VZ_LOCAL_WEIGHT votes each)
VZ_PROVISIONAL_M_S = 0.2
VZ_PROVISIONAL_M = 0.05
VZ_SIGN_WINDOW_S = 1.0
VZ_LOCAL_WEIGHT = 3
DENSER_RATIO = 1.5
#: ... and LOCAL_POSITION_NED is preferred again once GLOBAL_POSITION_INT is no more than this
#: ratio denser (hysteresis: rates that jitter about one ratio do not flip the source)
BACK_RATIO = 1.1
#: the rates compared are the counts over this much autopilot time, so a LOCAL_POSITION_NED
#: that starts late (ArduCopter 4.x: once its EKF has an origin, 20-45 s after boot) takes
#: over within this time of its start, not after about twice its start delay
RATE_WINDOW_MS = 10_000
#: a local stream whose oldest fix in the window is younger than the window less this is one
#: that began inside it: its rate is compared over its own span
LOCAL_SPAN_SLACK_MS = 500
#: ... and it is judged only once it has lasted this long (a stream in bursts does not flap)
LOCAL_SPAN_MIN_MS = 2_000
#: a LOCAL_POSITION_NED within this many ms after a GLOBAL_POSITION_INT measures their offset
ALIGN_MAX_MS = 500


#: a position within this many ms of an ATTITUDE's time_boot_ms is of the same instant
#: (ArduPilot stamps each message with its send time: a cycle's messages may differ by a ms or two)
PAIR_MS = 5
#: hold='auto': held ATTITUDEs released in a row without their position; then none is held
#: until a position is seen arriving after its ATTITUDE again
MAX_MISSES = 3
MAX_NEED = 64
#: intervals remembered per stream (their minimum is the period: a lost message does not double it)
_IV_N = 8
HOLDS = ("always", "auto", "never")


#: True for every state entry (sliced with S.POS etc. to set the builder's have/fresh lists)
_TRUE = (True,) * S.N_STATE


def _within(vals, bound) -> bool:
    for v in vals:
        if not abs(v) <= bound:
            return False
    return True


class MeasurementBuilder:
    """Stateful telemetry -> :class:`Measurement` converter. See the module docstring.

    sysid, compid    only messages from this source are used (None: the first autopilot seen,
                     i.e. the first HEARTBEAT/ATTITUDE source, is locked in)
    position_source  'auto' | 'local' | 'global'
    gap_s            forward jumps of time_boot_ms beyond this are gaps
    reset_back_s     backward jumps beyond this are reboots (new segment), smaller ones are
                     out-of-order packets (unless RESET_AFTER_BACK come in a row)
    local_stale_s    in 'auto', prefer GLOBAL_POSITION_INT when LOCAL_POSITION_NED is older than this
    unwrap_yaw       keep psi continuous within a segment (default False: wrapped to [-pi, pi))
    hold             'always' (logs) | 'auto' (live) | 'never': pairing by time, module docstring
    pair_ms          a position this close to an ATTITUDE's time_boot_ms is of its instant
    """

    TRIGGER = "ATTITUDE"
    #: this many ATTITUDEs in a row older than the last accepted one mean a reboot, even when
    #: the jump back is small (an autopilot that reboots seconds after boot)
    RESET_AFTER_BACK = 10

    def __init__(self, sysid: int | None = None, compid: int | None = None,
                 position_source: str = "auto", gap_s: float = 1.0, reset_back_s: float = 5.0,
                 local_stale_s: float = 1.0, unwrap_yaw: bool = False, hold: str = "auto",
                 pair_ms: int = PAIR_MS):
        if position_source not in ("auto", "local", "global"):
            raise ValueError(f"position_source '{position_source}': choose auto, local or global")
        if hold not in HOLDS:
            raise ValueError(f"hold '{hold}': choose {', '.join(HOLDS)}")
        self.hold = hold
        self.pair_ms = int(pair_ms)
        #: the held ATTITUDE: (t_ms, gap, dt_s, segment), its angles already in _values
        self._pend: tuple[int, bool, float | None, int] | None = None
        self._pos_ms: int | None = None       # time_boot_ms of the position in _values
        self._pos_iv: list[int] = []          # the position stream's last intervals, ms
        self._att_iv: list[int] = []          # ATTITUDE's
        self._after_run = 0                   # positions in a row that came after their ATTITUDE
        self._need = 1                        # ... needed before holding (doubles on misses)
        self._misses = 0
        self._emit: tuple[int, int | None] | None = None   # last measurement's (t_ms, pos_ms)
        self._ready: Measurement | None = None  # a second measurement one message completed
        self.sysid = sysid
        self.compid = compid
        self.position_source = position_source
        self.gap_s = gap_s
        self.reset_back_s = reset_back_s
        self.local_stale_s = local_stale_s
        self.unwrap_yaw = unwrap_yaw
        self._psi_last: float | None = None
        self._n_local = 0   # accepted in the current segment
        self._n_global = 0
        self._t_local: deque[int] = deque()    # their time_boot_ms over the last RATE_WINDOW_MS
        self._t_global: deque[int] = deque()
        self._global_mode = False               # 'auto' density rule: global is denser
        self._mode_ms = 0                       # ... since this time_boot_ms
        self._last_alt_m: float | None = None
        self._vz_votes = 0
        self._vz_local_voted_ms: int | None = None   # the LOCAL_POSITION_NED that last voted
        self._alt_hist: list[tuple[int, float]] = []   # (time_boot_ms, alt m) over the window
        self._g2l: np.ndarray | None = None   # local - global position offset (NWU, m)
        self._g2l_active: np.ndarray | None = None   # the offset applied during a fallback
        self.stats = TelemetryStats()
        self.segment = 0
        self._values = [math.nan] * S.N_STATE   # a list of floats: made an array per measurement
        self._have = [False] * S.N_STATE    # lists too (slice-set per message)
        self._fresh = [False] * S.N_STATE
        self._last_att_ms: int | None = None
        self._back_run = 0
        self._local_ms: int | None = None
        self._global_ms: int | None = None
        self._origin: tuple[float, float, float] | None = None  # lat, lon (deg), alt (m AMSL)
        self._local_pos: np.ndarray | None = None  # NWU pos (3), vel (3)
        self._global_pos: np.ndarray | None = None
        self._src = "none"

    # -- source filtering ----------------------------------------------------------------
    def _accept_source(self, msg) -> bool:
        try:
            sys_id, comp_id = msg.get_srcSystem(), msg.get_srcComponent()
        except AttributeError:
            return True
        if self.sysid is None:
            t = msg.get_type()
            if t == "HEARTBEAT" and getattr(msg, "type", None) in (6, 18, 26, 27):
                return False  # a GCS / onboard controller / ADSB heartbeat: not the vehicle
            if t in ("HEARTBEAT", "ATTITUDE"):
                self.sysid, self.compid = sys_id, comp_id
            else:
                return False
        if sys_id != self.sysid or (self.compid is not None and comp_id != self.compid):
            self.stats.other_system += 1
            return False
        return True

    # -- per-message handlers ------------------------------------------------------------
    def feed(self, msg) -> Measurement | None:
        """Consume one pymavlink message; return a Measurement when it is an accepted ATTITUDE."""
        t = msg.get_type()
        if t not in ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "HEARTBEAT"):
            return None
        if not self._accept_source(msg):
            return None
        if t == "HEARTBEAT":
            return None
        if t == "LOCAL_POSITION_NED":
            return self._on_local(msg)
        if t == "GLOBAL_POSITION_INT":
            return self._on_global(msg)
        return self._on_attitude(msg)

    def take(self) -> Measurement | None:
        """The second measurement the last :meth:`feed` completed (an ATTITUDE that released
        the held one and was not held itself: ``hold='auto'`` only), else None."""
        m, self._ready = self._ready, None
        return m

    @property
    def pending(self) -> bool:
        """An ATTITUDE is held for the position of its instant."""
        return self._pend is not None

    @property
    def pending_t_us(self) -> int | None:
        """time_boot_ms * 1000 of the ATTITUDE held, or None."""
        return None if self._pend is None else self._pend[0] * 1000

    def flush(self) -> Measurement | None:
        """The measurement of an ATTITUDE still held for the position of its instant (at the
        end of a log, or when a live caller stops waiting for it), emitted with the position
        there is; None when nothing is held. Call it at the end of every log."""
        return self._release()

    def _release(self) -> Measurement | None:
        """The held ATTITUDE's measurement with the position there is (not of its instant)."""
        pend = self._pend
        if pend is None:
            return None
        self._pend = None
        self.stats.unpaired += 1
        self._misses += 1
        if self._misses >= MAX_MISSES:
            self._after_run = self._misses = 0
            self._need = min(2 * self._need, MAX_NEED)
        return self._make(*pend)

    def _make(self, t_ms: int, gap: bool, dt_s: float | None, segment: int) -> Measurement:
        p = self._pos_ms
        self._emit = (t_ms, p)
        meas = Measurement(
            t_us=t_ms * 1000, values=np.array(self._values), fresh=np.array(self._fresh, dtype=bool),
            have=np.array(self._have, dtype=bool), segment=segment, gap=gap,
            dt_s=dt_s, position_source=self._src, pos_t_us=None if p is None else p * 1000,
        )
        self._fresh = [False] * S.N_STATE
        return meas

    @staticmethod
    def _remember(ring: list[int], iv: int) -> None:
        ring.append(iv)
        if len(ring) > _IV_N:
            del ring[0]

    def _should_hold(self, t_ms: int) -> bool:
        """Hold this ATTITUDE (of ``t_ms``) for the position of its instant? Not when that
        position is already here (position-first order)."""
        p = self._pos_ms
        if self.hold == "never" or (p is not None and p >= t_ms - self.pair_ms):
            return False
        if self.hold == "always":
            return True
        if self._after_run < self._need or p is None:
            return False
        # auto: due when the position stream's next fix (one period after its last) is nearer
        # this ATTITUDE than the next one
        period = min(self._pos_iv) if self._pos_iv else 0
        att = min(self._att_iv) if self._att_iv else 0
        return 2 * (t_ms - p) + att >= 2 * period

    def _drop(self, t: str, reason: str) -> None:
        self.stats.dropped[f"{t}:{reason}"] += 1

    def _on_local(self, m) -> Measurement | None:
        vals = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
        if not _finite(*vals):
            self.stats.nonfinite += 1
            self._drop("LOCAL_POSITION_NED", "nonfinite")
            return None
        if not (_within(vals[:3], MAX_POS_M) and _within(vals[3:], MAX_VEL_M_S)):
            self._drop("LOCAL_POSITION_NED", "out_of_range")
            return None
        if self._local_ms is not None and m.time_boot_ms <= self._local_ms and \
                self._local_ms - m.time_boot_ms < self.reset_back_s * 1000:
            if m.time_boot_ms < self._local_ms:
                self.stats.out_of_order += 1
            self._drop("LOCAL_POSITION_NED", "old")
            return None
        self._local_ms = m.time_boot_ms
        pv = np.array(frames.vec_ned_to_nwu_xyz(*vals[:3]) + frames.vec_ned_to_nwu_xyz(*vals[3:]))
        self._local_pos = pv
        if self._global_pos is not None and self._global_ms is not None and \
                0 <= m.time_boot_ms - self._global_ms <= ALIGN_MAX_MS:
            # where the local frame puts the latest global fix (its velocity bridges the ms)
            ahead = self._global_pos[:3] + self._global_pos[3:] * (m.time_boot_ms - self._global_ms) * 1e-3
            self._g2l = pv[:3] - ahead
        self.stats.accepted["LOCAL_POSITION_NED"] += 1
        self._n_local += 1
        self._count_recent(self._t_local, m.time_boot_ms)
        if self.position_source == "local" or (
                self.position_source == "auto" and not self._global_denser()):
            self._g2l_active = None
            # the segment's first local fix taking over from global is start-up, not a switch
            return self._set_pos(pv, "local", m.time_boot_ms, count_switch=self._n_local > 1)
        return None

    def _on_global(self, m) -> Measurement | None:
        if not _finite(m.lat, m.lon, m.alt, m.vx, m.vy, m.vz):
            self.stats.nonfinite += 1
            self._drop("GLOBAL_POSITION_INT", "nonfinite")
            return None
        if abs(m.lat) > 900_000_000 or abs(m.lon) > 1_800_000_000 or \
                not _within((m.vx * 0.01, m.vy * 0.01, m.vz * 0.01), MAX_VEL_M_S):
            self._drop("GLOBAL_POSITION_INT", "out_of_range")
            return None
        if m.lat == 0 and m.lon == 0:
            self._drop("GLOBAL_POSITION_INT", "nofix")
            return None
        if self._global_ms is not None and m.time_boot_ms <= self._global_ms and \
                self._global_ms - m.time_boot_ms < self.reset_back_s * 1000:
            if m.time_boot_ms < self._global_ms:
                self.stats.out_of_order += 1
            self._drop("GLOBAL_POSITION_INT", "old")
            return None
        prev_ms = self._global_ms
        self._global_ms = m.time_boot_ms
        lat, lon, alt = m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3
        vz_down = -m.vz * 0.01 if self.stats.global_vz_flipped else m.vz * 0.01
        if self._origin is None:
            self._origin = (lat, lon, alt)
        elif self._last_alt_m is not None:
            dt = 0.0 if prev_ms is None else (m.time_boot_ms - prev_ms) / 1000.0
            # vz explains the step only over a short forward interval (not across a reboot)
            expected = -vz_down * dt if 0.0 < dt <= self.reset_back_s else 0.0
            jump = (alt - self._last_alt_m) - expected
            if abs(jump) > DATUM_JUMP_M:   # datum change, not motion: keep the position continuous
                self._origin = (self._origin[0], self._origin[1], self._origin[2] + jump)
                self.stats.datum_jumps += 1
                self._alt_hist.clear()
            elif 0.0 < dt <= VZ_SIGN_MAX_DT_S and not self.stats.global_vz_flipped:
                self._vote_vz_sign((alt - self._last_alt_m) / dt, -m.vz * 0.01)
                if self.stats.global_vz_flipped:
                    vz_down = -vz_down
        self._last_alt_m = alt
        vz_down = self._provisional_vz_down(m.time_boot_ms, alt, vz_down)
        lat0, lon0, alt0 = self._origin
        north = math.radians(lat - lat0) * EARTH_RADIUS_M
        east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
        down = -(alt - alt0)
        pos = frames.vec_ned_to_nwu((north, east, down))
        vel = frames.vec_ned_to_nwu((m.vx * 0.01, m.vy * 0.01, vz_down))
        pv = np.concatenate([pos, vel])
        self._global_pos = pv
        self.stats.accepted["GLOBAL_POSITION_INT"] += 1
        self._n_global += 1
        self._count_recent(self._t_global, m.time_boot_ms)
        use_global = self.position_source == "global" or (
            self.position_source == "auto" and (
                self._local_ms is None or self._global_denser()
                or m.time_boot_ms - self._local_ms > self.local_stale_s * 1000))
        if use_global:
            if self.position_source == "auto" and self._src == "local" and self._g2l is not None:
                self._g2l_active = self._g2l.copy()   # a fallback from local: keep its frame
            if self._g2l_active is not None:
                pv = pv.copy()
                pv[:3] += self._g2l_active
                self.stats.aligned_fallbacks += 1
            return self._set_pos(pv, "global", m.time_boot_ms)
        return None

    def _provisional_vz_down(self, t_ms: int, alt_m: float, vz_down: float) -> float:
        """vz (down, m/s) of a fix while the sign vote is open: a log that sends vz positive
        up would otherwise give the wrong sign for the first seconds of each first climb
        (SITL fixture, 71.3-72.3 s: reference -0.4..-1.5 m/s while climbing at that rate).
        A LOCAL_POSITION_NED moving fast within ALIGN_MAX_MS votes (VZ_LOCAL_WEIGHT); then
        the sign that the altitude change over VZ_SIGN_WINDOW_S shows is used when vz and
        that change are both clear (VZ_PROVISIONAL_M_S, VZ_PROVISIONAL_M), else the spec's."""
        hist = self._alt_hist
        if hist and not 0 < t_ms - hist[-1][0] <= VZ_SIGN_MAX_DT_S * 1000:
            hist.clear()                       # a reboot or a gap: the window starts again
        hist.append((t_ms, alt_m))
        while len(hist) > 2 and t_ms - hist[1][0] >= VZ_SIGN_WINDOW_S * 1000:
            hist.pop(0)
        if self.stats.global_vz_flipped or self._vz_votes >= VZ_SIGN_VOTES:
            return vz_down
        lp = self._local_pos
        if lp is not None and self._local_ms is not None and self._local_ms != self._vz_local_voted_ms \
                and abs(t_ms - self._local_ms) <= ALIGN_MAX_MS:
            up_local = float(lp[5])            # NWU: up positive
            if abs(up_local) >= VZ_SIGN_MIN_M_S and abs(vz_down) >= VZ_SIGN_MIN_M_S:
                self._vz_local_voted_ms = self._local_ms
                self._vote_vz_sign(up_local, -vz_down, VZ_LOCAL_WEIGHT)
                if self.stats.global_vz_flipped:
                    return -vz_down
        if self._vz_votes >= VZ_SIGN_VOTES:
            return vz_down
        rise_m = alt_m - hist[0][1]
        if abs(vz_down) >= VZ_PROVISIONAL_M_S and abs(rise_m) >= VZ_PROVISIONAL_M and rise_m * -vz_down < 0:
            return -vz_down                    # the altitude moves against the spec's sign
        return vz_down

    def _vote_vz_sign(self, climb_alt_m_s: float, climb_spec_m_s: float, weight: int = 1) -> None:
        """GLOBAL_POSITION_INT.vz is positive down (MAVLink spec); some autopilots (ArduCopter
        3.2/3.3 in both fixtures) sent it positive up. While climbing or sinking clearly, vote
        on whether the altitude's own rate agrees with the spec's sign; VZ_SIGN_VOTES more
        disagreeing than agreeing votes latch the flip (``global_vz_flipped``)."""
        if abs(climb_alt_m_s) < VZ_SIGN_MIN_M_S or abs(climb_spec_m_s) < VZ_SIGN_MIN_M_S:
            return
        self._vz_votes += weight if climb_alt_m_s * climb_spec_m_s > 0 else -weight
        if self._vz_votes <= -VZ_SIGN_VOTES:
            self.stats.global_vz_flipped = True

    def _count_recent(self, dq: deque, t_ms: int) -> None:
        """``t_ms`` joins its stream's window; both windows drop what is older than
        RATE_WINDOW_MS before the newest of either (stamps of the two streams may differ by a
        fix's age: ArduCopter 3.2 stamped GLOBAL_POSITION_INT with its GPS fix time)."""
        dq.append(t_ms)
        now = max(t_ms, self._t_local[-1] if self._t_local else 0,
                  self._t_global[-1] if self._t_global else 0)
        for q in (self._t_local, self._t_global):
            while q and now - q[0] > RATE_WINDOW_MS:
                q.popleft()

    def _global_denser(self) -> bool:
        """'auto': GLOBAL_POSITION_INT is clearly denser than LOCAL_POSITION_NED over the last
        RATE_WINDOW_MS (DENSER_RATIO to switch to it, BACK_RATIO to switch back)."""
        ng, nl = len(self._t_global), len(self._t_local)
        now = max(self._t_global[-1] if ng else 0, self._t_local[-1] if nl else 0)
        age = now - self._t_local[0] if nl else 0
        if nl >= DENSER_MIN_COUNT // 2 and LOCAL_SPAN_MIN_MS <= age < RATE_WINDOW_MS - LOCAL_SPAN_SLACK_MS:
            # a local stream younger than the window (ArduCopter 4.x starts it at the EKF's
            # origin): the global fixes of its span only, so it takes over once it is as
            # dense over its own life, not a window after it began
            ng = ng - bisect.bisect_left(self._t_global, self._t_local[0])
            young = True
        else:
            young = False
        if self._global_mode:
            # back to local only after a whole window in global mode (so the counts are of it),
            # or over a young local stream's own span
            self._global_mode = ((now - self._mode_ms < RATE_WINDOW_MS and not young)
                                 or (ng > BACK_RATIO * nl and ng >= DENSER_MIN_COUNT // 2))
        else:
            self._global_mode = ng >= DENSER_MIN_COUNT and ng > DENSER_RATIO * nl
            if self._global_mode:
                self._mode_ms = now
        return self._global_mode

    def _set_pos(self, pv: np.ndarray, src: str, t_ms: int, count_switch: bool = True) -> Measurement | None:
        """The position in use becomes ``pv`` (of time_boot_ms ``t_ms``). Returns the held
        ATTITUDE's measurement: paired when ``pv`` is of its instant, else released first with
        the position there was."""
        out = None
        pend = self._pend
        if pend is not None and abs(t_ms - pend[0]) > self.pair_ms:
            out = self._release()        # another instant's: the held one's did not come
            pend = None
        elif pend is None and self._emit is not None:
            e_ms, e_pos = self._emit
            if 0 <= t_ms - e_ms <= self.pair_ms and (e_pos is None or e_pos < e_ms - self.pair_ms):
                self._after_run += 1     # the position of an ATTITUDE emitted before it
        last = self._pos_ms
        if last is not None and t_ms - last > self.pair_ms:   # (not GPI then LPN of one cycle)
            self._remember(self._pos_iv, t_ms - last)
        self._pos_ms = t_ms
        if count_switch and self._src != "none" and src != self._src:
            self.stats.source_switches += 1
        pvl = pv.tolist()
        self._values[S.POS] = pvl[:3]
        self._values[S.VEL] = pvl[3:]
        self._have[S.POS] = self._fresh[S.POS] = _TRUE[S.POS]
        self._have[S.VEL] = self._fresh[S.VEL] = _TRUE[S.VEL]
        self._src = src
        if pend is not None:
            self._pend = None
            self._misses = 0
            self.stats.paired += 1
            return self._make(*pend)
        return out

    def _on_attitude(self, m) -> Measurement | None:
        vals = (m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed)
        if not _finite(*vals):
            self.stats.nonfinite += 1
            self._drop("ATTITUDE", "nonfinite")
            return None
        if not (_within(vals[:3], MAX_ANGLE_RAD) and _within(vals[3:], MAX_RATE_RAD_S)):
            self._drop("ATTITUDE", "out_of_range")
            return None
        t_ms = int(m.time_boot_ms)
        gap = False
        dt_s = None
        out = None
        if self._last_att_ms is not None:
            d = t_ms - self._last_att_ms
            if d == 0:
                self.stats.duplicates += 1
                self._drop("ATTITUDE", "duplicate")
                return None
            if d < 0:
                self._back_run += 1
                if -d < self.reset_back_s * 1000 and self._back_run < self.RESET_AFTER_BACK:
                    self.stats.out_of_order += 1
                    self._drop("ATTITUDE", "out_of_order")
                    return None
                self._back_run = 0
                out = self._release()       # the old clock's held one first
                self.stats.resets += 1
                self.segment += 1
                self._pos_ms = self._emit = None
                self._pos_iv.clear()
                self._att_iv.clear()
                self._local_ms = self._global_ms = None
                self._n_local = self._n_global = 0
                self._t_local.clear()
                self._t_global.clear()
                self._global_mode = False
                self._g2l = self._g2l_active = None
                self._psi_last = None
            else:
                self._back_run = 0
                out = self._release()
                if d <= 2000:
                    self._remember(self._att_iv, d)
                dt_s = d / 1000.0
                self.stats.max_gap_s = max(self.stats.max_gap_s, dt_s)
                if dt_s > self.gap_s:
                    self.stats.gaps += 1
                    gap = True
        self._last_att_ms = t_ms
        phi, theta, psi = frames.euler_ned_to_model_xyz(vals[0], vals[1], vals[2])
        if self.unwrap_yaw:
            if self._psi_last is not None:
                psi = self._psi_last + frames.wrap_pi(psi - self._psi_last)
            self._psi_last = psi
        rates = frames.body_rates_frd_to_model_euler_rates_xyz(phi, theta, vals[3], vals[4], vals[5])
        self._values[S.ATT] = (phi, theta, psi)
        self._values[S.RATE] = rates
        self._have[S.ATT] = self._fresh[S.ATT] = _TRUE[S.ATT]
        self._have[S.RATE] = self._fresh[S.RATE] = _TRUE[S.RATE]
        self.stats.accepted["ATTITUDE"] += 1
        pend = (t_ms, gap, None if gap else dt_s, self.segment)
        if self._should_hold(t_ms):
            self._pend = pend
            self.stats.held += 1
            return out
        p = self._pos_ms
        if p is not None and abs(p - t_ms) <= self.pair_ms:
            self.stats.paired += 1
            self._after_run = 0              # its position came first
        meas = self._make(*pend)
        if out is None:
            return meas
        self._ready = meas
        return out


def inputs_from_servo(msg, vehicle: VehicleParams, thrust_expo: float = 0.0,
                      pwm_min: float = mixing.PWM_MIN_US, pwm_max: float = mixing.PWM_MAX_US) -> np.ndarray | None:
    """u (5,) [U1, tau_x, tau_y, tau_z, Om] from SERVO_OUTPUT_RAW servo1..4 through the rotor
    model and the autopilot's thrust curve (mixing.rotor_speeds_from_servo_pwm; ``thrust_expo``
    is MOT_THST_EXPO, ``pwm_min``/``pwm_max`` MOT_PWM_MIN/MAX). None when the outputs are
    absent (0) or not finite, or when the vehicle has no rotor layout (``frame = "none"``, see
    :func:`servo_vehicle`). The servo order and mixing are the vehicle's ``frame``'s
    (mixing.LAYOUTS: ArduPilot's motor numbering, so an X's servo1 is its front-right motor)."""
    if vehicle.frame not in mixing.LAYOUTS:
        return None
    pwm = np.array([msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw], dtype=float)
    if not np.all(np.isfinite(pwm)) or np.any(pwm <= 0):
        return None
    w = mixing.rotor_speeds_from_servo_pwm(pwm, vehicle, thrust_expo, pwm_min, pwm_max)
    return mixing.inputs_from_rotor_speeds(w, vehicle)


def servo_vehicle(vehicle: VehicleParams, frame_class: float | None, frame_type: float | None,
                  monitor: bool = True) -> tuple[VehicleParams, str]:
    """The vehicle whose ``frame`` turns the autopilot's SERVO_OUTPUT_RAW into inputs, from its
    FRAME_CLASS / FRAME_TYPE parameters (None: not readable), and one line saying which.

    A modelled quad layout (FRAME_CLASS 1, FRAME_TYPE 0, 1 or 6: mixing.FRAME_OF_TYPE) replaces
    the vehicle file's frame; unreadable parameters keep it. Any other frame (hexa, H, ...):
    in ``monitor`` mode frame "none", so servo outputs give no inputs (the observer then runs
    on the hover thrust alone); in control mode the vehicle's frame is kept and the line warns."""
    if not (_finite(frame_class) and _finite(frame_type)):
        return vehicle, (f"FRAME_CLASS/FRAME_TYPE not readable: servo inputs through vehicle "
                         f"{vehicle.name}'s '{vehicle.frame}' layout")
    frame = mixing.frame_from_ardupilot(frame_class, frame_type)
    what = f"FRAME_CLASS {int(frame_class)} FRAME_TYPE {int(frame_type)}"
    if frame is not None:
        lay = mixing.LAYOUTS[frame]
        note = "" if frame == vehicle.frame else f" (vehicle {vehicle.name} says '{vehicle.frame}')"
        return vehicle.replace(frame=frame), (f"{what} ({lay.ardupilot_name}): servo inputs through "
                                              f"the '{frame}' layout{note}")
    known = (f"FRAME_CLASS {mixing.FRAME_CLASS_QUAD} with FRAME_TYPE "
             + ", ".join(f"{t} ({mixing.LAYOUTS[f].ardupilot_name})" for t, f in sorted(mixing.FRAME_OF_TYPE.items())))
    if monitor:
        return vehicle.replace(frame="none"), (f"{what}: a rotor layout mavobs does not model ({known}): "
                                               "SERVO_OUTPUT_RAW not used, the observer runs input-free "
                                               "(hover thrust)")
    return vehicle, (f"{what}: a rotor layout mavobs does not model ({known}): servo "
                     f"inputs through vehicle {vehicle.name}'s '{vehicle.frame}' layout are wrong; "
                     "use --inputs command")


def inputs_from_attitude_target(msg, vehicle: VehicleParams, hover_thrust_norm: float) -> np.ndarray | None:
    """u (5,) with only U1 from ATTITUDE_TARGET.thrust (0..1, hover at ``hover_thrust_norm``,
    thrust linear in the normalised value); torques are unknown there and left 0."""
    th = msg.thrust
    if not _finite(th) or not 0.0 <= th <= 1.0 or not hover_thrust_norm > 0:
        return None
    u = np.zeros(S.N_INPUT)
    u[S.U_THRUST] = vehicle.hover_thrust_n * th / hover_thrust_norm
    return u
