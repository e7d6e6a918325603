"""Which PX4 uORB topics of a ULog stand for which MAVLink message, across PX4 versions.

Replay turns a ULog into the MAVLink messages PX4's own ``mavlink`` module streams from the same
topics (src/modules/mavlink/streams/*.hpp), so that a ULog and a tlog go through one measurement
path (:mod:`mavobs.mavlink.measurement`):

==================== ======================================================================
MAVLink message      PX4 topic (fallback in older logs)
==================== ======================================================================
ATTITUDE             vehicle_attitude.q (roll, pitch, yaw: Z-Y-X Euler of FRD in NED), body
                     rates FRD from vehicle_angular_velocity.xyz (PX4 >= 1.11) interpolated
                     to the attitude's timestamp (the logger keeps only some samples);
                     older logs: vehicle_attitude.rollspeed/pitchspeed/yawspeed, or
                     control_state (q, roll_rate...) where vehicle_attitude is absent
LOCAL_POSITION_NED   vehicle_local_position x, y, z, vx, vy, vz (NED, m, m/s), only while
                     xy_valid and v_xy_valid (PX4 sends it only then)
GLOBAL_POSITION_INT  vehicle_global_position lat, lon, alt, vel_n/e/d, where a log has no
                     vehicle_local_position and the global one has velocities
HEARTBEAT            vehicle_status: arming_state (ARMED 2, ARMED_ERROR 3 in old logs) and
                     nav_state (mode names below)
EXTENDED_SYS_STATE   vehicle_land_detected.landed (1 on ground, 2 in air)
SERVO_OUTPUT_RAW     actuator_outputs instance 0, output[0..3] (PWM us); actuator_motors
                     control[0..3] (0..1) mapped to 1000..2000 us where actuator_outputs is absent
ATTITUDE_TARGET      vehicle_attitude_setpoint thrust: -thrust_body[2] (older logs: thrust)
PARAM_VALUE          THR_MDL_FAC from the log's parameters
ODOMETRY             reset_counter: the sum of vehicle_local_position's xy, z, vxy, vz and
                     heading reset counters and vehicle_attitude's quat_reset_counter
==================== ======================================================================

Time is the topic's ``timestamp`` (microseconds since boot); a message's ``time_boot_ms`` is
``timestamp // 1000``, as PX4's streams compute it.

Mode names follow ``mavobs.mavlink.requests.mode_name`` of the HEARTBEAT PX4 would send
(commander/px4_custom_mode.h ``get_px4_custom_mode``: nav_state -> main mode, AUTO sub mode), so
a ULog and the tlog of the same flight name the same modes. nav_state values from PX4's
msg/VehicleStatus.msg; 6 was AUTO_RCRECOVER before PX4 1.14 and POSITION_SLOW since.
"""

from __future__ import annotations

#: vehicle_status.nav_state -> the mode name (as mode_name() names PX4's HEARTBEAT custom_mode)
NAV_STATE_NAMES = {
    0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO.MISSION", 4: "AUTO.LOITER", 5: "AUTO.RTL",
    6: "nav_state 6 (POSITION_SLOW; AUTO_RCRECOVER before PX4 1.14)", 7: "AUTO.RTGS",
    8: "AUTO.LANDENGFAIL", 9: "AUTO.LANDGPSFAIL", 10: "ACRO", 12: "AUTO.LAND (DESCEND)",
    13: "MANUAL (TERMINATION)", 14: "OFFBOARD", 15: "STABILIZED", 16: "RATTITUDE",
    17: "AUTO.TAKEOFF", 18: "AUTO.LAND", 19: "AUTO.FOLLOW_TARGET", 20: "AUTO.PRECLAND",
    21: "ORBIT", 22: "AUTO.VTOL_TAKEOFF",
}
#: nav_state -> (main mode, sub mode) of px4_custom_mode, as PX4 puts it in HEARTBEAT.custom_mode
NAV_STATE_CUSTOM = {
    0: (1, 0), 1: (2, 0), 2: (3, 0), 3: (4, 4), 4: (4, 3), 5: (4, 5), 10: (5, 0), 12: (4, 6),
    13: (1, 0), 14: (6, 0), 15: (7, 0), 16: (8, 0), 17: (4, 2), 18: (4, 6), 19: (4, 8),
    20: (4, 9),
}
#: vehicle_status.arming_state values that are armed (ARMED; ARMED_ERROR in PX4 < 1.13)
ARMED_STATES = (2, 3)


def nav_state_name(nav_state: int) -> str:
    return NAV_STATE_NAMES.get(int(nav_state), f"nav_state {int(nav_state)}")


def custom_mode(nav_state: int) -> int:
    """HEARTBEAT.custom_mode PX4 sends in ``nav_state`` (main << 16 | sub << 24); 0 unknown."""
    main, sub = NAV_STATE_CUSTOM.get(int(nav_state), (0, 0))
    return (main << 16) | (sub << 24)


#: every topic replay may read (pyulog parses only these: the rest of the log is skipped)
TOPICS = ("vehicle_attitude", "vehicle_angular_velocity", "control_state", "vehicle_local_position",
          "vehicle_global_position", "vehicle_status", "vehicle_land_detected", "actuator_outputs",
          "actuator_motors", "vehicle_attitude_setpoint")

#: vehicle_local_position's reset counters and the deltas PX4 reports with them
LPOS_RESETS = (("xy_reset_counter", "xy", ("delta_xy[0]", "delta_xy[1]"), "m"),
               ("z_reset_counter", "z", ("delta_z",), "m"),
               ("vxy_reset_counter", "vxy", ("delta_vxy[0]", "delta_vxy[1]"), "m/s"),
               ("vz_reset_counter", "vz", ("delta_vz",), "m/s"),
               ("heading_reset_counter", "heading", ("delta_heading",), "rad"))
