"""The controller contract.

    ctrl = SomeController(config, vehicle)
    ctrl.reset()
    cmd = ctrl.update(t, x_hat, ref, dt)   # t s, x_hat (12,) estimate, ref: Reference, dt s

``cmd`` is a :class:`Command`: the model inputs U1..U4 (newtons, newton-metres, body FLU) and
the attitude-thrust setpoint a companion sends to an autopilot (model frame; the MAVLink
boundary converts it to a NED->FRD quaternion and normalised thrust).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Command:
    """One controller output.

    wrench          (4,) [U1 thrust_n, tau_x_nm, tau_y_nm, tau_z_nm], body FLU
    att_target_rad  (3,) desired [roll, pitch, yaw], model frame (Z-Y-X Euler, z up)
    rate_ff_rad_s   (3,) Euler-rate feed-forward [dphi, dtheta, dpsi] (the attitude stage's
                    virtual control)
    thrust_n        float, collective thrust to ask for (normally wrench[0])
    """

    wrench: np.ndarray
    att_target_rad: np.ndarray
    rate_ff_rad_s: np.ndarray
    thrust_n: float


@dataclass(frozen=True)
class Reference:
    """A trajectory sample at time t, model frame (world NWU, z up), SI.

    pos_m, vel_m_s, acc_m_s2, jerk_m_s3, snap_m_s4 : (3,) each
    yaw_rad, yaw_rate_rad_s, yaw_acc_rad_s2        : float
    """

    pos_m: np.ndarray
    vel_m_s: np.ndarray
    acc_m_s2: np.ndarray
    jerk_m_s3: np.ndarray
    snap_m_s4: np.ndarray
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    yaw_acc_rad_s2: float = 0.0
