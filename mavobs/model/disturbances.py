"""External disturbances as pure functions of time (seconds), seeded where random.

Two kinds:
- wrench disturbances: ``force_n`` (3,) world NWU and ``torque_nm`` (3,) body, added to the
  model's ``dist`` input: gusts (paper 1: 6 N along z from t = 10 s), constant wind through
  drag, turbulent wind;
- input-channel disturbances (paper 4): ``xi`` added to the inputs [U1, tau_x, tau_y, tau_z]
  (sine, square, sawtooth), the matched disturbances the SMCO/SMFO reconstruct.

Wind is a velocity (world NWU, m/s); its force is the drag of the air-relative velocity,
computed by :func:`wind_force_n` from the vehicle's drag coefficients.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs.model.params import VehicleParams


@dataclass(frozen=True)
class Gust:
    """A step force ``force_n`` (world NWU) from ``start_s`` for ``duration_s`` (inf: for ever).
    Paper 1's experiment: Gust(force_n=(0, 0, 6), start_s=10)."""

    force_n: tuple[float, float, float] = (0.0, 0.0, 6.0)
    start_s: float = 10.0
    duration_s: float = math.inf

    def force(self, t: float) -> np.ndarray:
        on = self.start_s <= t < self.start_s + self.duration_s
        return np.asarray(self.force_n, dtype=float) if on else np.zeros(3)


@dataclass(frozen=True)
class Wind:
    """Mean wind of ``speed_m_s`` blowing FROM ``from_dir_deg`` (compass, as ArduPilot's
    SIM_WIND_DIR), plus optional turbulence: first-order Gauss-Markov per axis with standard
    deviation ``turbulence_m_s`` and correlation time ``tau_s``, seeded."""

    speed_m_s: float = 0.0
    from_dir_deg: float = 0.0
    turbulence_m_s: float = 0.0
    tau_s: float = 2.0
    seed: int = 0

    def mean_velocity_nwu(self) -> np.ndarray:
        # blowing FROM the north (0 deg) means air moves south: -x in NWU
        a = math.radians(self.from_dir_deg)
        north, east = -self.speed_m_s * math.cos(a), -self.speed_m_s * math.sin(a)
        return np.array([north, -east, 0.0])


class WindState:
    """Stateful sampler of :class:`Wind` (the turbulence is a filtered seeded noise); stepped
    with the simulation's dt. No clock: the caller passes dt."""

    def __init__(self, wind: Wind):
        self.wind = wind
        self._rng = np.random.default_rng(wind.seed)
        self._gust = np.zeros(3)

    def step(self, dt: float) -> np.ndarray:
        """Advance ``dt`` seconds; return the air velocity (3,) world NWU, m/s."""
        w = self.wind
        if w.turbulence_m_s > 0:
            a = math.exp(-dt / w.tau_s)
            self._gust = a * self._gust + w.turbulence_m_s * math.sqrt(1 - a * a) * self._rng.standard_normal(3)
        return w.mean_velocity_nwu() + self._gust


def wind_force_n(vel_nwu: np.ndarray, wind_nwu: np.ndarray, p: VehicleParams) -> np.ndarray:
    """Extra force (3,) world NWU that wind adds to the model's drag: the model already applies
    drag on the ground velocity v; with wind the drag acts on v - w, so the difference is
    D(v) - D(v - w), with D(v) = Kdt v + 1/2 rho A C v|v| (paper 1 eq. 3, paper 2 eq. 9)."""
    v = np.asarray(vel_nwu, dtype=float)
    rel = v - np.asarray(wind_nwu, dtype=float)
    kdt = np.asarray(p.trans_drag_n_s_m)
    k2 = 0.5 * p.air_density_kg_m3 * p.drag_area_m2 * np.asarray(p.drag_cd)
    return (kdt * v + k2 * v * np.abs(v)) - (kdt * rel + k2 * rel * np.abs(rel))


@dataclass(frozen=True)
class InputDisturbance:
    """Paper 4's bounded additive input disturbance on one channel of [U1, tau_x, tau_y, tau_z].

    ``shape`` is ``sine``, ``square`` or ``sawtooth``; value at t (s) is
    ``amplitude * w(2 pi t / period_s)`` from ``start_s`` on, with w the unit waveform
    (sawtooth rising from -1 to 1 over a period). Paper 4 prints no amplitudes: they are chosen
    in its experiment config.
    """

    channel: int
    shape: str
    amplitude: float
    period_s: float
    start_s: float = 0.0

    def __post_init__(self):
        if self.shape not in ("sine", "square", "sawtooth"):
            raise ValueError(f"input disturbance shape '{self.shape}': choose sine, square or sawtooth")
        if not 0 <= self.channel < 4:
            raise ValueError(f"input disturbance channel {self.channel}: choose 0..3")
        if not self.period_s > 0:
            raise ValueError("input disturbance period_s must be > 0")

    def value(self, t: float) -> float:
        if t < self.start_s:
            return 0.0
        ph = (t - self.start_s) / self.period_s
        if self.shape == "sine":
            return self.amplitude * math.sin(2 * math.pi * ph)
        if self.shape == "square":
            return self.amplitude * (1.0 if (ph % 1.0) < 0.5 else -1.0)
        return self.amplitude * (2.0 * (ph % 1.0) - 1.0)


def input_disturbance_vector(dists, t: float) -> np.ndarray:
    """Sum of input disturbances at t: (4,) added to [U1, tau_x, tau_y, tau_z]."""
    xi = np.zeros(4)
    for d in dists:
        xi[d.channel] += d.value(t)
    return xi
