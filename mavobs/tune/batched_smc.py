"""Paper 2's SMC (:class:`mavobs.controllers.smc.Smc`) vectorised over a population of gain
vectors: the same laws, command filter and rotor-limited allocation, line for line, on arrays
(N,). Tests check it against the scalar controller member by member."""

from __future__ import annotations

import math

import numpy as np

from mavobs.controllers.base import Reference
from mavobs.controllers.common import Allocator
from mavobs.controllers.smc import MIN_TILT_COS, SmcConfig
from mavobs.model.params import VehicleParams


def _sw(s: np.ndarray, width: float) -> np.ndarray:
    if width <= 0.0:
        return np.sign(s)
    return np.minimum(np.maximum(s * (1.0 / width), -1.0), 1.0)


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class BatchSmc:
    """N SMC controllers sharing a vehicle and a base config (switching, widths, filter,
    limits) but each with its own 12 parameters ``params`` (N, 12): alpha then k, channel
    order (roll, pitch, yaw, z, x, y) as :attr:`SmcConfig.params`."""

    def __init__(self, config: SmcConfig, vehicle: VehicleParams, params: np.ndarray):
        self.config = config
        self.vehicle = vehicle
        self.params = np.asarray(params, dtype=float)
        if self.params.ndim != 2 or self.params.shape[1] != 12:
            raise ValueError(f"params must have shape (N, 12), got {self.params.shape}")
        self.n = self.params.shape[0]
        self._pt = np.ascontiguousarray(self.params.T)   # (12, N): one contiguous row per gain
        a = Allocator(vehicle, config.limits)
        self.minv = a.minv
        self.mixer = a.mixer
        self.w2min, self.w2max = a.w2min, a.w2max
        self.tmin, self.tmax = a.thrust_min_n, a.thrust_max_n
        self.lim = math.sin(math.radians(config.limits.max_tilt_deg))
        self.pv = vehicle.vector()
        self.w = config.widths
        self.wf = config.att_filter_rad_s
        self.reset()

    def reset(self) -> None:
        self.fp = np.zeros((self.n, 2))
        self.fv = np.zeros((self.n, 2))
        self.started = False
        self.om = np.zeros(self.n)

    def _filter(self, u: np.ndarray, dt: float):
        w = self.wf
        if w <= 0:
            return u, np.zeros_like(u), np.zeros_like(u)
        if not self.started:
            self.fp = u.copy()
            self.started = True
        ex = math.exp(-w * dt)
        e0 = self.fp - u
        b = self.fv + w * e0
        e = (e0 + b * dt) * ex
        v = (self.fv - w * b * dt) * ex
        self.fp = u + e
        self.fv = v
        return self.fp, v, -w * w * e - 2.0 * w * v

    def _scale(self, base, delta):
        """Largest s in [0, 1] with w2min <= base + s delta <= w2max in every column."""
        room = np.where(delta > 0, self.w2max - base, self.w2min - base)
        pos = delta != 0
        ratio = np.divide(room, delta, out=np.ones_like(base), where=pos)
        return np.maximum(np.minimum(ratio.min(axis=1), 1.0), 0.0)

    def update(self, t: float, X: np.ndarray, ref: Reference, dt: float):
        """-> (wrench (N, 4) achievable, omega_r (N,)) for states X (N, 12)."""
        ar, ap, ayw, az_, ax_, ayy, kr, kp, kyw, kz, kx, kyy = self._pt
        w = self.w
        pv = self.pv
        m, g = pv[0], pv[8]
        px, py, pz, vx, vy, vz, phi, th, psi, dphi, dth, dpsi = X.T
        rp, rv, ra = ref.pos_m, ref.vel_m_s, ref.acc_m_s2
        ex, dex = rp[0] - px, rv[0] - vx
        ey, dey = rp[1] - py, rv[1] - vy
        ez, dez = rp[2] - pz, rv[2] - vz
        sx, sy, sz = dex + ax_ * ex, dey + ayy * ey, dez + az_ * ez
        ax = ra[0] + ax_ * dex + kx * _sw(sx, w[4]) + (pv[9] * vx + pv[15] * vx * np.abs(vx)) / m
        ay = ra[1] + ayy * dey + kyy * _sw(sy, w[5]) + (pv[10] * vy + pv[16] * vy * np.abs(vy)) / m
        az = ra[2] + az_ * dez + kz * _sw(sz, w[3]) + (pv[11] * vz + pv[17] * vz * np.abs(vz)) / m
        u1 = m * (g + az) / np.maximum(np.cos(phi) * np.cos(th), MIN_TILT_COS)
        u1 = np.minimum(np.maximum(u1, self.tmin), self.tmax)
        # thrust direction -> desired roll, pitch (common.tilt_from_thrust_direction)
        ux, uy = m * ax / u1, m * ay / u1
        n = np.hypot(ux, uy)
        lim = self.lim
        f = np.where(n > lim, lim / np.where(n > 0, n, 1.0), 1.0)
        ux, uy = ux * f, uy * f
        sps, cps = np.sin(psi), np.cos(psi)
        phi_d = np.arcsin(np.minimum(np.maximum(ux * sps - uy * cps, -lim), lim))
        st = (ux * cps + uy * sps) / np.cos(phi_d)
        th_d = np.arcsin(np.minimum(np.maximum(st, -lim), lim))
        pc, dc, ddc = self._filter(np.stack([phi_d, th_d], axis=1), dt)
        ephi, dephi = pc[:, 0] - phi, dc[:, 0] - dphi
        eth, deth = pc[:, 1] - th, dc[:, 1] - dth
        epsi, depsi = _wrap(ref.yaw_rad - psi), ref.yaw_rate_rad_s - dpsi
        sphi, sth, spsi = dephi + ar * ephi, deth + ap * eth, depsi + ayw * epsi
        ix, iy, iz, jr = pv[2], pv[3], pv[4], pv[5]
        om = self.om
        tx = (ix * (ddc[:, 0] + ar * dephi + kr * _sw(sphi, w[0]))
              - (iy - iz) * dth * dpsi - jr * dth * om + pv[12] * dphi)
        ty = (iy * (ddc[:, 1] + ap * deth + kp * _sw(sth, w[1]))
              - (iz - ix) * dphi * dpsi + jr * dphi * om + pv[13] * dth)
        tz = (iz * (ref.yaw_acc_rad_s2 + ayw * depsi + kyw * _sw(spsi, w[2]))
              - (ix - iy) * dphi * dth + pv[14] * dpsi)
        # rotor-limited allocation, thrust first (common.Allocator)
        c = self.minv
        base = u1[:, None] * c[:, 0]
        drp = tx[:, None] * c[:, 1] + ty[:, None] * c[:, 2]
        base = base + self._scale(base, drp)[:, None] * drp
        dy = tz[:, None] * c[:, 3]
        w2 = np.minimum(np.maximum(base + self._scale(base, dy)[:, None] * dy, self.w2min),
                        self.w2max)
        wrench = w2 @ self.mixer.T
        ws = np.sqrt(w2)
        self.om = ws[:, 1] + ws[:, 3] - ws[:, 0] - ws[:, 2]
        return wrench, self.om.copy()
