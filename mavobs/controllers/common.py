"""Pieces every controller shares: output limits, argument checks, the command filter that
gives desired attitudes their derivatives, the thrust-direction inversion (paper 1 eq. 15 /
paper 2 eq. 15-16: virtual inputs Ux, Uy to desired roll and pitch) and the rotor-limited
wrench allocation.

All scalar ``math`` code on floats (a controller step is a few tens of microseconds); the
allocation's inner loops are numba-compiled (as the observers' kernels), the same operations.
:class:`Cascade` is the frame paper 1's backstepping and paper 2's SMC share: translational
laws -> thrust and desired tilt, filtered; attitude laws -> torques with the gyroscopic and
friction terms; allocation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from mavobs.controllers.base import Reference
from mavobs.errors import UserError
from mavobs.model.angles import wrap_pi  # noqa: F401  (re-exported for the controllers)
from mavobs.model import state as S
from mavobs.model.mixing import mixer_matrix
from mavobs.model.params import VehicleParams


class ControllerInputError(UserError, ValueError):
    """An estimate, reference or dt handed to a controller is unusable (one clear line)."""


@dataclass(frozen=True)
class Limits:
    """Output bounds shared by every controller (config table ``[limits]``).

    max_tilt_deg     largest roll/pitch the position loop may ask for (degrees)
    thrust_min_frac  collective thrust floor, fraction of the vehicle's max thrust
    thrust_max_frac  collective thrust ceiling, fraction of the vehicle's max thrust
    The rotor speed limits of the vehicle bound the torques (see :class:`Allocator`).
    """

    max_tilt_deg: float = 35.0
    thrust_min_frac: float = 0.05
    thrust_max_frac: float = 0.95

    def __post_init__(self):
        if not 0 < self.max_tilt_deg < 89:
            raise ValueError(f"limits.max_tilt_deg must be in (0, 89), got {self.max_tilt_deg}")
        if not 0 <= self.thrust_min_frac < self.thrust_max_frac <= 1:
            raise ValueError("limits: need 0 <= thrust_min_frac < thrust_max_frac <= 1")


def check_update_args(t, x_hat, ref, dt):
    """Validate one ``update``'s arguments. Returns (x (12,) float array, dt, pos, vel, acc)
    with the reference's pos, vel, acc as Python lists (float arithmetic in the laws)."""
    x = np.asarray(x_hat, dtype=float)
    if x.shape != (S.N_STATE,):
        raise ControllerInputError(f"estimate x_hat must have shape ({S.N_STATE},), got {x.shape}")
    if not math.isfinite(float(x.sum())):   # any NaN or inf makes the sum non-finite
        bad = [S.STATE_NAMES[i] for i in np.flatnonzero(~np.isfinite(x))]
        raise ControllerInputError(f"estimate has NaN or inf in {', '.join(bad)}: "
                                   "refusing to compute a command")
    if not isinstance(ref, Reference):
        raise ControllerInputError(f"ref must be a controllers.base.Reference, got {type(ref).__name__}")
    try:
        dt = float(dt)
        tf = float(t)
    except (TypeError, ValueError):
        raise ControllerInputError(f"t and dt must be numbers, got {t!r}, {dt!r}") from None
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(tf)):
        raise ControllerInputError(f"dt must be finite and > 0 seconds and t finite, got dt={dt}")
    rp, rv, ra = ref.pos_m.tolist(), ref.vel_m_s.tolist(), ref.acc_m_s2.tolist()
    if not math.isfinite(sum(rp) + sum(rv) + sum(ra) + ref.yaw_rad + ref.yaw_rate_rad_s
                         + ref.yaw_acc_rad_s2):
        raise ControllerInputError("reference has NaN or inf")
    return x, dt, rp, rv, ra


class CommandFilter:
    """Critically damped second-order filter per axis, ``p'' = w^2 (u - p) - 2 w p'``,
    integrated exactly for a held input over each dt (command-filtered backstepping: it gives
    the desired angles their first and second derivatives without differentiating noise).
    ``omega_rad_s <= 0`` passes the input through with zero derivatives."""

    def __init__(self, n: int, omega_rad_s: float):
        self.n = n
        self.w = float(omega_rad_s)
        self.p = [0.0] * n
        self.v = [0.0] * n
        self.started = False

    def reset(self) -> None:
        self.p = [0.0] * self.n
        self.v = [0.0] * self.n
        self.started = False

    def step(self, u: list[float], dt: float) -> tuple[list[float], list[float], list[float]]:
        """(value, rate, acceleration) after ``dt`` s with input ``u`` held."""
        w = self.w
        if w <= 0:
            return list(u), [0.0] * self.n, [0.0] * self.n
        if not self.started:
            self.p = list(u)
            self.started = True
        ex = math.exp(-w * dt)
        acc = [0.0] * self.n
        for i in range(self.n):
            e0 = self.p[i] - u[i]
            b = self.v[i] + w * e0
            e = (e0 + b * dt) * ex
            v = (self.v[i] - w * b * dt) * ex
            self.p[i] = u[i] + e
            self.v[i] = v
            acc[i] = -w * w * e - 2.0 * w * v
        return list(self.p), list(self.v), acc


