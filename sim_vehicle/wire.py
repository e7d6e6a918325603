"""The emulator's own conversions between its model frame and MAVLink's, written apart from
:mod:`mavobs.mavlink.frames` on purpose (issue 12): the companion converts what it receives
with that module, and if the emulator used it too, a sign or order error there would cancel
out end to end and no test would see it. Here everything goes through rotation matrices; the
tests compare the two implementations (and scipy's ``Rotation``) on random seeded states.

Frames (:mod:`mavobs.model.state`): the model's world is NWU (north, west, up), its body FLU
(forward, left, up), attitude as Z-Y-X Euler angles (psi about z, then theta about the new y,
then phi about the new x) with Euler-angle *rates* as states. MAVLink: world NED, body FRD,
ATTITUDE's roll/pitch/yaw the Z-Y-X angles of FRD in NED, rates p, q, r in FRD, quaternions
[w, x, y, z] (Hamilton) of the attitude of FRD in NED: its matrix takes FRD vectors into NED,
as ATTITUDE_QUATERNION, ATTITUDE_TARGET and SET_ATTITUDE_TARGET use it.

Both pairs are related by the half turn about the north (forward) axis, ``F = diag(1, -1, -1)``:
a world vector is ``v_ned = F v_nwu``, a body vector ``v_frd = F v_flu``, and an attitude
``R_ned_frd = F R_nwu_flu F`` (F is its own inverse). Angles are then read back from the
matrix, never by flipping signs of angles. Plain floats and tuples: this is the per-frame
path (hundreds of frames a second of simulated time under lock-step).
"""

from __future__ import annotations

import math

Mat = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

#: the half turn about the north / forward axis taking NWU to NED and FLU to FRD
F: Mat = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))


def _mv(m: Mat, v) -> tuple[float, float, float]:
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return (m[0][0] * x + m[0][1] * y + m[0][2] * z,
            m[1][0] * x + m[1][1] * y + m[1][2] * z,
            m[2][0] * x + m[2][1] * y + m[2][2] * z)


def _mm(a: Mat, b: Mat) -> Mat:
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def _t(m: Mat) -> Mat:
    return tuple(tuple(m[j][i] for j in range(3)) for i in range(3))


# --- vectors -----------------------------------------------------------------------------------
def ned_from_nwu(v) -> tuple[float, float, float]:
    """A world vector (position m, velocity m/s, force N) NWU -> NED."""
    return _mv(F, v)


def nwu_from_ned(v) -> tuple[float, float, float]:
    """A world vector NED -> NWU (F is its own inverse)."""
    return _mv(F, v)


def frd_from_flu(v) -> tuple[float, float, float]:
    """A body vector (rates rad/s, specific force m/s^2) FLU -> FRD."""
    return _mv(F, v)


def flu_from_frd(v) -> tuple[float, float, float]:
    return _mv(F, v)


