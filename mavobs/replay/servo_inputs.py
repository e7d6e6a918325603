"""SERVO_OUTPUT_RAW PWM of a whole log -> inputs u, in one pass over arrays.

:func:`servo_inputs` gives, row for row, what :func:`mavobs.mavlink.measurement.inputs_from_servo`
gives for one message (the same IEEE operations in the same order: the elementwise thrust
curve and rotor-speed steps on an (N, 4) array, then each row's ``M @ w**2`` and rotor
residual with the layout's mixer matrix and rotor signs built once instead of once a message).
Replay converts every distinct SERVO_OUTPUT_RAW of a log; a message at a time, rebuilding the
layout's matrices each call, that was most of the collector's time after the read
(docs/replay_speed.md).
"""

from __future__ import annotations

import numpy as np

from mavobs.model import mixing
from mavobs.model.params import VehicleParams
from mavobs.model.state import N_INPUT


def servo_inputs(pwm: np.ndarray, vehicle: VehicleParams, thrust_expo: float = 0.0,
                 pwm_min: float = mixing.PWM_MIN_US,
                 pwm_max: float = mixing.PWM_MAX_US) -> np.ndarray:
    """u (N, 5) [U1, tau_x, tau_y, tau_z, Om] of servo1..4 PWM ``pwm`` (N, 4) us; a row is NaN
    where ``inputs_from_servo`` returns None (an output 0 or not finite, or a vehicle without
    a rotor layout: ``frame = "none"``)."""
    pwm = np.asarray(pwm, dtype=float).reshape(-1, 4)
    n = pwm.shape[0]
    out = np.full((n, N_INPUT), np.nan)
    if vehicle.frame not in mixing.LAYOUTS or n == 0:
        return out
    ok = np.isfinite(pwm).all(axis=1) & (pwm > 0).all(axis=1)
    a = (pwm - pwm_min) / (pwm_max - pwm_min)
    w_servo = mixing.rotor_speed_from_throttle(mixing.thrust_fraction_from_actuator(a, thrust_expo),
                                               vehicle)
    w = np.empty_like(w_servo)
    for k, r in enumerate(mixing.SERVO_TO_ROTOR):
        w[:, r] = w_servo[:, k]
    m = mixing.mixer_matrix(vehicle)
    plus = vehicle.frame == "plus"
    signs = None if plus else mixing.rotor_signs(vehicle)
    for i in np.flatnonzero(ok):
        wi = w[i]
        out[i, :4] = m @ (wi * wi)
        out[i, 4] = float(wi[1] + wi[3] - wi[0] - wi[2]) if plus else float(signs @ wi)
    return out