def tilt_from_thrust_direction(ux: float, uy: float, psi: float,
                               max_tilt_rad: float) -> tuple[float, float]:
    """Desired (roll, pitch) rad whose thrust direction has world-x, world-y components
    (ux, uy) at heading psi: ux = c phi s theta c psi + s phi s psi, uy = c phi s theta s psi
    - s phi c psi (paper 1 eq. 15 with the digest's sign fix). The horizontal component is
    clipped to sin(max_tilt) and the angles to max_tilt."""
    n = math.hypot(ux, uy)
    lim = math.sin(max_tilt_rad)
    if n > lim:
        ux, uy = ux * lim / n, uy * lim / n
    sps, cps = math.sin(psi), math.cos(psi)
    phi = math.asin(max(-lim, min(lim, ux * sps - uy * cps)))
    st = (ux * cps + uy * sps) / math.cos(phi)
    theta = math.asin(max(-lim, min(lim, st)))
    return phi, theta


class Allocator:
    """Bounds a wrench to what the rotors can give, thrust first: the collective thrust is
    clipped to the limits, then roll/pitch torques are scaled down together until every
    rotor's squared speed fits, then yaw torque in what margin is left. Returns the wrench
    the rotors really produce and the rotor residual Om = w2 + w4 - w1 - w3 (gyroscopic
    input of the next step)."""

    def __init__(self, vehicle: VehicleParams, limits: Limits):
        m = mixer_matrix(vehicle)
        self.minv = np.linalg.inv(m)
        self.mixer = m
        self.b = vehicle.thrust_coeff_n_s2
        self.w2min = vehicle.rotor_speed_min_rad_s**2
        self.w2max = vehicle.rotor_speed_max_rad_s**2
        tmax = vehicle.max_thrust_n
        self.thrust_min_n = max(limits.thrust_min_frac * tmax, 4 * self.b * self.w2min)
        self.thrust_max_n = min(limits.thrust_max_frac * tmax, 4 * self.b * self.w2max)
        self._minv_rows = np.ascontiguousarray(self.minv, dtype=float)   # for the kernel
        self._lb = vehicle.arm_m * self.b
        self._d = vehicle.drag_coeff_n_m_s2

    def allocate(self, thrust_n: float, tx: float, ty: float, tz: float):
        """-> (wrench (4,) ndarray [U1, tau_x, tau_y, tau_z] achievable, omega_r rad/s)."""
        *wrench, om = _allocate_kernel(self._minv_rows, self.thrust_min_n, self.thrust_max_n,
                                       self.w2min, self.w2max, self.b, self._lb, self._d,
                                       float(thrust_n), float(tx), float(ty), float(tz))
        return np.array(wrench), om


@numba.njit(cache=True)
def _rotor_scale(w2min, w2max, base, delta):
    """The largest s in [0, 1] that keeps every base + s delta (squared rotor speeds) within
    [w2min, w2max]."""
    s = 1.0
    for i in range(4):
        d = delta[i]
        if d > 0.0:
            s = min(s, (w2max - base[i]) / d)
        elif d < 0.0:
            s = min(s, (w2min - base[i]) / d)
    return max(0.0, s)


