"""Physical parameters of a quadrotor (SI). The shipped ones are ``configs/vehicles/NAME.toml``,
read at the edge (:func:`mavobs.config.load_vehicle`); this module reads no file.

``frame`` selects the rotor layout (:mod:`mavobs.model.mixing` has the tables and the frame
conventions): ``"plus"`` (default) the papers' "+" (= ArduPilot's QUAD PLUSREV, FRAME_TYPE 6),
``"x"`` ArduPilot's QUAD X (FRAME_TYPE 1), ``"plus_ardupilot"`` ArduPilot's QUAD "+"
(FRAME_TYPE 0: the papers' arms, spins reversed), ``"none"`` no layout known (an autopilot
frame mavobs does not model: servo outputs give no inputs; not simulable).

The papers' "+" frame in the body FLU axes (paper 2 eq. 7-8)::

    rotor 1 front (+x), spins CCW seen from above (+z)
    rotor 2 right (-y), spins CW
    rotor 3 rear  (-x), spins CCW
    rotor 4 left  (+y), spins CW

so that U1 = b sum w_i^2, tau_x = l b (w4^2 - w2^2), tau_y = l b (w3^2 - w1^2),
tau_z = d (w2^2 + w4^2 - w1^2 - w3^2) and Om = w2 + w4 - w1 - w3 (see ``mixing``).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavobs.model.validate import ConfigError

#: the rotor layouts ``frame`` accepts (see the module docstring)
FRAMES = ("plus", "x", "plus_ardupilot", "none")


@dataclass(frozen=True)
class VehicleParams:
    """One vehicle. Every field SI; ``source`` says where each number comes from."""

    name: str
    source: str
    mass_kg: float
    arm_m: float                          # l, centre of mass to rotor axis
    inertia_kg_m2: tuple[float, float, float]  # Ix, Iy, Iz (body principal axes)
    rotor_inertia_kg_m2: float            # Jr
    thrust_coeff_n_s2: float              # b: rotor thrust = b w^2
    drag_coeff_n_m_s2: float              # d: rotor drag torque = d w^2
    g_m_s2: float = 9.81
    trans_drag_n_s_m: tuple[float, float, float] = (0.0, 0.0, 0.0)    # Kdt (paper 1 eq. 3)
    rot_friction_n_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)  # Kaf (paper 1 eq. 9)
    air_density_kg_m3: float = 1.293      # rho (paper 2 eq. 9)
    drag_area_m2: float = 0.0             # A of 1/2 rho A C v^2 (0 disables quadratic drag)
    drag_cd: tuple[float, float, float] = (0.25, 0.25, 0.25)          # C (paper 2 eq. 10)
    motor_tau_s: float = 0.02             # first-order motor lag time constant
    rotor_speed_min_rad_s: float = 0.0
    rotor_speed_max_rad_s: float = 1000.0
    frame: str = "plus"                   # rotor layout, one of FRAMES (mixing.LAYOUTS)
    notes: str = ""

    def __post_init__(self):
        if self.frame not in FRAMES:
            raise ConfigError(f"vehicle {self.name}: frame '{self.frame}': choose one of "
                              f"{', '.join(FRAMES)}")
        pos = {
            "mass_kg": self.mass_kg, "arm_m": self.arm_m, "g_m_s2": self.g_m_s2,
            "rotor_inertia_kg_m2": self.rotor_inertia_kg_m2,
            "thrust_coeff_n_s2": self.thrust_coeff_n_s2,
            "drag_coeff_n_m_s2": self.drag_coeff_n_m_s2,
            "rotor_speed_max_rad_s": self.rotor_speed_max_rad_s,
        }
        for k, v in pos.items():
            if not v > 0:
                raise ConfigError(f"vehicle {self.name}: {k} must be > 0, got {v}")
        if min(self.inertia_kg_m2) <= 0:
            raise ConfigError(f"vehicle {self.name}: inertia_kg_m2 must be > 0")
        if self.motor_tau_s < 0 or self.drag_area_m2 < 0:
            raise ConfigError(f"vehicle {self.name}: motor_tau_s, drag_area_m2 must be >= 0")
        if not 0 <= self.rotor_speed_min_rad_s < self.rotor_speed_max_rad_s:
            raise ConfigError(f"vehicle {self.name}: need 0 <= rotor_speed_min < max")
        if self.hover_rotor_speed_rad_s >= self.rotor_speed_max_rad_s:
            raise ConfigError(f"vehicle {self.name}: cannot hover below rotor_speed_max")

    # --- derived quantities -------------------------------------------------------------
    @property
    def ixx(self) -> float:
        return self.inertia_kg_m2[0]

    @property
    def iyy(self) -> float:
        return self.inertia_kg_m2[1]

    @property
    def izz(self) -> float:
        return self.inertia_kg_m2[2]

    @property
    def hover_thrust_n(self) -> float:
        return self.mass_kg * self.g_m_s2

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        return float(np.sqrt(self.hover_thrust_n / (4.0 * self.thrust_coeff_n_s2)))

    @property
    def max_thrust_n(self) -> float:
        return 4.0 * self.thrust_coeff_n_s2 * self.rotor_speed_max_rad_s**2

    @property
    def hover_throttle(self) -> float:
        """Normalised throttle at hover, thrust linear in throttle (MOT_THST_HOVER analogue)."""
        return self.hover_thrust_n / self.max_thrust_n

    def vector(self) -> np.ndarray:
        """Flat float64 parameter vector (18,) for compiled kernels; layout in :class:`PV`.
        A fresh copy each call (callers may keep it)."""
        return self._vector.copy()

    @functools.cached_property
    def _vector(self) -> np.ndarray:
        qdrag = 0.5 * self.air_density_kg_m3 * self.drag_area_m2 * np.asarray(self.drag_cd)
        return np.concatenate([
            [self.mass_kg, self.arm_m, *self.inertia_kg_m2, self.rotor_inertia_kg_m2,
             self.thrust_coeff_n_s2, self.drag_coeff_n_m_s2, self.g_m_s2],
            self.trans_drag_n_s_m, self.rot_friction_n_m_s, qdrag,
        ]).astype(float)

    def replace(self, **changes) -> "VehicleParams":
        return dataclasses.replace(self, **changes)


class PV:
    """Indices into :meth:`VehicleParams.vector` (the kernels' parameter layout)."""

    M, L, IX, IY, IZ, JR, B, D, G = range(9)
    KDT = slice(9, 12)
    KAF = slice(12, 15)
    QDRAG = slice(15, 18)   # 1/2 rho A C per world axis
    N = 18


def load_vehicle(name_or_path: str | Path) -> VehicleParams:
    """:func:`mavobs.config.load_vehicle` (the edge reads the TOML), kept here for its many
    callers; the loader is imported when this is called, never when this module is."""
    from mavobs.config import load_vehicle as load_at_edge

    return load_at_edge(name_or_path)


DEFAULT_VEHICLE = "ekbf_smc"
