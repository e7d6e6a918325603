"""The plant the emulator flies: mavobs.model driven in fixed steps by the compiled kernel, plus
seeded sensors. Keeps the truth. No I/O, no clock (time is integer microseconds passed in).

Frames: model frame inside (world NWU, body FLU, Euler Z-Y-X, Euler-angle rates). The sensor
outputs below are still model-frame quantities; telemetry converts them with
:mod:`sim_vehicle.wire` (not the companion's mavobs.mavlink.frames).
"""

from __future__ import annotations

import math

import numpy as np

from mavobs.model import mixing
from mavobs.model.disturbances import Gust, InputDisturbance, Wind, WindState
from mavobs.model.params import VehicleParams
from mavobs.model.state import hover_state
from sim_vehicle import kernel as K

_SHAPES = {"sine": 0, "square": 1, "sawtooth": 2}


class Plant:
    """Truth state + rotor speeds + the controller arrays of :mod:`sim_vehicle.kernel`.

    ``physics_hz`` fixed RK4 steps per second (>= 500), ``loop_hz`` inner-loop rate; ``yaw_rad``
    the initial heading (model psi: NWU, positive left), at rest on the ground."""

    def __init__(self, vehicle: VehicleParams, physics_hz: int = 1000, loop_hz: int = 400,
                 wind: Wind | None = None, gusts: list[Gust] = (), input_dists: list[InputDisturbance] = (),
                 yaw_rad: float = 0.0):
        if physics_hz < 500 or 1_000_000 % physics_hz:
            raise ValueError(f"physics rate {physics_hz} Hz: choose >= 500 Hz dividing 1 MHz")
        if not 50 <= loop_hz <= physics_hz:
            raise ValueError(f"loop rate {loop_hz} Hz: choose 50..{physics_hz} Hz")
        self.dt_us = 1_000_000 // physics_hz
        self.loop_us = float(round(1e6 / loop_hz))
        self.t_us = 0
        self.x = hover_state(yaw_rad=yaw_rad)
        self.w = np.zeros(4)
        self.pv = vehicle.vector()
        self.lim = np.zeros(3)
        self.mx = np.zeros(mixing.NMIX)     # the rotor layout (mixing.kernel_mixer)
        self.cfg = np.zeros(K.NCFG)
        self.tgt = np.zeros(K.NTGT)
        self.cst = np.zeros(K.NCST)
        self.cst[K.S_GROUND] = 1.0
        self.tgt[K.T_ATT + 2] = yaw_rad          # the yaw target and the one in use: the heading
        self.cst[K.S_OUT_ATT + 2] = yaw_rad
        self.env = np.zeros(K.NENV)
        self.set_vehicle(vehicle)
        self.wind_state = WindState(wind or Wind())
        # row 0: the live force of the SIM_GUST_* parameters (always on); then the scheduled gusts
        g = np.zeros((len(gusts) + 1, 8))
        g[0, 7] = 1e18
        for i, gu in enumerate(gusts, start=1):
            g[i, 0:3] = gu.force_n
            g[i, 6] = gu.start_s
            g[i, 7] = gu.duration_s if math.isfinite(gu.duration_s) else 1e18
        self.gusts = g
        d = np.zeros((len(input_dists), 5))
        for i, di in enumerate(input_dists):
            d[i] = (di.channel, _SHAPES[di.shape], di.amplitude, di.period_s, di.start_s)
        self.idist = d
        self.env[K.E_WIND:K.E_WIND + 3] = self.wind_state.wind.mean_velocity_nwu()
        # load (or compile) the kernel now, not at the first event of a real-time run
        K.advance(0, 0, self.dt_us, self.loop_us, self.x, self.w, self.pv, self.lim, self.mx, self.cfg,
                  self.tgt, self.cst, self.env, self.gusts, self.idist)

    # --- parameters ---------------------------------------------------------------------
    def set_vehicle(self, vehicle: VehicleParams) -> None:
        """Swap the physical parameters live (in place: the kernel keeps the same arrays).
        The rotor layout follows ``vehicle.frame`` (ConfigError for ``"none"``)."""
        self.mx[:] = mixing.kernel_mixer(vehicle)
        self.vehicle = vehicle
        self.pv[:] = vehicle.vector()
        self.lim[:] = (vehicle.rotor_speed_min_rad_s, vehicle.rotor_speed_max_rad_s, vehicle.motor_tau_s)

    def set_live_force(self, force_nwu) -> None:
        """The always-on external force (world NWU, N) of the SIM_GUST_* parameters."""
        self.gusts[0, 0:3] = force_nwu

    def set_wind(self, wind: Wind) -> None:
        self.wind_state.wind = wind
        self.env[K.E_WIND:K.E_WIND + 3] = self.wind_state.step(0.0)

    @property
    def max_thrust_n(self) -> float:
        return 4.0 * self.pv[6] * self.lim[1] ** 2

    # --- time ---------------------------------------------------------------------------
    def advance_to(self, t_us: int) -> int:
        """Advance to the first physics step boundary >= ``t_us``; returns the new time."""
        n = -(-(int(t_us) - self.t_us) // self.dt_us)
        if n > 0:
            if self.wind_state.wind.turbulence_m_s > 0:
                self.env[K.E_WIND:K.E_WIND + 3] = self.wind_state.step(n * self.dt_us * 1e-6)
            self.t_us = int(K.advance(self.t_us, n, self.dt_us, self.loop_us, self.x, self.w, self.pv,
                                      self.lim, self.mx, self.cfg, self.tgt, self.cst, self.env,
                                      self.gusts, self.idist))
        return self.t_us

    # --- truth accessors (model frame) --------------------------------------------------
    @property
    def on_ground(self) -> bool:
        return self.cst[K.S_GROUND] > 0.5

    def rotor_commands(self) -> np.ndarray:
        return self.cst[K.S_WCMD:K.S_WCMD + 4].copy()

    def accel_world(self) -> np.ndarray:
        return self.cst[K.S_ACC:K.S_ACC + 3].copy()

    def specific_force_body_flu(self) -> np.ndarray:
        """Accelerometer truth: R^T (a - g_vec), body FLU, m/s^2 (at rest: [0, 0, +g])."""
        sf = self.accel_world()
        sf[2] += self.pv[8]
        return rotation_nwu_flu(*self.x[6:9]).T @ sf

    def inputs(self) -> np.ndarray:
        return self.cst[K.S_U:K.S_U + 5].copy()

    def disturbance(self) -> np.ndarray:
        return self.cst[K.S_DIST:K.S_DIST + 6].copy()


def rotation_nwu_flu(phi: float, theta: float, psi: float) -> np.ndarray:
    """R (3, 3) taking body FLU vectors to world NWU, Z-Y-X Euler (paper 1 eq. 1)."""
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    return np.array([
        [cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps],
        [cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps],
        [-sth, sph * cth, cph * cth],
    ])


class Sensors:
    """Seeded Gaussian noise on the truth (one generator, drawn in a fixed order per reading,
    so a run is reproducible from ``seed``). Standard deviations are read live from the
    parameter table (SIM_POS_RND m, SIM_VEL_RND m/s, SIM_ATT_RND deg, SIM_GYR1_RND deg/s,
    SIM_ACC1_RND m/s^2)."""

    def __init__(self, params, seed: int = 0):
        self.params = params
        self.rng = np.random.default_rng(seed)

    def _n(self, sd: float, k: int) -> np.ndarray:
        if sd <= 0:
            return np.zeros(k)
        return sd * self.rng.standard_normal(k)

    def position(self, x: np.ndarray) -> np.ndarray:
        return x[0:3] + self._n(self.params["SIM_POS_RND"], 3)

    def velocity(self, x: np.ndarray) -> np.ndarray:
        return x[3:6] + self._n(self.params["SIM_VEL_RND"], 3)

    def attitude(self, x: np.ndarray) -> np.ndarray:
        return x[6:9] + self._n(math.radians(self.params["SIM_ATT_RND"]), 3)

    def gyro(self, body_rates: np.ndarray) -> np.ndarray:
        return np.asarray(body_rates) + self._n(math.radians(self.params["SIM_GYR1_RND"]), 3)

    def accel(self, sf_flu: np.ndarray) -> np.ndarray:
        return sf_flu + self._n(self.params["SIM_ACC1_RND"], 3)


__all__ = ["Plant", "Sensors", "rotation_nwu_flu"]
