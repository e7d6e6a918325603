"""Sliding-mode controller of paper 2 (ekbf-smc-ga.txt, eq. 24-28), Table 2 gains.

Surfaces (eq. 24, 28), per axis, with e = q_d - q^ from the estimated state::

    s = de + alpha e,   de = dq_d - dq^

Derivation of the laws (the printed eq. 25-27 carry the switching term with the wrong sign,
which would give s ds > 0). With V = s^2/2 and the model ddq = f(x) + b u (paper 2 eq. 14)::

    ds = ddq_d - f - b u + alpha de
    u  = (ddq_d + alpha de - f + K sw(s)) / b   =>   ds = -K sw(s),   dV = -K s sw(s) < 0

sw(s) = sign(s) (``switching = "sign"``) or the saturated boundary layer sat(s / width)
(``switching = "sat"``, width per surface), which curbs chattering at the price of a residual
|s| <= width. Per channel this gives (torques carry the arm l: paper's U2 becomes l U2)::

    tau_x = Ix (ddphi_d + a_r de_phi + K_r sw(s_phi)) - (Iy - Iz) dtheta dpsi - Jr dtheta Om (26)
    tau_y = Iy (ddtheta_d + a_p de_theta + K_p sw(s_theta)) - (Iz - Ix) dphi dpsi + Jr dphi Om
    tau_z = Iz (ddpsi_d + a_yaw de_psi + K_yaw sw(s_psi)) - (Ix - Iy) dphi dtheta
    U1 = m (g + ddz_d + a_z de_z + K_z sw(s_z) + drag_z/m) / (c phi c theta)           (eq. 27)
    Ux = m (ddx_d + a_x de_x + K_x sw(s_x) + drag_x/m) / U1,  Uy likewise (a_y, K_y)   (eq. 27)

and Ux, Uy (the thrust direction's world x, y parts, paper 2 eq. 15) give the desired roll and
pitch.

Gain order. Table 2 lists alpha_i beside K_i, eq. 26-27 index K by law (K1 roll U2, K2 pitch U3,
K3 yaw U4, K4 z U1, K5 x Ux, K6 y Uy), but eq. 24 indexes alpha by surfaces in state order
(x, y, z, phi, theta, psi): the two conflict. We read each Table 2 row (alpha_i, K_i) as ONE
channel, in the law order of eq. 26-27: (roll, pitch, yaw, z, x, y). That is the reading under
which the paper's claim (attitudes settle in under 2 s) is reachable at all: in eq. 24's order
roll would get alpha = 0.60, whose sliding dynamics de = -0.6 e alone take ln(50)/0.6 = 6.5 s to
enter a 2 % band. ``configs/controllers/smc_eq24.toml`` ships the other reading for comparison.
The attitude stage's virtual control (the rate that zeroes s) dq_d + alpha e is the Command's
Euler-rate feed-forward.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mavobs.controllers.base import Command, Reference
from mavobs.controllers.common import Cascade, Limits, check_update_args, sat, wrap_pi
from mavobs.model.params import VehicleParams

SWITCHING = ("sign", "sat")
#: Table 2 of paper 2 (GA-tuned)
TABLE2_ALPHA = (3.58, 5.05, 3.40, 0.60, 3.60, 1.68)
TABLE2_K = (8.05, 13.65, 1.89, 0.43, 4.26, 5.01)
CHANNELS = ("roll", "pitch", "yaw", "z", "x", "y")
#: the 12 tuned parameters, in the order the GA and the gains file use
PARAM_NAMES = tuple(f"alpha_{c}" for c in CHANNELS) + tuple(f"K_{c}" for c in CHANNELS)

Six = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class SmcConfig:
    """alpha (surface slopes), k (switching gains) and boundary_layer (widths for ``sat``),
    each in channel order (roll, pitch, yaw, z, x, y) = Table 2 rows 1..6 (module docstring)."""

    alpha: Six = TABLE2_ALPHA
    k: Six = TABLE2_K
    switching: str = "sign"
    boundary_layer: Six = (0.1, 0.1, 0.1, 0.1, 0.1, 0.1)
    att_filter_rad_s: float = 40.0
    limits: Limits = field(default_factory=Limits)
    controller: str = "smc"
    source: str = ""
    notes: str = ""

    def __post_init__(self):
        if self.controller != "smc":
            raise ValueError(f"this gains file is for controller '{self.controller}', not smc")
        if min(self.alpha) <= 0 or min(self.k) <= 0:
            raise ValueError("smc: alpha and k must all be > 0")
        if self.switching not in SWITCHING:
            raise ValueError(f"smc: switching '{self.switching}': choose sign or sat")
        if self.switching == "sat" and min(self.boundary_layer) <= 0:
            raise ValueError("smc: boundary_layer widths must be > 0 with switching = 'sat'")
        if self.att_filter_rad_s < 0:
            raise ValueError("att_filter_rad_s must be >= 0")

    @property
    def params(self) -> np.ndarray:
        """The 12 tuned parameters (alpha, then k; channel order roll, pitch, yaw, z, x, y)."""
        return np.array([*self.alpha, *self.k])

    def with_params(self, params) -> "SmcConfig":
        import dataclasses

        p = [float(v) for v in params]
        return dataclasses.replace(self, alpha=tuple(p[:6]), k=tuple(p[6:12]))

    @property
    def widths(self) -> tuple[float, ...]:
        """Boundary-layer widths (roll, pitch, yaw, z, x, y); 0 = sign switching."""
        return self.boundary_layer if self.switching == "sat" else (0.0,) * 6


class Smc(Cascade):
    """Paper 2's sliding-mode controller; see the module docstring for the laws."""

    name = "smc"

    def __init__(self, config: SmcConfig, vehicle: VehicleParams):
        self._w = config.widths
        super().__init__(config, vehicle)

    def reset(self) -> None:
        super().reset()
        self.surfaces = np.zeros(6)  # last s (roll, pitch, yaw, z, x, y), for diagnostics

    def update(self, t: float, x_hat: np.ndarray, ref: Reference, dt: float) -> Command:
        x, dt, rp, rv, ra = check_update_args(t, x_hat, ref, dt)
        ar, ap, ay_, az_, ax_, ayy = self.config.alpha
        kr, kp, ky, kz, kx, kyy = self.config.k
        w = self._w  # roll, pitch, yaw, z, x, y
        xl = x.tolist()
        px, py, pz, vx, vy, vz, phi, th, psi, dphi, dth, dpsi = xl
        yaw, yaw_rate, yaw_acc = ref.yaw_rad, ref.yaw_rate_rad_s, ref.yaw_acc_rad_s2
        # translational surfaces (eq. 24) and laws (eq. 27; drag added back in the base)
        ex, dex = rp[0] - px, rv[0] - vx
        ey, dey = rp[1] - py, rv[1] - vy
        ez, dez = rp[2] - pz, rv[2] - vz
        sx, sy, sz = dex + ax_ * ex, dey + ayy * ey, dez + az_ * ez
        ax = ra[0] + ax_ * dex + kx * sat(sx, w[4])
        ay = ra[1] + ayy * dey + kyy * sat(sy, w[5])
        az = ra[2] + az_ * dez + kz * sat(sz, w[3])
        u1, (phi_c, th_c), (dphi_c, dth_c), (ddphi_c, ddth_c) = self._thrust_and_tilt(ax, ay, az, xl, dt)
        # rotational surfaces and laws (eq. 25-26)
        ephi, dephi = phi_c - phi, dphi_c - dphi
        eth, deth = th_c - th, dth_c - dth
        epsi, depsi = wrap_pi(yaw - psi), yaw_rate - dpsi
        sphi, sth, spsi = dephi + ar * ephi, deth + ap * eth, depsi + ay_ * epsi
        wrench = self._allocate(u1, ddphi_c + ar * dephi + kr * sat(sphi, w[0]),
                                ddth_c + ap * deth + kp * sat(sth, w[1]),
                                yaw_acc + ay_ * depsi + ky * sat(spsi, w[2]), xl)
        self.surfaces = np.array([sphi, sth, spsi, sz, sx, sy])
        return Command(
            wrench=wrench,
            att_target_rad=np.array([phi_c, th_c, yaw]),
            rate_ff_rad_s=np.array([dphi_c + ar * ephi, dth_c + ap * eth,
                                    yaw_rate + ay_ * epsi]),
            thrust_n=float(wrench[0]),
        )
