"""Paper 2's SMC (:class:`mavobs.controllers.smc.Smc`) vectorised over a population of gain
vectors: the same laws, command filter and rotor-limited allocation, line for line, on arrays
(N,). Tests check it against the scalar controller member by member."""

from __future__ import annotations

import math

import numpy as np

from mavobs.controllers.base import Reference
from mavobs.controllers.common import Allocator
from mavobs.controllers.common import MIN_TILT_COS
from mavobs.controllers.smc import SmcConfig
from mavobs.model.angles import wrap_pi_array
from mavobs.model.params import VehicleParams


def _sw(s: np.ndarray, width: float) -> np.ndarray:
    if width <= 0.0:
        return np.sign(s)
    return np.minimum(np.maximum(s * (1.0 / width), -1.0), 1.0)


def _wrap(a):
    return wrap_pi_array(a)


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
        pt = self._pt
        self._a_pos, self._k_pos = pt[[4, 5, 3]].copy(), pt[[10, 11, 9]].copy()   # rows x, y, z
        self._a_att, self._k_att = pt[0:3].copy(), pt[6:9].copy()                 # roll, pitch, yaw
        a = Allocator(vehicle, config.limits)
        self.minv = a.minv
        self.mixer = a.mixer
        self.w2min, self.w2max = a.w2min, a.w2max
        self.tmin, self.tmax = a.thrust_min_n, a.thrust_max_n
        self.lim = math.sin(math.radians(config.limits.max_tilt_deg))
        self.pv = vehicle.vector()
        self.w = config.widths
        self._w_pos = (self.w[4], self.w[5], self.w[3])
        self._w_att = tuple(self.w[0:3])
        self._inv_pos = None if min(self._w_pos) <= 0 else 1.0 / np.array(self._w_pos)[:, None]
        self._inv_att = None if min(self._w_att) <= 0 else 1.0 / np.array(self._w_att)[:, None]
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
        """Largest s in [0, 1] with w2min <= base + s delta <= w2max in every column (called
        under np.errstate; a zero delta constrains nothing)."""
        room = np.where(delta > 0, self.w2max - base, self.w2min - base)
        ratio = np.where(delta == 0, np.inf, room / delta).min(axis=1)
        return np.maximum(np.minimum(ratio, 1.0), 0.0)

    def update(self, t: float, X: np.ndarray, ref: Reference, dt: float):
        """-> (wrench (N, 4) achievable, omega_r (N,)) for states X (N, 12)."""
        WT, om = self.update_t(t, np.ascontiguousarray(X.T), ref, dt)
        return WT.T, om

    def update_t(self, t: float, XT: np.ndarray, ref: Reference, dt: float):
        """Column layout: states XT (12, N) -> (wrench (4, N), omega_r (N,)). The three
        position channels and the three attitude channels are each computed as one (3, N)
        block (same laws as :class:`mavobs.controllers.smc.Smc`)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self._update_t(XT, ref, dt)

    def _update_t(self, XT: np.ndarray, ref: Reference, dt: float):
        pv = self.pv
        m, g = pv[0], pv[8]
        # translational surfaces and laws, rows (x, y, z); params order (.., z, x, y)
        A, K = self._a_pos, self._k_pos
        V = XT[3:6]
        E = ref.pos_m[:, None] - XT[0:3]
        DE = ref.vel_m_s[:, None] - V
        Sx = DE + A * E
        acc = (ref.acc_m_s2[:, None] + A * DE + K * self._sw3(Sx, self._w_pos, self._inv_pos)
               + (pv[9:12, None] + pv[15:18, None] * np.abs(V)) * (1.0 / m) * V)
        phi, th, psi = XT[6], XT[7], XT[8]
        u1 = m * (g + acc[2]) / np.maximum(np.cos(phi) * np.cos(th), MIN_TILT_COS)
        u1 = np.minimum(np.maximum(u1, self.tmin), self.tmax)
        # thrust direction -> desired roll, pitch (common.tilt_from_thrust_direction)
        ux, uy = m * acc[0] / u1, m * acc[1] / u1
        n = np.hypot(ux, uy)
        lim = self.lim
        f = np.where(n > lim, lim / np.where(n > 0, n, 1.0), 1.0)
        ux, uy = ux * f, uy * f
        sps, cps = np.sin(psi), np.cos(psi)
        phi_d = np.arcsin(np.minimum(np.maximum(ux * sps - uy * cps, -lim), lim))
        st = (ux * cps + uy * sps) / np.cos(phi_d)
        th_d = np.arcsin(np.minimum(np.maximum(st, -lim), lim))
        pc, dc, ddc = self._filter(np.stack([phi_d, th_d], axis=1), dt)
        # attitude surfaces and laws, rows (roll, pitch, yaw)
        n_ = XT.shape[1]
        tgt = np.empty((3, n_))
        tgt[0:2] = pc.T
        tgt[2] = ref.yaw_rad
        rate = np.empty((3, n_))
        rate[0:2] = dc.T
        rate[2] = ref.yaw_rate_rad_s
        accd = np.empty((3, n_))
        accd[0:2] = ddc.T
        accd[2] = ref.yaw_acc_rad_s2
        Aa, Ka = self._a_att, self._k_att
        R = XT[9:12]
        Ea = _wrap(tgt - XT[6:9])
        DEa = rate - R
        Sa = DEa + Aa * Ea
        dd = accd + Aa * DEa + Ka * self._sw3(Sa, self._w_att, self._inv_att)
        ix, iy, iz, jr = pv[2], pv[3], pv[4], pv[5]
        om = self.om
        p, q, r = R
        tx = ix * dd[0] - (iy - iz) * q * r - jr * q * om + pv[12] * p
        ty = iy * dd[1] - (iz - ix) * p * r + jr * p * om + pv[13] * q
        tz = iz * dd[2] - (ix - iy) * p * q + pv[14] * r
        # rotor-limited allocation, thrust first (common.Allocator)
        c = self.minv
        base = u1[:, None] * c[:, 0]
        drp = tx[:, None] * c[:, 1] + ty[:, None] * c[:, 2]
        base = base + self._scale(base, drp)[:, None] * drp
        dy = tz[:, None] * c[:, 3]
        w2 = np.minimum(np.maximum(base + self._scale(base, dy)[:, None] * dy, self.w2min),
                        self.w2max)
        ws = np.sqrt(w2)
        self.om = ws[:, 1] + ws[:, 3] - ws[:, 0] - ws[:, 2]
        return self.mixer @ w2.T, self.om.copy()

    @staticmethod
    def _sw3(S: np.ndarray, widths, inv) -> np.ndarray:
        """sw of :func:`_sw` on a (3, N) block with one width per row (``inv`` = 1/width
        column when every width is > 0)."""
        if inv is not None:
            return np.minimum(np.maximum(S * inv, -1.0), 1.0)
        if max(widths) <= 0:
            return np.sign(S)
        return np.stack([_sw(S[i], widths[i]) for i in range(3)])
