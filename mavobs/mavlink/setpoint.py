"""Controller command (model frame, newtons) -> SET_ATTITUDE_TARGET as ArduCopter reads it.

- Attitude: the model-frame target [phi, theta, psi] (z up) becomes the NED -> FRD quaternion
  [w, x, y, z] through :mod:`mavobs.mavlink.frames` (the one boundary).
- Body-rate feed-forward: the controller's Euler-rate feed-forward d(phi, theta, psi)/dt becomes
  body rates (p, q, r) FRD, Omega = M(phi, theta) d(eta)/dt (paper 1 eq. 7), at the target
  attitude. ArduCopter takes body rates only all-or-none (type_mask bits 0..2).
- Feed-forward bounds (a blackout is the danger): ArduCopter's GUIDED angle mode calls
  ``AC_AttitudeControl::input_quaternion(attitude_quat, ang_vel_body)`` every loop with the
  *stored* setpoint, and input_quaternion rotates that stored quaternion by ang_vel_body * dt
  ("rotate target and normalize"). While no new setpoint comes, the desired attitude keeps
  turning at the last body rate until GUID_TIMEOUT (default 3 s) levels it: a held roll/pitch
  rate w tilts the target by up to |(p, q)| * GUID_TIMEOUT (body-z rotation r does not change
  the tilt; it turns the heading by |r| * GUID_TIMEOUT). The raw feed-forward is the
  controller's attitude-stage virtual control computed from noisy observer rates: measured
  1.0-1.4 rad/s RMS of |(p, q)| while hovering (hgo + backstepping), clipped at 3 rad/s; held
  3 s that is a target turned by hundreds of degrees. So the rates sent are (1) clipped per
  axis to ``max_rate_ff_rad_s``, (2) low-passed (first order, ``rate_ff_tau_s``, state = the
  rates last sent; off by default: it did not shrink the noise and cost gust tracking), (3)
  bounded by what holding them for ``hold_s`` (= GUID_TIMEOUT) would do: |(p, q)| * hold_s
  <= min(hold_tilt_rad, max_tilt_rad - target tilt) and |r| * hold_s <= hold_yaw_rad. The
  held target then stays within the tilt limit and ``hold_tilt_rad`` (5 deg) of the last one,
  whatever the link does. The companion sets GUID_TIMEOUT to 1 s while flying and passes it
  as ``hold_s`` (LoopConfig.with_guid_timeout), so the bound is |(p, q)| <= 5 deg/s there.
  Measured (README blackout row; sim_vehicle turns a held target as ArduCopter does): 5 s
  blackout, horizontal drift 2.6-3.5 m over 6 seeds (0.2-30 m before both guards); demo helix
  RMS x/y 1.6/2.4 cm (0.5/1.5 cm with the unbounded feed-forward).
- Thrust: with GUID_OPTIONS bit 3 ("thrust as thrust") ArduCopter takes a 0..1 throttle whose
  hover value is MOT_THST_HOVER, thrust linear in it: thrust_norm = hover_norm * U1 / (m g).
  With ATC_ANGLE_BOOST on, ArduCopter multiplies the throttle by 1 / cos(tilt) (its
  ``get_throttle_boosted``, cos clamped to >= 0.1); U1 is already the thrust along the tilted
  body axis, so the companion divides the boost out: thrust_norm *= cos(tilt_target).
- Bounds: the target tilt (angle between body z and world z, cos(tilt) = cos(phi) cos(theta))
  is limited to ``max_tilt_rad`` by scaling roll and pitch together; thrust to
  [thrust_min_norm, thrust_max_norm].
- Time: ``time_boot_ms`` is the autopilot time of the telemetry frame answered (LOCKSTEP.md),
  never the companion's clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.controllers.base import Command
from mavobs.mavlink import frames

#: SET_ATTITUDE_TARGET type_mask bits (MAVLink ATTITUDE_TARGET_TYPEMASK)
IGNORE_BODY_ROLL_RATE = 1
IGNORE_BODY_PITCH_RATE = 2
IGNORE_BODY_YAW_RATE = 4
IGNORE_BODY_RATES = 7
IGNORE_THROTTLE = 64
IGNORE_ATTITUDE = 128

#: defaults of the feed-forward bounds (SetpointLimits; measured choice in the README's blackout row)
TAU_DEFAULT = 0.0
HOLD_TILT_DEFAULT = math.radians(5.0)
HOLD_YAW_DEFAULT = math.radians(30.0)

#: ArduCopter GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust, not a climb rate
GUID_OPTIONS_THRUST_AS_THRUST = 8


@dataclass(frozen=True)
class SetpointLimits:
    """Bounds applied before sending (radians, normalised thrust; the module docstring says
    why the body-rate feed-forward is bounded by what a held setpoint would do).

    max_rate_ff_rad_s  per-axis clip of the body rates (hostile / runaway values)
    rate_ff_tau_s      first-order low-pass on the body rates sent (0: none)
    hold_s             how long the autopilot keeps integrating the last setpoint's body rates
                       when the companion falls silent: ArduCopter's GUID_TIMEOUT (default 3 s;
                       inf disables the hold bound)
    hold_tilt_rad      tilt the held roll/pitch rate may add in hold_s (also never beyond
                       max_tilt_rad): |(p, q)| <= min(hold_tilt_rad, max_tilt_rad - tilt) / hold_s
    hold_yaw_rad       heading the held yaw rate may turn in hold_s: |r| <= hold_yaw_rad / hold_s
    """

    max_tilt_rad: float = math.radians(35.0)
    thrust_min_norm: float = 0.05
    thrust_max_norm: float = 0.95
    max_rate_ff_rad_s: float = 3.0
    rate_ff_tau_s: float = TAU_DEFAULT
    hold_s: float = 3.0
    hold_tilt_rad: float = HOLD_TILT_DEFAULT
    hold_yaw_rad: float = HOLD_YAW_DEFAULT

    def __post_init__(self):
        for name in ("max_rate_ff_rad_s", "rate_ff_tau_s", "hold_tilt_rad", "hold_yaw_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not (self.hold_s > 0):   # inf allowed: no hold bound
            raise ValueError(f"hold_s (GUID_TIMEOUT) must be > 0 s, got {self.hold_s}")


@dataclass(frozen=True)
class ThrustModel:
    """Newtons <-> ArduCopter's normalised thrust.

    hover_thrust_norm  throttle that holds hover (MOT_THST_HOVER, refined online by the companion)
    hover_thrust_n     m g of the vehicle model, N
    angle_boost        ATC_ANGLE_BOOST is on (the autopilot divides by cos(tilt))
    """

    hover_thrust_norm: float
    hover_thrust_n: float
    angle_boost: bool = False

    def norm_from_newtons(self, thrust_n: float, cos_tilt: float = 1.0) -> float:
        """Throttle 0..1 (unbounded here) that yields ``thrust_n`` along body z."""
        t = self.hover_thrust_norm * float(thrust_n) / self.hover_thrust_n
        if self.angle_boost:
            t *= min(1.0, max(0.1, cos_tilt))
        return t

    def newtons_from_norm(self, thrust_norm: float, cos_tilt: float = 1.0) -> float:
        """Inverse of :meth:`norm_from_newtons`."""
        t = float(thrust_norm)
        if self.angle_boost:
            t /= min(1.0, max(0.1, cos_tilt))
        return t * self.hover_thrust_n / self.hover_thrust_norm


@dataclass(frozen=True)
class Setpoint:
    """One SET_ATTITUDE_TARGET, as sent.

    time_boot_ms     autopilot time of the telemetry answered, ms
    q_ned_frd        (4,) [w, x, y, z]
    body_rates_frd   (3,) rad/s (zeros when ignored)
    thrust_norm      0..1
    type_mask        MAVLink bits
    att_model_rad    (3,) the (bounded) model-frame target actually sent
    thrust_n         the thrust (N) the normalised value stands for after bounding
    tilt_limited, thrust_limited  whether a bound was hit
    rate_limited     the body rates were cut by the hold bound (SetpointLimits.hold_s)
    """

    time_boot_ms: int
    q_ned_frd: np.ndarray
    body_rates_frd: np.ndarray
    thrust_norm: float
    type_mask: int
    att_model_rad: np.ndarray
    thrust_n: float
    tilt_limited: bool
    thrust_limited: bool
    rate_limited: bool = False


def tilt_rad(phi: float, theta: float) -> float:
    """Angle between body z and world z for Z-Y-X Euler angles: acos(cos(phi) cos(theta))."""
    return math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta))))


def limit_tilt(phi: float, theta: float, max_tilt: float) -> tuple[float, float, bool]:
    """Scale (phi, theta) by one factor s in (0, 1] so that tilt <= max_tilt (bisection on s)."""
    if tilt_rad(phi, theta) <= max_tilt:
        return phi, theta, False
    lo, hi = 0.0, 1.0
    for _ in range(30):
        s = 0.5 * (lo + hi)
        if tilt_rad(s * phi, s * theta) > max_tilt:
            hi = s
        else:
            lo = s
    return lo * phi, lo * theta, True


def bound_rate_ff(rates_frd, tilt_target_rad: float, limits: SetpointLimits,
                  prev_rates_frd=None, dt_s: float | None = None) -> tuple[np.ndarray, bool]:
    """Body rates (p, q, r) FRD as sent, and whether the hold bound cut them (the module
    docstring): per-axis clip, low-pass towards ``rates_frd`` from ``prev_rates_frd`` (the rates
    last sent) over ``dt_s``, then the bound on what holding them for ``limits.hold_s`` does."""
    p, q, r = _floats3(rates_frd)
    p, q, r, cut = _bound_rate_ff_xyz(p, q, r, tilt_target_rad, limits, prev_rates_frd, dt_s)
    return np.array([p, q, r]), cut


def _bound_rate_ff_xyz(p: float, q: float, r: float, tilt_target_rad: float, limits: SetpointLimits,
                       prev, dt_s: float | None) -> tuple[float, float, float, bool]:
    """:func:`bound_rate_ff` on floats; the one copy of the bound (scalar ``math``: numpy on a
    3-vector costs more than the arithmetic)."""
    m = limits.max_rate_ff_rad_s
    p, q, r = min(max(p, -m), m), min(max(q, -m), m), min(max(r, -m), m)   # np.clip per axis
    if limits.rate_ff_tau_s > 0 and prev is not None and dt_s is not None and dt_s > 0:
        p0, q0, r0 = _floats3(prev)
        if math.isfinite(p0) and math.isfinite(q0) and math.isfinite(r0):
            a = dt_s / (limits.rate_ff_tau_s + dt_s)
            p, q, r = p0 + a * (p - p0), q0 + a * (q - q0), r0 + a * (r - r0)
    cut = False
    if math.isfinite(limits.hold_s):
        # tilt reached if held: the body z axis turns at |(p, q)|, r turns the heading only
        room = max(0.0, min(limits.hold_tilt_rad, limits.max_tilt_rad - tilt_target_rad))
        pq_max = room / limits.hold_s
        pq = math.hypot(p, q)
        if pq > pq_max:
            k = pq_max / pq
            p, q = p * k, q * k
            cut = True
        r_max = limits.hold_yaw_rad / limits.hold_s
        if abs(r) > r_max:
            r = math.copysign(r_max, r)
            cut = True
    return p, q, r, cut


def _floats3(v) -> tuple[float, float, float]:
    """A 3-vector (ndarray, list or tuple) as three Python floats."""
    if isinstance(v, np.ndarray):
        a, b, c = v.tolist()
        return float(a), float(b), float(c)
    a, b, c = v
    return float(a), float(b), float(c)


def build_setpoint(cmd: Command, time_boot_ms: int, thrust: ThrustModel,
                   limits: SetpointLimits = SetpointLimits(), rate_ff: bool = True,
                   prev_rates_frd=None, dt_s: float | None = None) -> Setpoint:
    """The SET_ATTITUDE_TARGET content for a controller command (see the module docstring).
    ``prev_rates_frd`` / ``dt_s``: the body rates last sent and the time since, for the
    feed-forward low-pass (None: unfiltered). Non-finite command entries raise ValueError (the
    caller stops controlling).

    Runs once per setpoint (250 Hz in ``bench link``), so it is scalar ``math`` on floats: the
    frames.*_xyz forms of the quaternion and Euler-rate conversions, bounds on floats; the
    arrays of the Setpoint are made once at the end."""
    a_phi, a_theta, a_psi = _floats3(cmd.att_target_rad)
    thrust_n = float(cmd.thrust_n)
    if not (math.isfinite(a_phi) and math.isfinite(a_theta) and math.isfinite(a_psi)
            and math.isfinite(thrust_n)):
        raise ValueError("controller command is not finite")
    phi, theta, tilt_lim = limit_tilt(a_phi, a_theta, limits.max_tilt_rad)
    psi = frames.wrap_pi(a_psi)
    qw, qx, qy, qz = frames.quat_ned_frd_from_model_euler_xyz(phi, theta, psi)
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)      # np.linalg.norm of the 4-vector
    q = np.array([qw / n, qx / n, qy / n, qz / n])
    rate_lim = False
    rff = _floats3(cmd.rate_ff_rad_s) if rate_ff else None
    if rff is not None and math.isfinite(rff[0]) and math.isfinite(rff[1]) and math.isfinite(rff[2]):
        bp, bq, br = frames.body_rates_from_euler_rates_xyz(phi, theta, *rff)   # model FLU
        # FLU -> FRD (frames.vec_flu_to_frd: q and r change sign)
        bp, bq, br, rate_lim = _bound_rate_ff_xyz(bp, -bq, -br, tilt_rad(phi, theta), limits,
                                                  prev_rates_frd, dt_s)
        rates = np.array([bp, bq, br])
        mask = 0
    else:
        rates = np.zeros(3)
        mask = IGNORE_BODY_RATES
    cos_tilt = math.cos(phi) * math.cos(theta)
    tn = thrust.norm_from_newtons(thrust_n, cos_tilt)
    tn_b = min(limits.thrust_max_norm, max(limits.thrust_min_norm, tn))
    return Setpoint(
        time_boot_ms=int(time_boot_ms), q_ned_frd=q, body_rates_frd=rates,
        thrust_norm=float(tn_b), type_mask=mask, att_model_rad=np.array([phi, theta, psi]),
        thrust_n=thrust.newtons_from_norm(tn_b, cos_tilt), tilt_limited=tilt_lim,
        thrust_limited=tn_b != tn, rate_limited=rate_lim,
    )


def send_setpoint(link, sp: Setpoint) -> None:
    """Send ``sp`` as SET_ATTITUDE_TARGET to the link's target system and component."""
    link.mav.set_attitude_target_send(
        int(sp.time_boot_ms) & 0xFFFFFFFF, link.target_system or 0, link.target_component or 0,
        sp.type_mask, np.asarray(sp.q_ned_frd, dtype=float).tolist(),
        *np.asarray(sp.body_rates_frd, dtype=float).tolist(), float(sp.thrust_norm),
    )
