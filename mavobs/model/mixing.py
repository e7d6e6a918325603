"""Rotor mixing of the papers' "+" frame (paper 2 eq. 7-8; paper 1 eq. 8, 10) and motor lag.

``w`` (4,) rotor speeds in rad/s, rotors numbered as in :mod:`mavobs.model.params`.
"""

from __future__ import annotations

import numpy as np

from mavobs.model.params import VehicleParams
from mavobs.model.state import N_INPUT


def mixer_matrix(p: VehicleParams) -> np.ndarray:
    """M (4, 4) with [U1, tau_x, tau_y, tau_z] = M @ w**2."""
    b, d, l = p.thrust_coeff_n_s2, p.drag_coeff_n_m_s2, p.arm_m
    return np.array([
        [b, b, b, b],
        [0.0, -l * b, 0.0, l * b],      # tau_x = l b (w4^2 - w2^2)
        [-l * b, 0.0, l * b, 0.0],      # tau_y = l b (w3^2 - w1^2)
        [-d, d, -d, d],                 # tau_z = d (w2^2 + w4^2 - w1^2 - w3^2)
    ])


def rotor_residual(w: np.ndarray) -> float:
    """Om = w2 + w4 - w1 - w3 (rad/s), the gyroscopic input (paper 1, paper 2 eq. 8)."""
    return float(w[1] + w[3] - w[0] - w[2])


def inputs_from_rotor_speeds(w: np.ndarray, p: VehicleParams) -> np.ndarray:
    """u (5,) = [U1, tau_x, tau_y, tau_z, Om] from rotor speeds ``w`` (4,) rad/s."""
    w = np.asarray(w, dtype=float)
    u = np.empty(N_INPUT)
    u[:4] = mixer_matrix(p) @ (w * w)
    u[4] = rotor_residual(w)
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


# --- ArduCopter "+" frame motor outputs ------------------------------------------------------
#: ArduCopter's "+" frame numbers its motors 1 right, 2 left, 3 front, 4 back (SERVO1..4).
#: SERVO_TO_ROTOR[k] is the papers' rotor index (0-based: 0 front, 1 right, 2 rear, 3 left) of
#: servo output k+1. Spin directions are the papers' (see params.py), not ArduCopter's.
SERVO_TO_ROTOR = (1, 3, 0, 2)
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
    """SERVO1..4 PWM (us) for the papers' rotor speeds ``w`` (4,) rad/s: rotor thrust fraction
    (w / w_max)^2 through the motors' thrust curve ``thrust_expo`` (MOT_THST_EXPO)."""
    a = actuator_from_thrust_fraction(throttle_from_rotor_speed(w, p), thrust_expo)
    pwm_rotor = pwm_min + (pwm_max - pwm_min) * a
    return np.array([pwm_rotor[r] for r in SERVO_TO_ROTOR])


def rotor_speeds_from_servo_pwm(pwm_us: np.ndarray, p: VehicleParams, thrust_expo: float = 0.0,
                                pwm_min: float = PWM_MIN_US, pwm_max: float = PWM_MAX_US) -> np.ndarray:
    """The papers' rotor speeds (4,) rad/s from SERVO1..4 PWM (us): the inverse of
    :func:`servo_pwm_from_rotor_speeds` (the vehicle's rotor model and MOT_THST_EXPO)."""
    a = (np.asarray(pwm_us, dtype=float) - pwm_min) / (pwm_max - pwm_min)
    w_servo = rotor_speed_from_throttle(thrust_fraction_from_actuator(a, thrust_expo), p)
    w = np.empty(4)
    for k, r in enumerate(SERVO_TO_ROTOR):
        w[r] = w_servo[k]
    return w
