"""The one NED/FRD <-> model-frame boundary. Nothing else converts frames.

MAVLink: world NED (x north, y east, z down), body FRD (forward, right, down), Euler Z-Y-X
angles (roll, pitch, yaw) of FRD relative to NED, body rates (p, q, r) in FRD.
Model (:mod:`mavobs.model.state`): world NWU (north, west, up), body FLU (forward, left, up),
Z-Y-X Euler angles, and Euler-angle *rates* as states.

With D = diag(1, -1, -1), NWU = D NED and FLU = D FRD, so R_nwu_flu = D R_ned_frd D, and for
Z-Y-X Euler angles: roll_model = roll_ned, pitch_model = -pitch_ned, yaw_model = -yaw_ned
(positive model pitch is nose down, positive model yaw turns left). Body rates: p_flu = p_frd,
q_flu = -q_frd, r_flu = -r_frd. Euler rates from body rates by paper 1 eq. 7,
Omega = M(phi, theta) d(phi, theta, psi)/dt.

All functions take and return plain floats or numpy arrays, SI (m, m/s, rad, rad/s). The
``*_xyz`` variants take and return plain float tuples, for the per-frame path (a numpy call on
a 3-vector costs about a microsecond, the scalar expressions a tenth of that); they are the same
formulas as their array counterparts (tests/companion/test_perf_equivalence_frames.py pins them).
"""

from __future__ import annotations

import math

import numpy as np

from mavobs.model.angles import wrap_pi  # noqa: F401  (frames re-exports it)

_D = np.array([1.0, -1.0, -1.0])


def vec_ned_to_nwu(v_ned) -> np.ndarray:
    """A world vector (position, velocity, force) NED -> NWU."""
    return np.asarray(v_ned, dtype=float) * _D


def vec_ned_to_nwu_xyz(north: float, east: float, down: float) -> tuple[float, float, float]:
    """:func:`vec_ned_to_nwu` on floats: D = diag(1, -1, -1)."""
    return float(north), -float(east), -float(down)


def vec_nwu_to_ned(v_nwu) -> np.ndarray:
    """A world vector NWU -> NED (the same flip: D is its own inverse)."""
    return np.asarray(v_nwu, dtype=float) * _D


def vec_frd_to_flu(v_frd) -> np.ndarray:
    """A body vector (rates, torques, specific force) FRD -> FLU."""
    return np.asarray(v_frd, dtype=float) * _D


vec_flu_to_frd = vec_frd_to_flu


def euler_ned_to_model(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """MAVLink ATTITUDE angles (FRD in NED) -> model [phi, theta, psi] (FLU in NWU)."""
    return np.array(euler_ned_to_model_xyz(roll_rad, pitch_rad, yaw_rad))


def euler_ned_to_model_xyz(roll_rad: float, pitch_rad: float,
                           yaw_rad: float) -> tuple[float, float, float]:
    """:func:`euler_ned_to_model` on floats (the one copy of its formula)."""
    return float(roll_rad), -float(pitch_rad), wrap_pi(-float(yaw_rad))


def euler_model_to_ned(phi: float, theta: float, psi: float) -> np.ndarray:
    """Model [phi, theta, psi] -> MAVLink [roll, pitch, yaw] (yaw wrapped to (-pi, pi])."""
    return np.array([phi, -theta, wrap_pi(-psi)])


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """M (3, 3) of paper 1 eq. 7: body rates Omega = M @ [dphi, dtheta, dpsi] (same axes
    convention in either frame pair, since D R D keeps the Z-Y-X structure)."""
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cp, ct * sp], [0.0, -sp, cp * ct]])


def body_rates_from_euler_rates(att_rad, euler_rates) -> np.ndarray:
    """Omega (3,) = M(phi, theta) @ euler_rates; angles and rates in one frame pair."""
    return euler_rate_matrix(att_rad[0], att_rad[1]) @ np.asarray(euler_rates, dtype=float)


