"""PX4's flight modes as HEARTBEAT.custom_mode carries them (px4_custom_mode.h): the main mode
in bits 16..23, the sub mode in bits 24..31 (``custom_mode = main << 16 | sub << 24``), and the
base_mode flags PX4 sets for each (get_mavlink_mode_state in mavlink_messages.cpp; measured on
PX4 1.16 SITL: 0x1d in AUTO disarmed, 0x9d armed, 0x91 in OFFBOARD armed).

Only the modes this vehicle flies are named in :data:`MODELLED`; the others decode (for a
clear refusal) but are not flown.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

# main modes (PX4_CUSTOM_MAIN_MODE_*)
MAIN_MANUAL = 1
MAIN_ALTCTL = 2
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_ACRO = 5
MAIN_OFFBOARD = 6
MAIN_STABILIZED = 7
# AUTO sub modes (PX4_CUSTOM_SUB_MODE_AUTO_*)
SUB_READY = 1
SUB_TAKEOFF = 2
SUB_LOITER = 3
SUB_MISSION = 4
SUB_RTL = 5
SUB_LAND = 6

#: the modes flown here, as (main, sub) -> name (PX4's names as QGroundControl shows them)
POSCTL = (MAIN_POSCTL, 0)
ALTCTL = (MAIN_ALTCTL, 0)
TAKEOFF = (MAIN_AUTO, SUB_TAKEOFF)
LOITER = (MAIN_AUTO, SUB_LOITER)          # "Hold"
RTL = (MAIN_AUTO, SUB_RTL)
LAND = (MAIN_AUTO, SUB_LAND)
OFFBOARD = (MAIN_OFFBOARD, 0)
MODELLED = {POSCTL: "Position", ALTCTL: "Altitude", TAKEOFF: "Takeoff", LOITER: "Hold",
            RTL: "Return", LAND: "Land", OFFBOARD: "Offboard"}
#: PX4 modes that exist but are not flown here (no RC, no mission)
NOT_MODELLED = {(MAIN_MANUAL, 0): "Manual", (MAIN_ACRO, 0): "Acro", (MAIN_STABILIZED, 0): "Stabilized",
                (MAIN_AUTO, SUB_MISSION): "Mission", (MAIN_AUTO, SUB_READY): "Auto ready"}
#: modes PX4 arms in here (modeCheck: Takeoff, Land and Return prevent arming)
ARMABLE = {POSCTL, ALTCTL, LOITER, OFFBOARD}


def encode(mode: tuple[int, int]) -> int:
    """(main, sub) -> HEARTBEAT.custom_mode."""
    main, sub = mode
    return (main << 16) | (sub << 24)


def decode(custom_mode: int) -> tuple[int, int]:
    """HEARTBEAT.custom_mode (or DO_SET_MODE param2/param3 packed alike) -> (main, sub)."""
    c = int(custom_mode) & 0xFFFFFFFF
    return (c >> 16) & 0xFF, (c >> 24) & 0xFF


def from_set_mode(main: float, sub: float) -> tuple[int, int]:
    """MAV_CMD_DO_SET_MODE's param2 (main) and param3 (sub) as Commander reads them; a main mode
    AUTO without a sub mode is Hold (Commander: AUTO with sub 0 -> AUTO_LOITER is what QGC asks
    with "Hold"), other main modes ignore the sub mode except POSCTL's."""
    m = int(main)
    s = int(sub) if sub == sub else 0           # NaN -> 0
    if m == MAIN_AUTO and s == 0:
        s = SUB_LOITER
    if m not in (MAIN_AUTO, MAIN_POSCTL):
        s = 0
    return m, s


def name(mode: tuple[int, int]) -> str:
    return MODELLED.get(mode) or NOT_MODELLED.get(mode) or f"mode {mode[0]}.{mode[1]}"


def base_mode(mode: tuple[int, int], armed: bool, offboard_seen: bool = True) -> int:
    """HEARTBEAT.base_mode (streams/HEARTBEAT.hpp, from vehicle_control_mode): CUSTOM_MODE_ENABLED
    always; STABILIZE; GUIDED and AUTO in the AUTO modes only; MANUAL_INPUT in Position and
    Altitude (PX4 SITL in the offboard-loss Position fallback: 0xd1); OFFBOARD has STABILIZE only
    (measured 0x91 armed), and not even that before any offboard setpoint arrived (its control
    flags come from the last offboard_control_mode: PX4 SITL disarmed in OFFBOARD without one
    sends 0x01); SAFETY_ARMED when armed."""
    F = mavlink
    b = F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode != OFFBOARD or offboard_seen:
        b |= F.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode[0] == MAIN_AUTO:
        b |= F.MAV_MODE_FLAG_AUTO_ENABLED | F.MAV_MODE_FLAG_GUIDED_ENABLED
    elif mode in (POSCTL, ALTCTL):
        b |= F.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if armed:
        b |= F.MAV_MODE_FLAG_SAFETY_ARMED
    return b
