"""Rotor mixing: the papers' "+" frame (paper 2 eq. 7-8; paper 1 eq. 8, 10), ArduPilot's QUAD X
and QUAD "+" layouts, and motor lag.

``w`` (4,) rotor speeds in rad/s, in the model's rotor order (``p.frame`` of the vehicle,
:mod:`mavobs.model.params`). The papers' "+" (``frame = "plus"``, the default) is kept
exactly as the papers write it: :func:`mixer_matrix` and :func:`rotor_residual` compute it
with the papers' expressions (eq. 7-8), not from the motor table below.

**ArduPilot's motor table** (libraries/AP_Motors/AP_MotorsMatrix.cpp, ``setup_quad_matrix``):
each motor k = 1..4 has an arm angle a_k (degrees from the nose, positive towards the right,
i.e. clockwise seen from above) and a yaw factor (AP_MOTORS_MATRIX_YAW_FACTOR_CCW = +1 for a
propeller spinning counter-clockwise seen from above, CW = -1); ``add_motor`` makes
roll_k = cos(a_k + 90 deg) = -sin(a_k) and pitch_k = cos(a_k), and the mixer adds
roll_k * roll + pitch_k * pitch + yaw_k * yaw to motor k's thrust, in FRD (roll right-down,
pitch nose-up, yaw nose-right positive). The tables, as ArduPilot has them:

==========================  =========================================================
FRAME_TYPE 1 QUAD X         1: +45 CCW (front right), 2: -135 CCW (back left),
(``frame = "x"``)           3: -45 CW (front left), 4: +135 CW (back right);
                            roll/pitch factors +-0.7071 (the 45 deg arms)
FRAME_TYPE 0 QUAD PLUS      1: +90 CCW (right), 2: -90 CCW (left), 3: 0 CW (front),
(``"plus_ardupilot"``)      4: 180 CW (back)
FRAME_TYPE 6 QUAD PLUSREV   the same arms, every spin reversed: 1 right CW, 2 left CW,
(``"plus"``, the papers')   3 front CCW, 4 back CCW = the papers' rotors 2, 4, 1, 3
==========================  =========================================================

(ArduPilot then rescales the factors to a largest magnitude of 0.5 in ``normalise_rpy_factors``:
a controller gain, not geometry; the physics here uses the arm geometry.)

**Frames.** The model is NWU world / FLU body, z up (:mod:`mavobs.model.state`); ArduPilot
is FRD. A rotor at arm angle a and distance l sits at FRD (l cos a, l sin a) = FLU
(l cos a, -l sin a); its thrust F = b w^2 along FLU +z gives the torque r x F =
(-l sin a F, -l cos a F, 0), and its drag reaction is -d w^2 about +z for a CCW propeller.
With FLU x = FRD x, FLU y = -FRD y, FLU z = -FRD z::

    tau_x (FLU roll)   =  l b sum_k roll_k  w_k^2     (= FRD roll torque)
    tau_y (FLU pitch)  = -l b sum_k pitch_k w_k^2     (= -FRD pitch torque)
    tau_z (FLU yaw)    = -d   sum_k yaw_k   w_k^2     (= -FRD yaw torque)
    Om                 = -sum_k yaw_k w_k             (CW speeds minus CCW speeds)

which for PLUSREV is exactly the papers' eq. 7-8 (tau_z = d (w2^2 + w4^2 - w1^2 - w3^2),
Om = w2 + w4 - w1 - w3: their rotors 2, 4 spin CW).

**Rotor order.** SERVO_OUTPUT_RAW servo k+1 (ArduPilot motor k+1) drives model rotor
``SERVO_TO_ROTOR[k]`` for every layout, so the model's rotor r is ArduPilot motor
``ROTOR_TO_MOTOR[r]``: rotor 1 = motor 3, rotor 2 = motor 1, rotor 3 = motor 4, rotor 4 =
motor 2. For the "+" layouts that is front, right, rear, left (the papers' numbering); for the
X it is front-left, front-right, back-right, back-left (each papers' rotor turned 45 deg
anticlockwise). ArduPilot's X and "+" spin the other way round from the papers' (rotors 1, 3
CW): their tau_z and Om are the papers' expressions negated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.model.params import FRAMES, VehicleParams
from mavobs.model.state import N_INPUT
from mavobs.model.validate import ConfigError

#: SERVO_TO_ROTOR[k] is the model rotor index (0-based) of servo output / ArduPilot motor k+1
#: (every layout; for the papers' "+": 0 front, 1 right, 2 rear, 3 left)
SERVO_TO_ROTOR = (1, 3, 0, 2)
#: ROTOR_TO_MOTOR[r]: the ArduPilot motor number (1-based) of model rotor r
ROTOR_TO_MOTOR = tuple(SERVO_TO_ROTOR.index(r) + 1 for r in range(4))

_CW, _CCW = -1.0, 1.0   # AP_MOTORS_MATRIX_YAW_FACTOR_CW / _CCW


@dataclass(frozen=True)
class Layout:
    """One quadrotor layout as ArduPilot's motor table: ``motors`` ((angle_deg, yaw_factor) of
    motors 1..4), ``frame_type`` its FRAME_TYPE (FRAME_CLASS 1, quad)."""

    frame: str
    frame_type: int
    ardupilot_name: str
    motors: tuple[tuple[float, float], ...]

    def factors(self) -> np.ndarray:
        """(3, 4) ArduPilot's roll, pitch, yaw factors (before normalisation) per MODEL rotor:
        roll = cos(angle + 90 deg), pitch = cos(angle) (add_motor), yaw = +1 CCW / -1 CW;
        magnitudes below 1e-12 (cos 90 deg) are exact zeros."""
        f = np.empty((3, 4))
        for r in range(4):
            ang, yaw = self.motors[ROTOR_TO_MOTOR[r] - 1]
            f[0, r] = math.cos(math.radians(ang + 90.0))
            f[1, r] = math.cos(math.radians(ang))
            f[2, r] = yaw
        f[np.abs(f) < 1e-12] = 0.0
        return f


LAYOUTS = {
    "plus": Layout("plus", 6, "QUAD/PLUSREV", ((90.0, _CW), (-90.0, _CW), (0.0, _CCW), (180.0, _CCW))),
    "x": Layout("x", 1, "QUAD/X", ((45.0, _CCW), (-135.0, _CCW), (-45.0, _CW), (135.0, _CW))),
    "plus_ardupilot": Layout("plus_ardupilot", 0, "QUAD/PLUS",
                             ((90.0, _CCW), (-90.0, _CCW), (0.0, _CW), (180.0, _CW))),
}
assert set(LAYOUTS) == set(FRAMES) - {"none"}
#: FRAME_CLASS of a quadrotor (ArduPilot MOTOR_FRAME_QUAD)
FRAME_CLASS_QUAD = 1
#: ArduPilot FRAME_TYPE (FRAME_CLASS 1) -> frame name
FRAME_OF_TYPE = {lay.frame_type: name for name, lay in LAYOUTS.items()}


def layout(p: VehicleParams) -> Layout:
    """The vehicle's rotor layout; ConfigError for ``frame = "none"`` (no layout known)."""
    lay = LAYOUTS.get(p.frame)
    if lay is None:
        raise ConfigError(f"vehicle {p.name}: frame '{p.frame}' has no rotor layout "
                          f"(choose one of {', '.join(LAYOUTS)})")
    return lay