# --- rotations ---------------------------------------------------------------------------------
def _rx(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def _ry(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


def _rz(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def matrix_from_euler_zyx(roll: float, pitch: float, yaw: float) -> Mat:
    """R = Rz(yaw) Ry(pitch) Rx(roll): body vectors -> world vectors (either frame pair)."""
    return _mm(_rz(yaw), _mm(_ry(pitch), _rx(roll)))


def euler_zyx_from_matrix(r: Mat) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz Ry Rx; pitch in [-pi/2, pi/2], yaw and roll in (-pi, pi]."""
    s = max(-1.0, min(1.0, -r[2][0]))
    return math.atan2(r[2][1], r[2][2]), math.asin(s), math.atan2(r[1][0], r[0][0])


def matrix_ned_frd_from_model(phi: float, theta: float, psi: float) -> Mat:
    """R_ned_frd = F R_nwu_flu F for a model attitude."""
    return _mm(F, _mm(matrix_from_euler_zyx(phi, theta, psi), F))


def euler_ned_from_model(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """ATTITUDE's (roll, pitch, yaw) for a model attitude, read from R_ned_frd."""
    return euler_zyx_from_matrix(matrix_ned_frd_from_model(phi, theta, psi))


def model_from_euler_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Model (phi, theta, psi) of an attitude given as MAVLink angles, read from R_nwu_flu."""
    return euler_zyx_from_matrix(_mm(F, _mm(matrix_from_euler_zyx(roll, pitch, yaw), F)))


def quat_from_matrix(r: Mat) -> tuple[float, float, float, float]:
    """[w, x, y, z] (w >= 0) of a rotation matrix, Shepperd's method (the largest of the
    four squared components first: no division by a small number)."""
    tr = r[0][0] + r[1][1] + r[2][2]
    cands = (tr, r[0][0], r[1][1], r[2][2])
    k = max(range(4), key=cands.__getitem__)
    if k == 0:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        q = (0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + r[0][0] - r[1][1] - r[2][2], 0.0))
        q = ((r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 + r[1][1] - r[0][0] - r[2][2], 0.0))
        q = ((r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 + r[2][2] - r[0][0] - r[1][1], 0.0))
        q = ((r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s)
    return q if q[0] >= 0 else (-q[0], -q[1], -q[2], -q[3])


def matrix_from_quat(q) -> Mat:
    """The rotation matrix of a quaternion [w, x, y, z] (normalised first)."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def quat_ned_frd_from_model(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """ATTITUDE_QUATERNION / ATTITUDE_TARGET's q for a model attitude."""
    return quat_from_matrix(matrix_ned_frd_from_model(phi, theta, psi))


def quat_from_euler_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    return quat_from_matrix(matrix_from_euler_zyx(roll, pitch, yaw))


def model_from_quat_ned_frd(q) -> tuple[float, float, float]:
    """Model (phi, theta, psi) of a SET_ATTITUDE_TARGET quaternion: R_nwu_flu = F R(q) F."""
    return euler_zyx_from_matrix(_mm(F, _mm(matrix_from_quat(q), F)))


# --- angular rates -----------------------------------------------------------------------------
def body_rates_flu_from_euler_rates(phi: float, theta: float, dphi: float, dtheta: float,
                                    dpsi: float) -> tuple[float, float, float]:
    """Body rates (FLU, rad/s) of Z-Y-X Euler-angle rates: each rate is about its own axis,
    taken into the body: the roll axis is the body x, the pitch axis the x-rotated y, the yaw
    axis z rotated back through pitch then roll: omega = e_x dphi + Rx^T e_y dtheta +
    Rx^T Ry^T e_z dpsi."""
    rxt = _t(_rx(phi))
    ryt = _t(_ry(theta))
    a = _mv(rxt, (0.0, dtheta, 0.0))
    b = _mv(rxt, _mv(ryt, (0.0, 0.0, dpsi)))
    return dphi + a[0] + b[0], a[1] + b[1], a[2] + b[2]


def body_rates_frd_from_model(att, euler_rates) -> tuple[float, float, float]:
    """ATTITUDE's rollspeed, pitchspeed, yawspeed (FRD) of the model's Euler rates."""
    return frd_from_flu(body_rates_flu_from_euler_rates(float(att[0]), float(att[1]),
                                                        float(euler_rates[0]), float(euler_rates[1]),
                                                        float(euler_rates[2])))


def wrap_pi(a: float) -> float:
    """An angle in (-pi, pi], by atan2 of its sine and cosine."""
    return math.atan2(math.sin(a), math.cos(a))


__all__ = ["ned_from_nwu", "nwu_from_ned", "frd_from_flu", "flu_from_frd", "euler_ned_from_model",
           "model_from_euler_ned", "quat_ned_frd_from_model", "quat_from_euler_ned",
           "model_from_quat_ned_frd", "body_rates_frd_from_model", "matrix_ned_frd_from_model",
           "euler_zyx_from_matrix", "matrix_from_euler_zyx", "quat_from_matrix", "matrix_from_quat",
           "wrap_pi"]
