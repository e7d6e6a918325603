"""Backstepping controller of paper 1 (ireaco2013, section III.1, eq. 16-21), all loops.

Each second-order channel q (roll, pitch, yaw, z; and x, y through the virtual inputs Ux, Uy)
with desired q_d and the estimated state (q^, dq^) is stabilised in two steps (eq. 16-19)::

    z1 = q_d - q^                                  tracking error             (eq. 16)
    dq* = dq_d + a1 z1                             virtual control            (eq. 18)
    z2 = dq^ - dq_d - a1 z1                        its error                  (eq. 16)
    V = z1^2/2 + z2^2/2                                                       (eq. 17)
    ddq_cmd = ddq_d + a1 (dq_d - dq^) + z1 - a2 z2                            (eq. 20-21)

so that dz1 = -a1 z1 - z2, dz2 = z1 - a2 z2 and dV = -a1 z1^2 - a2 z2^2 < 0 (the printed eq. 19
writes a1 dz1 for the a1 term and eq. 20 psi for phi; this is the derivation they abbreviate).
The plant's own terms are cancelled with the estimated state (paper 1 eq. 13)::

    tau_x = Ix ddphi_cmd   - (Iy - Iz) dtheta dpsi - Jr dtheta Om + Kaf_x dphi   (l U2, eq. 20)
    tau_y = Iy ddtheta_cmd - (Iz - Ix) dphi dpsi   + Jr dphi Om   + Kaf_y dtheta (l U3, eq. 21)
    tau_z = Iz ddpsi_cmd   - (Ix - Iy) dphi dtheta               + Kaf_z dpsi    (U4, eq. 21)
    U1    = m (g + ddz_cmd + drag_z / m) / (c phi c theta)                         (U1, eq. 21)
    Ux, Uy = m (ddx_cmd, ddy_cmd) + drag) / U1  ->  desired roll and pitch (eq. 15 inverted)

x and y have their own gain pairs (alpha_x, alpha_y: "more if x and y loops are separate").
The desired roll and pitch go through a critically damped command filter that supplies their
first two derivatives (command-filtered backstepping); yaw uses the reference's analytic ones.
The attitude stage's virtual control dq* is the Euler-rate feed-forward of the Command.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mavobs.controllers.base import Command, Reference
from mavobs.controllers.common import Cascade, Limits, check_update_args, wrap_pi

@dataclass(frozen=True)
class BacksteppingConfig:
    """Gains of paper 1 (positive; the paper prints none, ours are in the config file).

    alpha_roll = (alpha1, alpha2), alpha_pitch = (alpha3, alpha4), alpha_yaw = (alpha5, alpha6),
    alpha_z = (alpha7, alpha8) as in eq. 20-21; alpha_x, alpha_y for the virtual inputs.
    att_filter_rad_s: natural frequency of the desired-attitude command filter (0: none).
    """

    alpha_roll: tuple[float, float] = (10.0, 10.0)
    alpha_pitch: tuple[float, float] = (10.0, 10.0)
    alpha_yaw: tuple[float, float] = (4.0, 4.0)
    alpha_z: tuple[float, float] = (6.0, 10.0)
    alpha_x: tuple[float, float] = (2.0, 2.0)
    alpha_y: tuple[float, float] = (2.0, 2.0)
    att_filter_rad_s: float = 40.0
    limits: Limits = field(default_factory=Limits)
    controller: str = "backstepping"
    source: str = ""
    notes: str = ""

    def __post_init__(self):
        if self.controller != "backstepping":
            raise ValueError(f"this gains file is for controller '{self.controller}', not backstepping")
        for k in ("alpha_roll", "alpha_pitch", "alpha_yaw", "alpha_z", "alpha_x", "alpha_y"):
            if min(getattr(self, k)) <= 0:
                raise ValueError(f"{k}: backstepping gains must be > 0")
        if self.att_filter_rad_s < 0:
            raise ValueError("att_filter_rad_s must be >= 0")


def _channel(q_d, dq_d, ddq_d, q, dq, a1, a2, wrap=False):
    """(ddq_cmd, dq*) of the two-step backstepping law above."""
    z1 = q_d - q
    if wrap:
        z1 = wrap_pi(z1)
    z2 = dq - dq_d - a1 * z1
    return ddq_d + a1 * (dq_d - dq) + z1 - a2 * z2, dq_d + a1 * z1


class Backstepping(Cascade):
    """Paper 1's backstepping controller; see the module docstring for the laws."""

    name = "backstepping"

    def update(self, t: float, x_hat: np.ndarray, ref: Reference, dt: float) -> Command:
        x, dt, rp, rv, ra = check_update_args(t, x_hat, ref, dt)
        c = self.config
        xl = x.tolist()
        px, py, pz, vx, vy, vz, phi, th, psi, dphi, dth, dpsi = xl
        yaw, yaw_rate, yaw_acc = ref.yaw_rad, ref.yaw_rate_rad_s, ref.yaw_acc_rad_s2
        # translational loops -> accelerations the thrust must give (drag added back)
        ax, _ = _channel(rp[0], rv[0], ra[0], px, vx, *c.alpha_x)
        ay, _ = _channel(rp[1], rv[1], ra[1], py, vy, *c.alpha_y)
        az, _ = _channel(rp[2], rv[2], ra[2], pz, vz, *c.alpha_z)
        u1, (phi_c, th_c), (dphi_c, dth_c), (ddphi_c, ddth_c) = self._thrust_and_tilt(ax, ay, az, xl, dt)
        # attitude loops (eq. 20-21)
        a_phi, r_phi = _channel(phi_c, dphi_c, ddphi_c, phi, dphi, *c.alpha_roll)
        a_th, r_th = _channel(th_c, dth_c, ddth_c, th, dth, *c.alpha_pitch)
        a_psi, r_psi = _channel(yaw, yaw_rate, yaw_acc, psi, dpsi,
                                *c.alpha_yaw, wrap=True)
        wrench = self._allocate(u1, a_phi, a_th, a_psi, xl)
        return Command(
            wrench=wrench,
            att_target_rad=np.array([phi_c, th_c, yaw]),
            rate_ff_rad_s=np.array([r_phi, r_th, r_psi]),
            thrust_n=float(wrench[0]),
        )