def frame_from_ardupilot(frame_class, frame_type) -> str | None:
    """The frame name of ArduPilot's FRAME_CLASS / FRAME_TYPE, None when not modelled here."""
    if frame_class is None or frame_type is None or int(frame_class) != FRAME_CLASS_QUAD:
        return None
    return FRAME_OF_TYPE.get(int(frame_type))


def mixer_matrix(p: VehicleParams) -> np.ndarray:
    """M (4, 4) with [U1, tau_x, tau_y, tau_z] = M @ w**2 (FLU torques, model rotor order)."""
    b, d, l = p.thrust_coeff_n_s2, p.drag_coeff_n_m_s2, p.arm_m
    if p.frame == "plus":
        return np.array([
            [b, b, b, b],
            [0.0, -l * b, 0.0, l * b],      # tau_x = l b (w4^2 - w2^2)
            [-l * b, 0.0, l * b, 0.0],      # tau_y = l b (w3^2 - w1^2)
            [-d, d, -d, d],                 # tau_z = d (w2^2 + w4^2 - w1^2 - w3^2)
        ])
    f = layout(p).factors()
    return np.array([np.full(4, b), l * b * f[0], -l * b * f[1], -d * f[2]])


def rotor_signs(p: VehicleParams | None = None) -> np.ndarray:
    """(4,) +1 for a CW rotor, -1 for a CCW one (model order): Om = rotor_signs @ w."""
    if p is None or p.frame == "plus":
        return np.array([-1.0, 1.0, -1.0, 1.0])
    return -layout(p).factors()[2]


