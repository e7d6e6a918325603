"""PX4's parameters that this vehicle honours, with PX4's names, units, defaults and types, and
the PARAM protocol as PX4 speaks it: an INT32 parameter travels *bytewise* in
PARAM_VALUE.param_value / PARAM_SET.param_value (its four bytes reinterpreted as a float32,
MAVLink's MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, which MAVSDK and QGroundControl use
with PX4), a FLOAT one as its value. Reuses :class:`sim_vehicle.params.ParamTable` for the
ordered, range-checked, live store.

Defaults are PX4 1.16's (src/modules/*/module.yaml, *_params.c) unless said otherwise;
MPC_THR_HOVER defaults to the vehicle's true hover thrust (the real SIH quad's is about 0.49;
the papers' vehicles hover lower), as MOT_THST_HOVER does in the ArduCopter personality.
"""

from __future__ import annotations

import struct

from sim_vehicle.params import INT32, REAL32, Param, ParamError, ParamTable

__all__ = ["ParamError", "default_table", "to_wire", "from_wire", "INT32", "REAL32"]


#: SYS_AUTOSTART per layout: SIH quad X (10040) for the X, the generic quad + (5001) for both "+"
#: layouts (CA_ROTORn_KM tells their spin apart)
AUTOSTART = {"x": 10040, "plus": 5001, "plus_ardupilot": 5001}


def geometry(vehicle) -> list[Param]:
    """PX4's control-allocation geometry of the vehicle (read-only here: the plant is fixed):
    CA_AIRFRAME 0 (multirotor), CA_ROTOR_COUNT 4, and per PX4 motor n+1 (the ArduPilot motor order
    of :mod:`mavobs.model.mixing`, which is PX4's) its position CA_ROTORn_PX forward / PY right (m)
    and moment coefficient CA_ROTORn_KM = d / b (m), positive for a counter-clockwise rotor."""
    import math

    from mavobs.model.mixing import layout

    lay = layout(vehicle)
    km = vehicle.drag_coeff_n_m_s2 / vehicle.thrust_coeff_n_s2
    out = [Param("CA_AIRFRAME", 0, INT32, 0, 0, "airframe: 0 multirotor (read-only)"),
           Param("CA_ROTOR_COUNT", 4, INT32, 4, 4, "number of rotors (read-only)")]
    for n, (ang, yaw) in enumerate(lay.motors):
        px = round(vehicle.arm_m * math.cos(math.radians(ang)), 6)
        py = round(vehicle.arm_m * math.sin(math.radians(ang)), 6)
        k = round(km if yaw > 0 else -km, 7)
        e = 1e-6      # a float32 round trip of the value is still the value
        out += [Param(f"CA_ROTOR{n}_PX", px, REAL32, px - e, px + e, f"motor {n + 1} position forward, m (read-only)"),
                Param(f"CA_ROTOR{n}_PY", py, REAL32, py - e, py + e, f"motor {n + 1} position right, m (read-only)"),
                Param(f"CA_ROTOR{n}_KM", k, REAL32, k - e, k + e,
                      f"motor {n + 1} moment coefficient, m; > 0 counter-clockwise (read-only)")]
    return out


def default_table(hover_thrust: float, sysid: int = 1, vehicle=None) -> ParamTable:
    """The table, in PARAM_VALUE index order. ``hover_thrust``: the vehicle's true hover thrust,
    normalised 0..1 (MPC_THR_HOVER's default); ``vehicle``: adds its geometry (:func:`geometry`)."""
    P = Param
    frame = getattr(vehicle, "frame", "x")
    return ParamTable([
        P("COM_OF_LOSS_T", 1.0, REAL32, 0.0, 60.0,
          "offboard loss timeout, s: no setpoint for this long -> offboard signal lost"),
        P("COM_OBL_RC_ACT", 0, INT32, 0, 7,
          "offboard loss action: 0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm"),
        P("COM_DISARM_LAND", 2.0, REAL32, -1.0, 20.0, "disarm this long after landing is detected, s (< 0: never)"),
        P("COM_DISARM_PRFLT", 10.0, REAL32, -1.0, 20.0,
          "disarm this long after arming if no takeoff happened, s (< 0: never)"),
        P("COM_ARM_WO_GPS", 0, INT32, 0, 2, "arming without GPS: 0 refused"),
        P("COM_SPOOLUP_TIME", 1.0, REAL32, 0.0, 5.0, "motor spool-up after arming before a takeoff climbs, s"),
        P("NAV_DLL_ACT", 0, INT32, 0, 6, "GCS connection loss action (0: none)"),
        P("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.0, 1000.0, "default takeoff altitude above home, m"),
        P("MPC_THR_HOVER", round(float(hover_thrust), 4), REAL32, 0.1, 0.8, "hover thrust, normalised 0..1"),
        P("MPC_TKO_SPEED", 1.5, REAL32, 0.1, 5.0, "takeoff climb rate, m/s"),
        P("NAV_MC_ALT_RAD", 0.8, REAL32, 0.05, 200.0, "altitude acceptance radius of a takeoff (multicopter), m"),
        P("MPC_LAND_SPEED", 0.7, REAL32, 0.2, 3.0, "landing descent rate, m/s"),
        P("MPC_Z_VEL_MAX_UP", 3.0, REAL32, 0.5, 8.0, "maximum climb rate, m/s"),
        P("MPC_Z_VEL_MAX_DN", 1.5, REAL32, 0.5, 4.0, "maximum descent rate, m/s"),
        P("MPC_XY_VEL_MAX", 12.0, REAL32, 0.0, 20.0, "maximum horizontal speed, m/s"),
        P("MPC_XY_CRUISE", 5.0, REAL32, 3.0, 20.0, "horizontal cruise speed in the auto modes, m/s"),
        P("MPC_TILTMAX_AIR", 45.0, REAL32, 20.0, 89.0, "maximum tilt in air, deg"),
        P("RTL_RETURN_ALT", 60.0, REAL32, 0.0, 150.0, "return altitude above home, m"),
        P("THR_MDL_FAC", 0.0, REAL32, 0.0, 1.0,
          "thrust model factor: thrust = (1 - f) u + f u^2 of the motor output u (0: linear)"),
        P("MAV_SYS_ID", sysid, INT32, 1, 250, "MAVLink system id (takes effect after a restart)"),
        P("MAV_TYPE", 2, INT32, 0, 22, "MAV_TYPE in HEARTBEAT (2: quadrotor)"),
        P("SYS_AUTOSTART", AUTOSTART.get(frame, 10040), INT32, 0, 9999999,
          "airframe (10040 sihsim_quadx, 5001 quad +)"),
    ] + (geometry(vehicle) if vehicle is not None else []))


def to_wire(p: Param) -> float:
    """The param_value PX4 sends: a FLOAT as itself, an INT32 bytewise."""
    if p.ptype == INT32:
        return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
    return float(p.value)


def from_wire(p: Param, value: float, ptype: int) -> float:
    """A PARAM_SET's param_value as PX4 reads it (MavlinkParametersManager: the bytes of the
    union as the *stored* type): an INT32 parameter's four bytes are an int32 whatever type the
    sender named; a FLOAT one's a float."""
    if p.ptype == INT32:
        return float(struct.unpack("<i", struct.pack("<f", float(value)))[0])
    return float(value)
