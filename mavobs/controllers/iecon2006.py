"""Discrete-time input-output linearising controller of paper 3 (iecon2006, section II.A and
IV, eq. 5-8), outputs (X, Y, Z, psi) with characteristic numbers (3, 3, 1, 1).

The paper's Euler model (eq. 5), x(k+1) = x(k) + Ts (A x(k) + phi(x(k), u(k))), gives each
output a chain of integrators (eq. 6): z_j(k) = [y_j(k), ..., y_j(k + r_j)] and
y_j(k + r_j + 1) = v_j(k), with the tracking feedback (eq. 7)::

    v_j(k) = -L_j (z_j(k) - z_jref(k)) + y_jref(k + r_j + 1)

so that the tracking error obeys eps(k+1) = (A_j - B_j L_j) eps(k) (eq. 8); the paper's L1..L4
put the poles at 0.52..0.80. This module computes the chain states by iterating the Euler
model itself (no hand expansion), in the order that makes each step solvable:

- Z and psi (r = 1): Z(k+2) = Z + 2 Ts dZ + Ts^2 ddZ(k) -> ddZ(k), hence U1(k) =
  m (ddZ + g + drag/m) / (c phi c theta); likewise ddpsi(k) -> tau_psi.
- X and Y (r = 3): with U1 held over the horizon (the paper's characteristic number 3 treats
  the thrust as given by the Z loop), X(k+1..k+3) follow from the state, and
  X(k+4) = X(k+3) + Ts dX(k+2) + Ts^2 ddX(k+2), where ddX(k+2) = U1/m Ux(eta(k+2)).
  v_1, v_2 fix ddX(k+2), ddY(k+2): the thrust direction wanted at k+2, i.e. the desired roll
  and pitch eta_d(k+2) (eq. 15 of paper 1 inverted). The Euler model's eta(k+2) = eta +
  2 Ts deta + Ts^2 ddeta(k) would give ddeta(k) = (eta_d(k+2) - eta - 2 Ts deta) / Ts^2.

Departure from the paper (``attitude_prediction``, default "zoh"). The plant is continuous and
the torque is held over each sample, so eta really moves as eta(k+2) = eta + 2 Ts deta +
(3/2) Ts^2 ddeta(k) + (1/2) Ts^2 ddeta(k+1). Inverting the Euler form on that plant leaves a
closed-loop pole at -0.58 in the linearised X chain (Ts = 1/14, paper's L1): the roll and pitch
torques alternate sign every sample, saturate, and lock into a period-2 limit cycle. Inverting
the held-torque form with the next sample's torque not yet decided,
ddeta(k) = (eta_d(k+2) - eta - 2 Ts deta) / (3/2 Ts^2), moves those poles to 0.43 +- 0.33j and
0.77 +- 0.07j (all |p| < 0.78). "euler" keeps the paper's form. Z and psi keep the Euler form
(their chains stay well damped either way: poles 0.85/0.71 and 0.73/0.33).

``max_ang_acc_rad_s2`` (0 = off, the paper) bounds the commanded Euler-angle accelerations.
The design reaches its attitude target in two samples, so an estimation error of 10 degrees
asks for about 23 rad/s^2 for a whole sample; a paper-3 observer, itself an Euler model,
mispredicts by Ts^2/2 ddeta under such torques, and the coupled loop can swing through large
tilts before settling. The bound keeps the loop where the Euler model holds.

Torques invert the model's rotational dynamics (mavobs.model.dynamics) with the estimated
rates. Sampling: the gains are per step at ``ts_s``; when the controller is stepped with another
dt, the closed-loop poles are moved to p^(dt/Ts) (the same continuous-time rates) and L is
recomputed (``resample_gains``). The Command's attitude target is eta_d(k+2); its rate
feed-forward the Euler rate the model reaches next sample, deta + Ts ddeta.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mavobs.controllers.base import Command, Reference
from mavobs.controllers.common import (MIN_TILT_COS, Allocator, Limits, check_update_args,
                                       tilt_from_thrust_direction, wrap_pi)
from mavobs.model.params import VehicleParams


@dataclass(frozen=True)
class Iecon2006Config:
    """Paper 3's gains (section IV.B) and sampling period.

    L1 (X, 4), L2 (Y, 4), L3 (Z, 2), L4 (psi, 2): v_j = -L_j (z_j - z_jref) + y_jref(k+r_j+1),
    coefficients for [y(k), y(k+1), ...] in that order. ts_s: the design sampling period.
    attitude_prediction: "zoh" (held torque, default) or "euler" (the paper's form).
    max_ang_acc_rad_s2: bound on the commanded Euler-angle accelerations (0: none).
    """

    L1: tuple[float, float, float, float] = (0.0994, -0.7081, 1.8917, -2.2460)
    L2: tuple[float, float, float, float] = (0.0497, -0.4215, 1.3391, -1.8900)
    L3: tuple[float, float] = (0.6240, -1.5800)
    L4: tuple[float, float] = (0.3300, -1.1500)
    ts_s: float = 1.0 / 14.0
    resample_gains: bool = True
    attitude_prediction: str = "zoh"
    max_ang_acc_rad_s2: float = 0.0
    limits: Limits = field(default_factory=Limits)
    controller: str = "iecon2006"
    source: str = ""
    notes: str = ""

    def __post_init__(self):
        if self.controller != "iecon2006":
            raise ValueError(f"this gains file is for controller '{self.controller}', not iecon2006")
        if self.attitude_prediction not in ("zoh", "euler"):
            raise ValueError(f"attitude_prediction '{self.attitude_prediction}': choose zoh or euler")
        if self.max_ang_acc_rad_s2 < 0:
            raise ValueError("max_ang_acc_rad_s2 must be >= 0 (0: no bound)")
        if not self.ts_s > 0:
            raise ValueError(f"ts_s must be > 0, got {self.ts_s}")
        for k in ("L1", "L2", "L3", "L4"):
            r = chain_poles(getattr(self, k))
            if np.abs(r).max() >= 1.0:
                raise ValueError(f"{k}: closed-loop poles {np.round(r, 3).tolist()} are not "
                                 "inside the unit disc")


def chain_poles(L) -> np.ndarray:
    """Eigenvalues of A_j - B_j L_j: roots of z^n + L[n-1] z^(n-1) + ... + L[0]."""
    L = np.asarray(L, dtype=float)
    return np.roots(np.r_[1.0, L[::-1]])


def gains_for_poles(poles) -> np.ndarray:
    """Inverse of :func:`chain_poles`: L (n,) placing A_j - B_j L_j at ``poles``."""
    c = np.real(np.poly(poles))        # [1, c1, ..., cn] highest power first
    return c[1:][::-1].copy()


def resample(L, ts_s: float, dt: float) -> np.ndarray:
    """L for step ``dt`` whose poles are those of L at ``ts_s`` mapped as p^(dt/ts_s)."""
    p = chain_poles(L).astype(complex)
    return gains_for_poles(p ** (dt / ts_s))


class Iecon2006:
    """Paper 3's discrete input-output linearising controller; see the module docstring."""

    name = "iecon2006"

    def __init__(self, config: Iecon2006Config, vehicle: VehicleParams):
        self.config = config
        self.vehicle = vehicle
        self.ts_s = config.ts_s
        self.alloc = Allocator(vehicle, config.limits)
        self.max_tilt = math.radians(config.limits.max_tilt_deg)
        self._pv = vehicle.vector()
        self._gain_cache: dict[float, tuple] = {}
        self._att_den = 1.5 if config.attitude_prediction == "zoh" else 1.0
        self.reset()

    def reset(self) -> None:
        self._om = 0.0

    def gains(self, dt: float) -> tuple[list[float], ...]:
        """(L1, L2, L3, L4) for a step of ``dt`` s (the config's when dt = ts_s)."""
        c = self.config
        key = round(dt, 6)
        if key not in self._gain_cache:
            if not c.resample_gains or abs(key - c.ts_s) < 1e-9:
                g = (c.L1, c.L2, c.L3, c.L4)
            else:
                g = tuple(resample(L, c.ts_s, dt) for L in (c.L1, c.L2, c.L3, c.L4))
            if len(self._gain_cache) > 64:
                self._gain_cache.clear()
            self._gain_cache[key] = tuple([float(v) for v in L] for L in g)
        return self._gain_cache[key]

    def update(self, t: float, x_hat: np.ndarray, ref: Reference, dt: float) -> Command:
        """The law with y_ref(k + i) from the Taylor expansion of the present sample ``ref``
        (all a flight's controller is given)."""
        x, dt, _, _, _ = check_update_args(t, x_hat, ref, dt)
        psir = [ref.yaw_rad + i * dt * ref.yaw_rate_rad_s + (i * dt) ** 2 / 2 * ref.yaw_acc_rad_s2
                for i in range(3)]
        return self._law(x, self._future(ref, dt, 5), psir, dt)

    def update_previewed(self, t: float, x_hat: np.ndarray, refs, dt: float) -> Command:
        """The law with y_ref(k + i) the trajectory's own samples, as eq. 7 writes it: ``refs``
        the references at t + i dt, i = 0..4 (a sequence of 5 :class:`Reference`)."""
        if len(refs) < 5:
            raise ValueError(f"iecon2006: update_previewed needs the references at k..k+4, got {len(refs)}")
        x, dt, _, _, _ = check_update_args(t, x_hat, refs[0], dt)
        return self._law(x, [r.pos_m.tolist() for r in refs[:5]], [r.yaw_rad for r in refs[:3]], dt)

    # the reference y_ref(k + i) needs the trajectory at future samples: use its Taylor
    # expansion from the analytic derivatives (exact for polynomials up to degree 4; for the
    # helix at k + 4 the remainder is r (w h)^5 / 120 = 4e-5 m)
    @staticmethod
    def _future(ref: Reference, T: float, n: int) -> list[list[float]]:
        p, v, a = ref.pos_m.tolist(), ref.vel_m_s.tolist(), ref.acc_m_s2.tolist()
        j, s = ref.jerk_m_s3.tolist(), ref.snap_m_s4.tolist()
        out = []
        for i in range(n):
            h = i * T
            c2, c3, c4 = h * h / 2, h**3 / 6, h**4 / 24
            out.append([p[k] + h * v[k] + c2 * a[k] + c3 * j[k] + c4 * s[k] for k in range(3)])
        return out

    def _law(self, x: np.ndarray, fut: list, psir: list, T: float) -> Command:
        """The law at x^(k) (12,) with ``fut[i]`` the position reference [x, y, z] m at k + i
        (i = 0..4) and ``psir[i]`` the yaw reference rad at k + i (i = 0..2), T s the step."""
        L1, L2, L3, L4 = self.gains(T)
        p, pv = self.vehicle, self._pv
        m, g = p.mass_kg, p.g_m_s2
        X, Y, Z, vx, vy, vz, phi, th, psi, dphi, dth, dpsi = x.tolist()
        # --- Z chain (r = 1): z3 = [Z(k), Z(k+1)]
        z1n = Z + T * vz
        v3 = -L3[0] * (Z - fut[0][2]) - L3[1] * (z1n - fut[1][2]) + fut[2][2]
        ddz = (v3 - Z - 2 * T * vz) / (T * T)
        u1 = m * (ddz + g + (pv[11] * vz + pv[17] * vz * abs(vz)) / m)
        u1 /= max(math.cos(phi) * math.cos(th), MIN_TILT_COS)
        u1 = min(max(u1, self.alloc.thrust_min_n), self.alloc.thrust_max_n)
        # --- psi chain (r = 1)
        e0 = wrap_pi(psi - psir[0])
        e1 = wrap_pi(psi + T * dpsi - psir[1])
        v4 = -L4[0] * e0 - L4[1] * e1 + psir[2]
        ddpsi = (wrap_pi(v4 - psi) - 2 * T * dpsi) / (T * T)
        # --- X, Y chains (r = 3): iterate the Euler model with U1 held
        def acc_xy(ph, tt, ps, vxx, vyy):
            ux = math.cos(ph) * math.sin(tt) * math.cos(ps) + math.sin(ph) * math.sin(ps)
            uy = math.cos(ph) * math.sin(tt) * math.sin(ps) - math.sin(ph) * math.cos(ps)
            return ((u1 * ux - pv[9] * vxx - pv[15] * vxx * abs(vxx)) / m,
                    (u1 * uy - pv[10] * vyy - pv[16] * vyy * abs(vyy)) / m)

        ax0, ay0 = acc_xy(phi, th, psi, vx, vy)
        X1, Y1 = X + T * vx, Y + T * vy
        vx1, vy1 = vx + T * ax0, vy + T * ay0
        phi1, th1, psi1 = phi + T * dphi, th + T * dth, psi + T * dpsi
        ax1, ay1 = acc_xy(phi1, th1, psi1, vx1, vy1)
        X2, Y2 = X1 + T * vx1, Y1 + T * vy1
        vx2, vy2 = vx1 + T * ax1, vy1 + T * ay1
        X3, Y3 = X2 + T * vx2, Y2 + T * vy2
        zx = (X, X1, X2, X3)
        zy = (Y, Y1, Y2, Y3)
        v1 = fut[4][0] - sum(L1[i] * (zx[i] - fut[i][0]) for i in range(4))
        v2 = fut[4][1] - sum(L2[i] * (zy[i] - fut[i][1]) for i in range(4))
        ax2 = (v1 - X3 - T * vx2) / (T * T)
        ay2 = (v2 - Y3 - T * vy2) / (T * T)
        # drag at k+2 is added back, then the thrust direction wanted at k+2
        ax2 += (pv[9] * vx2 + pv[15] * vx2 * abs(vx2)) / m
        ay2 += (pv[10] * vy2 + pv[16] * vy2 * abs(vy2)) / m
        psi2 = psi + 2 * T * dpsi + T * T * ddpsi
        phi_d, th_d = tilt_from_thrust_direction(m * ax2 / u1, m * ay2 / u1, psi2, self.max_tilt)
        ddphi = (phi_d - phi - 2 * T * dphi) / (self._att_den * T * T)
        ddth = (th_d - th - 2 * T * dth) / (self._att_den * T * T)
        amax = self.config.max_ang_acc_rad_s2
        if amax > 0:
            ddphi = min(max(ddphi, -amax), amax)
            ddth = min(max(ddth, -amax), amax)
            ddpsi = min(max(ddpsi, -amax), amax)
        # --- torques from the rotational model (mavobs.model.dynamics)
        ix, iy, iz, jr = pv[2], pv[3], pv[4], pv[5]
        om = self._om
        tx = ix * ddphi - (iy - iz) * dth * dpsi - jr * dth * om + pv[12] * dphi
        ty = iy * ddth - (iz - ix) * dphi * dpsi + jr * dphi * om + pv[13] * dth
        tz = iz * ddpsi - (ix - iy) * dphi * dth + pv[14] * dpsi
        wrench, self._om = self.alloc.allocate(u1, tx, ty, tz)
        return Command(
            wrench=wrench,
            att_target_rad=np.array([phi_d, th_d, psi2]),
            rate_ff_rad_s=np.array([dphi + T * ddphi, dth + T * ddth, dpsi + T * ddpsi]),
            thrust_n=float(wrench[0]),
        )