@numba.njit(cache=True)
def _allocate_kernel(minv, thrust_min_n, thrust_max_n, w2min, w2max, b, lb, drag, thrust_n, tx, ty, tz):
    """:meth:`Allocator.allocate` compiled (it ran every control step at ~15 us in Python, 1/3
    of the controller; the same IEEE operations in the same order, so the same bits:
    tests/companion/test_perf_equivalence_loop.py runs it beside the plain Python).
    ``minv`` (4, 4) the inverse mixer, row r = rotor r. -> (U1, tau_x, tau_y, tau_z, Om)."""
    u1 = min(max(thrust_n, thrust_min_n), thrust_max_n)
    base = np.empty(4)
    drp = np.empty(4)
    dy = np.empty(4)
    for i in range(4):
        base[i] = minv[i, 0] * u1
        drp[i] = minv[i, 1] * tx + minv[i, 2] * ty
    s = _rotor_scale(w2min, w2max, base, drp)          # roll/pitch torques scaled together
    for i in range(4):
        base[i] = base[i] + s * drp[i]
        dy[i] = minv[i, 3] * tz
    sy = _rotor_scale(w2min, w2max, base, dy)          # yaw in the margin left
    w1 = min(max(base[0] + sy * dy[0], w2min), w2max)
    w2 = min(max(base[1] + sy * dy[1], w2min), w2max)
    w3 = min(max(base[2] + sy * dy[2], w2min), w2max)
    w4 = min(max(base[3] + sy * dy[3], w2min), w2max)
    # = mixer_matrix(p) @ w^2, written out (paper 2 eq. 7)
    return (b * (w1 + w2 + w3 + w4), lb * (w4 - w2), lb * (w3 - w1), drag * (w2 + w4 - w1 - w3),
            math.sqrt(w2) + math.sqrt(w4) - math.sqrt(w1) - math.sqrt(w3))


def sat(x: float, width: float) -> float:
    """Boundary-layer switching: sign(x) when width <= 0, else x/width clipped to [-1, 1]."""
    if width <= 0.0:
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    r = x / width
    return 1.0 if r > 1.0 else (-1.0 if r < -1.0 else r)


#: cos(phi) cos(theta) floor of the thrust tilt compensation U1 = m (g + az) / (c phi c theta)
MIN_TILT_COS = 0.3


class Cascade:
    """What paper 1's backstepping (eq. 20-23) and paper 2's SMC (eq. 26-27) share: the
    translational laws give accelerations (m/s^2, world z-up) that become U1 (N) and desired
    roll/pitch (rad) through the thrust direction, filtered for their derivatives; the attitude
    laws give angular accelerations (rad/s^2) that become torques (N m) with the model's
    gyroscopic, rotor and friction terms (the inverse of paper 1 eq. 6's rotational part); the
    allocator bounds them by the rotors. Subclasses set ``config`` (with ``limits`` and
    ``att_filter_rad_s``) and write ``update``."""

    def __init__(self, config, vehicle: VehicleParams):
        self.config = config
        self.vehicle = vehicle
        self.alloc = Allocator(vehicle, config.limits)
        self.max_tilt = math.radians(config.limits.max_tilt_deg)
        self.filter = CommandFilter(2, config.att_filter_rad_s)
        # the parameter vector as Python floats: the laws index it per step, and arithmetic
        # on numpy scalars costs several times that on floats (the same IEEE results)
        self._pv = vehicle.vector().tolist()
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self._om = 0.0

    def _thrust_and_tilt(self, ax, ay, az, x, dt):
        """Accelerations from the laws (drag not yet added back) and the state list ``x`` ->
        (U1 N, (phi_c, theta_c), their rates, their accelerations), filtered."""
        pv, m = self._pv, self.vehicle.mass_kg
        vx, vy, vz, phi, th, psi = x[3], x[4], x[5], x[6], x[7], x[8]
        ax += (pv[9] * vx + pv[15] * vx * abs(vx)) / m
        ay += (pv[10] * vy + pv[16] * vy * abs(vy)) / m
        az += (pv[11] * vz + pv[17] * vz * abs(vz)) / m
        u1 = m * (self.vehicle.g_m_s2 + az) / max(math.cos(phi) * math.cos(th), MIN_TILT_COS)
        u1 = min(max(u1, self.alloc.thrust_min_n), self.alloc.thrust_max_n)
        phi_d, th_d = tilt_from_thrust_direction(m * ax / u1, m * ay / u1, psi, self.max_tilt)
        return (u1,) + tuple(self.filter.step([phi_d, th_d], dt))

    def _allocate(self, u1, a_phi, a_th, a_psi, x):
        """Angular accelerations (rad/s^2) -> the achievable wrench (4,) [U1, tau_x, tau_y,
        tau_z] (N, N m); keeps the rotor residual Omega_r for the next gyroscopic term."""
        pv, om = self._pv, self._om
        dphi, dth, dpsi = x[9], x[10], x[11]
        ix, iy, iz, jr = pv[2], pv[3], pv[4], pv[5]
        tx = ix * a_phi - (iy - iz) * dth * dpsi - jr * dth * om + pv[12] * dphi
        ty = iy * a_th - (iz - ix) * dphi * dpsi + jr * dphi * om + pv[13] * dth
        tz = iz * a_psi - (ix - iy) * dphi * dth + pv[14] * dpsi
        wrench, self._om = self.alloc.allocate(u1, tx, ty, tz)
        return wrench