def rotor_residual(w: np.ndarray, p: VehicleParams | None = None) -> float:
    """Om (rad/s), the gyroscopic input: CW rotor speeds minus CCW ones. The papers' "+" (``p``
    None or frame "plus"): Om = w2 + w4 - w1 - w3 (paper 1, paper 2 eq. 8); ArduPilot's X and
    "+" spin the other way: Om = w1 + w3 - w2 - w4."""
    if p is None or p.frame == "plus":
        return float(w[1] + w[3] - w[0] - w[2])
    return float(rotor_signs(p) @ np.asarray(w, dtype=float))


def inputs_from_rotor_speeds(w: np.ndarray, p: VehicleParams) -> np.ndarray:
    """u (5,) = [U1, tau_x, tau_y, tau_z, Om] from rotor speeds ``w`` (4,) rad/s."""
    w = np.asarray(w, dtype=float)
    u = np.empty(N_INPUT)
    u[:4] = mixer_matrix(p) @ (w * w)
    u[4] = rotor_residual(w, p)
    return u


def rotor_speeds_from_inputs(wrench: np.ndarray, p: VehicleParams) -> np.ndarray:
    """Rotor speeds (4,) rad/s realising [U1, tau_x, tau_y, tau_z] (first four of ``u``),
    each squared speed clipped to the rotor limits (so a saturated wrench is not exact)."""
    w2 = np.linalg.solve(mixer_matrix(p), np.asarray(wrench, dtype=float)[:4])
    w2 = np.clip(w2, p.rotor_speed_min_rad_s**2, p.rotor_speed_max_rad_s**2)
    return np.sqrt(w2)


def motor_lag_step(w: np.ndarray, w_cmd: np.ndarray, dt: float, tau_s: float) -> np.ndarray:
    """Exact discretisation of the first-order lag tau dw/dt = w_cmd - w over ``dt`` seconds."""
    if tau_s <= 0:
        return np.array(w_cmd, dtype=float)
    a = np.exp(-dt / tau_s)
    return a * np.asarray(w, dtype=float) + (1.0 - a) * np.asarray(w_cmd, dtype=float)


def throttle_from_rotor_speed(w: np.ndarray, p: VehicleParams) -> np.ndarray:
    """A rotor's thrust fraction 0..1 of its maximum: t = (w / w_max)^2 (thrust = b w^2)."""
    return (np.asarray(w, dtype=float) / p.rotor_speed_max_rad_s) ** 2


def rotor_speed_from_throttle(t: np.ndarray, p: VehicleParams) -> np.ndarray:
    """Inverse of :func:`throttle_from_rotor_speed` (thrust fraction clipped to 0..1)."""
    return p.rotor_speed_max_rad_s * np.sqrt(np.clip(np.asarray(t, dtype=float), 0.0, 1.0))


