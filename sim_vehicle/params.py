"""The emulator's parameter table (ArduCopter names where ArduCopter has the parameter).

Every parameter is a float on the wire (PARAM_VALUE.param_value), with an ArduPilot-style
``param_type`` (REAL32, or INT8/INT16/INT32 carried as a float value, as ArduPilot does).
A change takes effect live: listeners registered with :meth:`ParamTable.on_change` are called
after each accepted set (the plant re-reads the vehicle, the autopilot its gains).

Units follow ArduCopter where the name is ArduCopter's (``WPNAV_SPEED_UP`` cm/s,
``ANGLE_MAX`` centidegrees, ``GUID_TIMEOUT`` s); ``SIM_*`` vehicle parameters are SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model.params import VehicleParams
from mavobs.model.mixing import ARDUCOPTER_THST_EXPO, FRAME_CLASS_QUAD, LAYOUTS, layout

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32

#: GUID_OPTIONS bit 3 (value 8): "SetAttitudeTarget interprets Thrust As Thrust".
GUID_OPTIONS_THRUST_AS_THRUST = 1 << 3


@dataclass
class Param:
    name: str
    value: float
    ptype: int
    lo: float
    hi: float
    doc: str


class ParamError(ValueError):
    """A PARAM_SET the table refuses (unknown name, NaN, out of range)."""


class ParamTable:
    """Ordered parameters; index order is the PARAM_VALUE param_index order."""

    def __init__(self, params: list[Param]):
        self._p = {p.name: p for p in params}
        self._order = [p.name for p in params]
        self._index = {n: i for i, n in enumerate(self._order)}
        self._listeners: list[Callable[[str, float], None]] = []

    def __len__(self) -> int:
        return len(self._order)

    def __contains__(self, name: str) -> bool:
        return name in self._p

    def __getitem__(self, name: str) -> float:
        return self._p[name].value

    def names(self) -> list[str]:
        return list(self._order)

    def param(self, name: str) -> Param:
        return self._p[name]

    def index(self, name: str) -> int:
        return self._index[name]

    def by_index(self, i: int) -> Param:
        return self._p[self._order[i]]

    def on_change(self, fn: Callable[[str, float], None]) -> None:
        self._listeners.append(fn)

    def set(self, name: str, value: float, notify: bool = True) -> float:
        """Set ``name``; raises :class:`ParamError` naming the accepted range. Returns the
        stored value (integers as ArduPilot stores them: see below)."""
        if name not in self._p:
            raise ParamError(f"unknown parameter '{name}'")
        v = float(value)
        p = self._p[name]
        if not math.isfinite(v):
            raise ParamError(f"{name}: value must be finite, got {value!r}")
        if p.ptype != REAL32:
            # AP_Param::set_float for integer types: v + 0.01 (away from zero), then C's
            # truncation, so 3.7 -> 3 and 3.995 -> 4 (a float sent for an integer parameter
            # is usually an integer a hair off after a float round trip)
            v = float(math.trunc(v + math.copysign(0.01, v)))
        if not p.lo <= v <= p.hi:
            raise ParamError(f"{name}: {v:g} out of range [{p.lo:g}, {p.hi:g}]")
        old = p.value
        p.value = v
        if notify and v != old:
            try:
                for fn in self._listeners:
                    fn(name, v)
            except ValueError:
                p.value = old          # a listener refused (e.g. an impossible vehicle)
                for fn in self._listeners:
                    fn(name, old)
                raise
        return v


# vehicle parameter name -> (VehicleParams field, index into a tuple field or None, doc)
VEHICLE_PARAMS = {
    "SIM_MASS": ("mass_kg", None, "vehicle mass, kg"),
    "SIM_ARM_LEN": ("arm_m", None, "arm length l, m"),
    "SIM_IXX": ("inertia_kg_m2", 0, "inertia Ix, kg m^2"),
    "SIM_IYY": ("inertia_kg_m2", 1, "inertia Iy, kg m^2"),
    "SIM_IZZ": ("inertia_kg_m2", 2, "inertia Iz, kg m^2"),
    "SIM_JR": ("rotor_inertia_kg_m2", None, "rotor inertia Jr, kg m^2"),
    "SIM_THR_COEF": ("thrust_coeff_n_s2", None, "rotor thrust coefficient b, N s^2"),
    "SIM_DRG_COEF": ("drag_coeff_n_m_s2", None, "rotor drag coefficient d, N m s^2"),
    "SIM_KDT_X": ("trans_drag_n_s_m", 0, "linear translational drag Kdt x, N s/m"),
    "SIM_KDT_Y": ("trans_drag_n_s_m", 1, "linear translational drag Kdt y, N s/m"),
    "SIM_KDT_Z": ("trans_drag_n_s_m", 2, "linear translational drag Kdt z, N s/m"),
    "SIM_KAF_X": ("rot_friction_n_m_s", 0, "rotational friction Kaf x, N m s"),
    "SIM_KAF_Y": ("rot_friction_n_m_s", 1, "rotational friction Kaf y, N m s"),
    "SIM_KAF_Z": ("rot_friction_n_m_s", 2, "rotational friction Kaf z, N m s"),
    "SIM_DRAG_AREA": ("drag_area_m2", None, "quadratic drag area A, m^2"),
    "SIM_MOT_TAU": ("motor_tau_s", None, "motor lag time constant, s"),
    "SIM_WMAX": ("rotor_speed_max_rad_s", None, "maximum rotor speed, rad/s"),
}


def vehicle_from_params(base: VehicleParams, table: ParamTable) -> VehicleParams:
    """The vehicle ``base`` with every SIM_* physical parameter of ``table`` applied
    (validated by VehicleParams; a ConfigError/ValueError means the set is refused)."""
    fields: dict = {}
    for name, (field, idx, _) in VEHICLE_PARAMS.items():
        v = table[name]
        if idx is None:
            fields[field] = v
        else:
            cur = list(fields.get(field, getattr(base, field)))
            cur[idx] = v
            fields[field] = tuple(cur)
    return base.replace(**fields)


#: the flyable envelope a live SIM_* change must stay in (found by fuzzing: a valid but tiny
#: SIM_MASS or a huge SIM_THR_COEF / SIM_KDT_* drove the fixed-step plant to NaN)
MIN_HOVER_THROTTLE = 0.05       # = MOT_THST_HOVER's lower bound: at most 20:1 thrust to weight
MAX_DECAY_PER_STEP = 1.0        # drag and friction decay rate x physics step (RK4 is stable to 2.78)
#: control authority and gyroscopic coupling: about 12x / 20x beyond the most agile configured
#: vehicle (smfo2023: 835 rad/s^2 roll, ekbf_smc: Jr wmax / I = 2.8), not a stability proof
MAX_ANGULAR_ACCEL = 10_000.0    # rad/s^2 at full differential thrust / rotor drag
MAX_GYRO_RATIO = 50.0           # Jr wmax / min(I), 1/s


def check_simulable(v: VehicleParams, dt_s: float) -> None:
    """Refuse (ValueError, one clear line) a vehicle the fixed-step plant and 400 Hz loop cannot
    handle: thrust to weight over 1 / MIN_HOVER_THROTTLE, angular acceleration authority over
    MAX_ANGULAR_ACCEL, gyroscopic ratio over MAX_GYRO_RATIO, or a drag / friction time constant
    shorter than the physics step (decay rate K/m or K/I times dt above MAX_DECAY_PER_STEP),
    or a vehicle without a rotor layout (frame "none")."""
    if v.frame not in LAYOUTS:
        raise ValueError(f"frame '{v.frame}' has no rotor layout to fly: choose one of {', '.join(LAYOUTS)}")
    if v.hover_throttle < MIN_HOVER_THROTTLE:
        raise ValueError(f"vehicle hover throttle {v.hover_throttle:.4f} below {MIN_HOVER_THROTTLE} "
                         f"(thrust to weight over {1 / MIN_HOVER_THROTTLE:g}:1)")
    w2 = v.rotor_speed_max_rad_s ** 2
    alpha = max(v.arm_m * v.thrust_coeff_n_s2 * w2 / min(v.ixx, v.iyy), 2 * v.drag_coeff_n_m_s2 * w2 / v.izz)
    if alpha > MAX_ANGULAR_ACCEL:
        raise ValueError(f"angular acceleration authority {alpha:.3g} rad/s^2 above {MAX_ANGULAR_ACCEL:g} "
                         "(rotor coefficients too large for the inertia)")
    if v.rotor_inertia_kg_m2 * v.rotor_speed_max_rad_s / min(v.inertia_kg_m2) > MAX_GYRO_RATIO:
        raise ValueError(f"rotor inertia {v.rotor_inertia_kg_m2:g} kg m^2 too large for the body inertia "
                         f"(Jr wmax / I above {MAX_GYRO_RATIO:g})")
    for k in v.trans_drag_n_s_m:
        if k / v.mass_kg * dt_s > MAX_DECAY_PER_STEP:
            raise ValueError(f"translational drag {k:g} N s/m decays faster than the {dt_s * 1e3:g} ms physics step "
                             f"allows (max {MAX_DECAY_PER_STEP * v.mass_kg / dt_s:g})")
    for k, i in zip(v.rot_friction_n_m_s, v.inertia_kg_m2):
        if k / i * dt_s > MAX_DECAY_PER_STEP:
            raise ValueError(f"rotational friction {k:g} N m s decays faster than the {dt_s * 1e3:g} ms physics step "
                             f"allows (max {MAX_DECAY_PER_STEP * i / dt_s:g})")


def default_table(vehicle: VehicleParams, sysid: int = 1, noise: bool = True,
                  wind_speed: float = 0.0, wind_dir: float = 0.0, wind_turb: float = 0.0) -> ParamTable:
    """The default parameters for ``vehicle`` (MOT_THST_HOVER = its true hover throttle)."""
    n = 1.0 if noise else 0.0
    ft = layout(vehicle).frame_type       # ConfigError for a vehicle without a layout
    P = Param
    params = [
        P("SYSID_THISMAV", sysid, INT16, 1, 255, "MAVLink system id"),
        P("FORMAT_VERSION", 120, INT16, 0, 1000, "parameter format version (ArduCopter)"),
        P("SYSID_MYGCS", 255, INT16, 1, 255, "ground station system id"),
        # read-only (the range is the one value): the layout is the vehicle's ``frame``
        P("FRAME_CLASS", FRAME_CLASS_QUAD, INT8, FRAME_CLASS_QUAD, FRAME_CLASS_QUAD, "1: quad (read-only)"),
        P("FRAME_TYPE", ft, INT8, ft, ft,
          "read-only, the vehicle's frame (sim-vehicle --frame): 6 PLUSREV = the papers' '+' "
          "(frame plus), 1 X (frame x), 0 ArduPilot's '+' (frame plus_ardupilot)"),
        # motors
        P("MOT_THST_HOVER", vehicle.hover_throttle, REAL32, 0.05, 0.95,
          "normalised thrust (0..1 of max thrust) that hovers; default: the vehicle's true value"),
        P("MOT_SPIN_ARM", 0.10, REAL32, 0.0, 0.3, "actuator output when armed on the ground (0..1)"),
        P("MOT_PWM_MIN", 1000, INT16, 800, 1500, "PWM of a stopped motor, us"),
        P("MOT_PWM_MAX", 2000, INT16, 1500, 2200, "PWM of a motor at SIM_WMAX, us"),
        P("MOT_THST_EXPO", ARDUCOPTER_THST_EXPO, REAL32, 0.0, 1.0,
          "thrust curve of the motor outputs (ArduCopter's default 0.65): SERVO_OUTPUT_RAW PWM "
          "maps to rotor thrust by mavobs.model.mixing.thrust_fraction_from_actuator"),
        # guided
        P("GUID_OPTIONS", 0, INT32, 0, 65535,
          "bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, else a climb rate (0.5 holds)"),
        P("GUID_TIMEOUT", 3.0, REAL32, 0.1, 5.0,
          "s without setpoints before GUIDED levels and holds climb rate zero"),
        # attitude control
        P("ATC_ANGLE_BOOST", 1, INT8, 0, 1, "1: scale throttle by 1/cos(target tilt)"),
        P("ATC_ANG_RLL_P", 6.0, REAL32, 0.5, 20, "roll angle P, (rad/s)/rad"),
        P("ATC_ANG_PIT_P", 6.0, REAL32, 0.5, 20, "pitch angle P, (rad/s)/rad"),
        P("ATC_ANG_YAW_P", 4.5, REAL32, 0.5, 20, "yaw angle P, (rad/s)/rad"),
        P("ATC_RAT_RLL_P", 25.0, REAL32, 1, 200, "roll rate P, (rad/s^2)/(rad/s)"),
        P("ATC_RAT_PIT_P", 25.0, REAL32, 1, 200, "pitch rate P, (rad/s^2)/(rad/s)"),
        P("ATC_RAT_YAW_P", 10.0, REAL32, 1, 200, "yaw rate P, (rad/s^2)/(rad/s)"),
        P("ATC_RAT_RLL_I", 10.0, REAL32, 0, 200, "roll rate I, (rad/s^2)/rad"),
        P("ATC_RAT_PIT_I", 10.0, REAL32, 0, 200, "pitch rate I, (rad/s^2)/rad"),
        P("ATC_RAT_YAW_I", 2.0, REAL32, 0, 200, "yaw rate I, (rad/s^2)/rad"),
        P("ANGLE_MAX", 3000, INT16, 1000, 8000, "maximum lean angle of the position controller, cdeg"),
        # position control
        P("PSC_POSXY_P", 1.0, REAL32, 0, 10, "horizontal position P, 1/s"),
        P("PSC_VELXY_P", 2.0, REAL32, 0, 10, "horizontal velocity P, 1/s"),
        P("PSC_VELXY_I", 1.0, REAL32, 0, 10, "horizontal velocity I, 1/s^2"),
        P("PSC_POSZ_P", 1.0, REAL32, 0, 10, "vertical position P, 1/s"),
        P("PSC_VELZ_P", 5.0, REAL32, 0, 20, "vertical velocity P, 1/s"),
        P("PSC_VELZ_I", 1.0, REAL32, 0, 10, "vertical velocity I, throttle/m"),
        P("WPNAV_SPEED", 500, REAL32, 20, 2000, "horizontal speed limit, cm/s"),
        P("WPNAV_SPEED_UP", 250, REAL32, 10, 1000, "climb speed limit (and thrust 1.0 climb rate), cm/s"),
        P("WPNAV_SPEED_DN", 150, REAL32, 10, 500, "descent speed limit (and thrust 0.0 sink rate), cm/s"),
        P("LAND_SPEED", 50, REAL32, 30, 200, "final descent speed in LAND, cm/s"),
        P("RTL_ALT", 1500, REAL32, 200, 8000, "RTL altitude above home, cm"),
        P("DISARM_DELAY", 10, INT8, 0, 127, "s landed and idle before auto-disarm (0: never)"),
        P("FS_GCS_ENABLE", 0, INT8, 0, 2, "GCS failsafe: 0 off, 1 RTL, 2 LAND"),
        P("FS_GCS_TIMEOUT", 5.0, REAL32, 2, 120, "s without GCS heartbeat before the GCS failsafe"),
        # simulation: environment and sensors
        P("SIM_WIND_SPD", wind_speed, REAL32, 0, 50, "wind speed, m/s"),
        P("SIM_WIND_DIR", wind_dir, REAL32, 0, 360, "direction the wind blows FROM, deg"),
        P("SIM_WIND_TURB", wind_turb, REAL32, 0, 20, "turbulence standard deviation, m/s"),
        P("SIM_WIND_T", 2.0, REAL32, 0.05, 60, "turbulence correlation time, s"),
        P("SIM_GUST_FN", 0.0, REAL32, -100, 100, "live external force towards north, N"),
        P("SIM_GUST_FE", 0.0, REAL32, -100, 100, "live external force towards east, N"),
        P("SIM_GUST_FD", 0.0, REAL32, -100, 100, "live external force downwards (NED D, like --gust), N"),
        P("SIM_POS_RND", 0.01 * n, REAL32, 0, 10, "position noise standard deviation, m"),
        P("SIM_VEL_RND", 0.01 * n, REAL32, 0, 10, "velocity noise standard deviation, m/s"),
        P("SIM_ATT_RND", 0.1 * n, REAL32, 0, 10, "attitude noise standard deviation, deg"),
        P("SIM_GYR1_RND", 0.3 * n, REAL32, 0, 30, "gyro noise standard deviation, deg/s"),
        P("SIM_ACC1_RND", 0.05 * n, REAL32, 0, 10, "accelerometer noise standard deviation, m/s^2"),
    ]
    for name, (field, idx, doc) in VEHICLE_PARAMS.items():
        v = getattr(vehicle, field)
        if idx is not None:
            v = v[idx]
        hi = 1e6
        params.append(P(name, float(v), REAL32, 0.0, hi, doc))
    return ParamTable(params)
