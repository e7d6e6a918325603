"""OFFBOARD setpoints as PX4's MAVLink receiver reads them (mavlink_receiver.cpp
handle_message_set_attitude_target / handle_message_set_position_target_local_ned) and how they
drive the kernel's targets.

Every valid setpoint message, in any mode, counts for the offboard signal (PX4 publishes
``offboard_control_mode`` for each; OffboardChecks: the signal is there while the last one is
younger than COM_OF_LOSS_T); the setpoint itself is flown only in OFFBOARD.

- SET_ATTITUDE_TARGET: quaternion (NED -> FRD, normalised by PX4) plus thrust normalised 0..1
  (``thrust_body[2] = -thrust``: a fraction of the maximum collective thrust, which is this
  kernel's normalised thrust; hover at MPC_THR_HOVER). type_mask 0x07 ignores the body rates;
  ATTITUDE_IGNORE (0x80) flies the body rates alone. THROTTLE_IGNORE keeps the last thrust.
- SET_POSITION_TARGET_LOCAL_NED: position and/or velocity (+ yaw / yaw rate) in MAV_FRAME_LOCAL_NED,
  or velocities in MAV_FRAME_BODY_NED (rotated by the heading); a NaN component is not controlled
  (PX4 passes NaN through to the position controller). Acceleration-only setpoints are not flown
  here (refused, counted).

Frames: MAVLink NED / FRD in, the kernel's NWU / FLU out, through :mod:`sim_vehicle.wire`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pymavlink.dialects.v20 import common as mavlink

from sim_vehicle import kernel as K
from sim_vehicle import wire

ATT_RATES_IGNORE = 0x07
ATT_THROTTLE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
ATT_ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
POS_IGNORE = 0b111
VEL_IGNORE = 0b111000
ACC_IGNORE = 0b111000000
YAW_IGNORE = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
YAW_RATE_IGNORE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


class SetpointRejected(ValueError):
    """A setpoint PX4 would not turn into an offboard control mode (counted, not flown)."""


@dataclass
class Setpoint:
    """One OFFBOARD setpoint, MAVLink frames. ``kind``: 'attitude', 'rates', 'position' or
    'velocity' (PX4's offboard_control_mode flag it sets)."""
    kind: str
    q: tuple | None = None              # attitude NED -> FRD (w, x, y, z)
    rates_frd: tuple = (0.0, 0.0, 0.0)  # rad/s
    thrust: float | None = None         # 0..1 (None: THROTTLE_IGNORE)
    pos_ned: tuple | None = None        # m, NaN entries not controlled
    vel_ned: tuple | None = None        # m/s
    yaw_ned: float | None = None        # rad
    yaw_rate: float | None = None       # rad/s NED


def parse_attitude_target(m) -> Setpoint:
    mask = int(m.type_mask)
    vals = [*m.q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust]
    att_ign = bool(mask & ATT_ATTITUDE_IGNORE)
    rates_ign = (mask & ATT_RATES_IGNORE) == ATT_RATES_IGNORE
    if att_ign and rates_ign:
        raise SetpointRejected("SET_ATTITUDE_TARGET ignoring both attitude and body rates")
    thrust = None if mask & ATT_THROTTLE_IGNORE else float(m.thrust)
    if thrust is not None and not math.isfinite(thrust):
        raise SetpointRejected("SET_ATTITUDE_TARGET thrust NaN/inf")
    if thrust is not None:
        thrust = min(max(thrust, 0.0), 1.0)
    if not att_ign:
        q = np.asarray(m.q, dtype=float)
        n = float(np.linalg.norm(q))
        if not (all(math.isfinite(v) for v in q) and n > 1e-6):
            raise SetpointRejected("SET_ATTITUDE_TARGET quaternion NaN or zero")
        return Setpoint("attitude", q=tuple(q / n), thrust=thrust,
                        rates_frd=(0.0, 0.0, 0.0) if rates_ign else _rates(m))
    if not all(math.isfinite(v) for v in vals[4:7]):
        raise SetpointRejected("SET_ATTITUDE_TARGET body rate NaN/inf")
    return Setpoint("rates", rates_frd=_rates(m), thrust=thrust)


def _rates(m) -> tuple:
    r = (float(m.body_roll_rate), float(m.body_pitch_rate), float(m.body_yaw_rate))
    if not all(math.isfinite(v) and abs(v) <= 20.0 for v in r):
        raise SetpointRejected("SET_ATTITUDE_TARGET body rate NaN/inf or beyond 20 rad/s")
    return r


def parse_position_target(m, yaw_now_ned: float) -> Setpoint:
    fr = int(m.coordinate_frame)
    if fr not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
        raise SetpointRejected(f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {fr} unsupported")
    mask = int(m.type_mask)
    pos = None if (mask & POS_IGNORE) == POS_IGNORE else (float(m.x), float(m.y), float(m.z))
    vel = None if (mask & VEL_IGNORE) == VEL_IGNORE else (float(m.vx), float(m.vy), float(m.vz))
    acc = (mask & ACC_IGNORE) != ACC_IGNORE
    if pos is not None and all(math.isnan(v) for v in pos):
        pos = None
    if vel is not None and all(math.isnan(v) for v in vel):
        vel = None
    if pos is None and vel is None:
        raise SetpointRejected("SET_POSITION_TARGET_LOCAL_NED without position or velocity"
                               + (" (acceleration setpoints are not flown here)" if acc else ""))
    for v in (pos or ()) + (vel or ()):
        if math.isinf(v) or (math.isfinite(v) and abs(v) > 1e5):
            raise SetpointRejected("SET_POSITION_TARGET_LOCAL_NED out-of-range field")
    if fr == mavlink.MAV_FRAME_BODY_NED:
        c, s = math.cos(yaw_now_ned), math.sin(yaw_now_ned)
        if vel is not None:
            vel = (c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2])
        if pos is not None:     # BODY_NED positions: PX4 rotates them alike (relative to the origin)
            pos = (c * pos[0] - s * pos[1], s * pos[0] + c * pos[1], pos[2])
    yaw = None if mask & YAW_IGNORE or not math.isfinite(m.yaw) else float(m.yaw)
    yr = None if mask & YAW_RATE_IGNORE or not math.isfinite(m.yaw_rate) else float(m.yaw_rate)
    return Setpoint("position" if pos is not None else "velocity", pos_ned=pos, vel_ned=vel,
                    yaw_ned=yaw, yaw_rate=yr)


def apply(sp: Setpoint, plant, origin_nwu) -> None:
    """Write ``sp`` into the kernel's targets (armed vehicle). Positions are in the local
    frame, whose origin (the EKF origin: where the vehicle booted) is ``origin_nwu``."""
    t = plant.tgt
    x = plant.x
    if sp.kind in ("attitude", "rates"):
        t[K.T_MODE] = K.M_ANGLE
        if sp.kind == "attitude":
            t[K.T_ATT:K.T_ATT + 3] = wire.model_from_quat_ned_frd(sp.q)
            t[K.T_ATT_VALID] = 1.0
        else:
            t[K.T_ATT_VALID] = 0.0
        t[K.T_RATE:K.T_RATE + 3] = wire.flu_from_frd(sp.rates_frd)
        t[K.T_DIRECT] = 1.0
        if sp.thrust is not None:
            t[K.T_THRUST] = sp.thrust
        return
    t[K.T_MODE] = K.M_POSVEL
    p = sp.pos_ned
    if p is not None:
        n, e, d = (v if math.isfinite(v) else 0.0 for v in p)
        nwu = np.array(wire.nwu_from_ned((n, e, d))) + origin_nwu
        t[K.T_POS:K.T_POS + 3] = nwu
        t[K.T_POS_XY] = 1.0 if math.isfinite(p[0]) and math.isfinite(p[1]) else 0.0
        t[K.T_POS_Z] = 1.0 if math.isfinite(p[2]) else 0.0
    else:
        t[K.T_POS_XY] = 0.0
        t[K.T_POS_Z] = 0.0
    if sp.vel_ned is not None:
        t[K.T_VEL:K.T_VEL + 3] = wire.nwu_from_ned(tuple(v if math.isfinite(v) else 0.0 for v in sp.vel_ned))
    else:
        t[K.T_VEL:K.T_VEL + 3] = 0.0
    if sp.yaw_ned is not None:
        t[K.T_ATT + 2] = wire.model_from_euler_ned(0.0, 0.0, sp.yaw_ned)[2]
    if sp.yaw_rate is not None and sp.yaw_ned is None:
        t[K.T_YAW_RATE] = -sp.yaw_rate
        t[K.T_USE_YAW_RATE] = 1.0
    else:
        t[K.T_USE_YAW_RATE] = 0.0
        if sp.yaw_ned is None:
            t[K.T_ATT + 2] = x[8]