def body_rates_from_euler_rates_xyz(phi: float, theta: float, dphi: float, dtheta: float,
                                    dpsi: float) -> tuple[float, float, float]:
    """:func:`body_rates_from_euler_rates` on floats: M(phi, theta) @ (dphi, dtheta, dpsi)
    with the zero entries of M left out."""
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return dphi - st * dpsi, cp * dtheta + ct * sp * dpsi, -sp * dtheta + cp * ct * dpsi


def euler_rates_from_body_rates(att_rad, body_rates) -> np.ndarray:
    """Inverse of :func:`body_rates_from_euler_rates` (singular at pitch = +-90 deg; there the
    result is clipped by using cos(theta) >= 1e-6)."""
    phi, theta = float(att_rad[0]), float(att_rad[1])
    p, q, r = (float(v) for v in body_rates)
    return np.array(euler_rates_from_body_rates_xyz(phi, theta, p, q, r))


def euler_rates_from_body_rates_xyz(phi: float, theta: float, p: float, q: float,
                                    r: float) -> tuple[float, float, float]:
    """:func:`euler_rates_from_body_rates` on floats (the one copy of its formula)."""
    sp, cp = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < 1e-6:
        ct = math.copysign(1e-6, ct)
    tt = math.sin(theta) / ct
    return p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct


def body_rates_frd_to_model_euler_rates(att_model_rad, pqr_frd) -> np.ndarray:
    """MAVLink ATTITUDE rollspeed/pitchspeed/yawspeed (FRD) -> model Euler rates
    [dphi, dtheta, dpsi] given the model attitude."""
    return euler_rates_from_body_rates(att_model_rad, vec_frd_to_flu(pqr_frd))


def body_rates_frd_to_model_euler_rates_xyz(phi: float, theta: float, p_frd: float, q_frd: float,
                                            r_frd: float) -> tuple[float, float, float]:
    """:func:`body_rates_frd_to_model_euler_rates` on floats (FRD -> FLU: q and r change sign)."""
    return euler_rates_from_body_rates_xyz(phi, theta, float(p_frd), -float(q_frd), -float(r_frd))


def model_euler_rates_to_body_rates_frd(att_model_rad, euler_rates) -> np.ndarray:
    """Model Euler rates -> body rates (p, q, r) FRD as MAVLink reports them."""
    return vec_flu_to_frd(body_rates_from_euler_rates(att_model_rad, euler_rates))


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """[w, x, y, z] of the Z-Y-X Euler rotation (MAVLink's quaternion order)."""
    return np.array(quat_from_euler_xyz(roll, pitch, yaw))


def quat_from_euler_xyz(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """:func:`quat_from_euler` as a float tuple (the one copy of its formula)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quat(q) -> np.ndarray:
    """[roll, pitch, yaw] (Z-Y-X) of a quaternion [w, x, y, z] (normalised first)."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    pitch = math.asin(s)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def quat_ned_frd_from_model_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """The SET_ATTITUDE_TARGET / ATTITUDE_QUATERNION quaternion (NED -> FRD, [w, x, y, z])
    for a model attitude."""
    r, p, y = euler_model_to_ned(phi, theta, psi)
    return quat_from_euler(r, p, y)


def quat_ned_frd_from_model_euler_xyz(phi: float, theta: float,
                                      psi: float) -> tuple[float, float, float, float]:
    """:func:`quat_ned_frd_from_model_euler` on floats (model -> NED angles as
    :func:`euler_model_to_ned`)."""
    return quat_from_euler_xyz(phi, -theta, wrap_pi(-psi))


def model_euler_from_quat_ned_frd(q) -> np.ndarray:
    """Model [phi, theta, psi] from a NED->FRD quaternion [w, x, y, z]."""
    r, p, y = euler_from_quat(q)
    return euler_ned_to_model(r, p, y)