def kernel_mixer(p: VehicleParams) -> np.ndarray:
    """The layout for compiled kernels (sim_vehicle.kernel), (NMIX,) = [code, M (16, row-major),
    inverse of M (16), rotor_signs (4)]: code 0 is the papers' "+" (the kernel keeps its
    written-out expressions of :func:`mixer_matrix`), 1 any other layout (these matrices)."""
    m = mixer_matrix(p)
    code = 0.0 if p.frame == "plus" else 1.0
    return np.concatenate([[code], m.ravel(), np.linalg.inv(m).ravel(), rotor_signs(p)])


NMIX = 37


# --- ArduCopter motor outputs (SERVO_OUTPUT_RAW) ----------------------------------------------
#: ArduCopter numbers the "+" frame's motors 1 right, 2 left, 3 front, 4 back and the X's
#: 1 front-right, 2 back-left, 3 front-left, 4 back-right (SERVO1..4); SERVO_TO_ROTOR above
#: puts each where the model's rotor order has it, for every layout.
PWM_MIN_US = 1000.0
PWM_MAX_US = 2000.0
#: ArduCopter's default MOT_THST_EXPO (thrust curve of its motor library)
ARDUCOPTER_THST_EXPO = 0.65


def thrust_fraction_from_actuator(a, expo: float = 0.0) -> np.ndarray:
    """ArduPilot's motor thrust curve (AP_MotorsMulticopter, MOT_THST_EXPO = ``expo``): the
    fraction of a rotor's maximum thrust, f = (1 - expo) a + expo a^2, of the actuator output
    a in 0..1 (a = (PWM - MOT_PWM_MIN) / (MOT_PWM_MAX - MOT_PWM_MIN)). expo 0: thrust linear in
    PWM; expo 1: PWM linear in rotor speed (thrust = b w^2)."""
    a = np.clip(np.asarray(a, dtype=float), 0.0, 1.0)
    return (1.0 - expo) * a + expo * a * a


def actuator_from_thrust_fraction(f, expo: float = 0.0) -> np.ndarray:
    """Inverse of :func:`thrust_fraction_from_actuator` (ArduPilot's thrust linearisation)."""
    f = np.clip(np.asarray(f, dtype=float), 0.0, 1.0)
    if expo <= 0.0:
        return f
    return ((expo - 1.0) + np.sqrt((1.0 - expo) ** 2 + 4.0 * expo * f)) / (2.0 * expo)


def servo_pwm_from_rotor_speeds(w: np.ndarray, p: VehicleParams, thrust_expo: float = 0.0,
                                pwm_min: float = PWM_MIN_US, pwm_max: float = PWM_MAX_US) -> np.ndarray:
    """SERVO1..4 PWM (us) for the model's rotor speeds ``w`` (4,) rad/s: rotor thrust fraction
    (w / w_max)^2 through the motors' thrust curve ``thrust_expo`` (MOT_THST_EXPO)."""
    a = actuator_from_thrust_fraction(throttle_from_rotor_speed(w, p), thrust_expo)
    pwm_rotor = pwm_min + (pwm_max - pwm_min) * a
    return np.array([pwm_rotor[r] for r in SERVO_TO_ROTOR])


def rotor_speeds_from_servo_pwm(pwm_us: np.ndarray, p: VehicleParams, thrust_expo: float = 0.0,
                                pwm_min: float = PWM_MIN_US, pwm_max: float = PWM_MAX_US) -> np.ndarray:
    """The model's rotor speeds (4,) rad/s from SERVO1..4 PWM (us): the inverse of
    :func:`servo_pwm_from_rotor_speeds` (the vehicle's rotor model and MOT_THST_EXPO)."""
    a = (np.asarray(pwm_us, dtype=float) - pwm_min) / (pwm_max - pwm_min)
    w_servo = rotor_speed_from_throttle(thrust_fraction_from_actuator(a, thrust_expo), p)
    w = np.empty(4)
    for k, r in enumerate(SERVO_TO_ROTOR):
        w[r] = w_servo[k]
    return w
