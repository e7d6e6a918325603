"""What PX4 streams on each of its MAVLink instances, and how each message is built from the
truth + seeded sensors (values in NED / FRD through :mod:`sim_vehicle.wire`).

Stream sets (Hz), mavlink_main.cpp configure_streams_to_default():

- ``onboard`` (``mavlink start -m onboard``: SITL's offboard/API link, 14580 -> 14540, where
  MAVSDK and companions connect): ATTITUDE 100, ATTITUDE_QUATERNION 50, GLOBAL_POSITION_INT 50,
  HIGHRES_IMU 50, LOCAL_POSITION_NED 30, ALTITUDE 10, ATTITUDE_TARGET 10,
  POSITION_TARGET_LOCAL_NED 10, SERVO_OUTPUT_RAW 10, VFR_HUD 10, SYS_STATUS 5,
  EXTENDED_SYS_STATE 5, GPS_RAW_INT on each GPS sample (5 Hz on SIH), ESTIMATOR_STATUS 1,
  SYSTEM_TIME 1, HOME_POSITION 0.5, BATTERY_STATUS 0.5; HEARTBEAT 1.
- ``normal`` (SITL's ground-station link, 18570 -> 14550), as measured on the PX4 1.16 SIH
  fixture (px4-rc.mavlink raises the SITL rates): ATTITUDE, ATTITUDE_QUATERNION, ATTITUDE_TARGET,
  GLOBAL_POSITION_INT, LOCAL_POSITION_NED, POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW 50;
  GPS_RAW_INT 5; VFR_HUD 4; HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE, ALTITUDE,
  SCALED_PRESSURE 1; HOME_POSITION, BATTERY_STATUS, ESTIMATOR_STATUS 0.5.

MAV_CMD_SET_MESSAGE_INTERVAL changes one link's rate (param2 us; -1 off; 0 default).
Schedules are aligned to multiples of their interval from boot. Before EKF2 has a global
position (:mod:`.estimator`) there is no GLOBAL_POSITION_INT and no HOME_POSITION.
"""

from __future__ import annotations

import math

import numpy as np

from pymavlink.dialects.v20 import common as M

from mavobs.model import mixing
from sim_vehicle import kernel as K
from sim_vehicle import wire

EARTH_R = 6378137.0

ONBOARD = {
    "HEARTBEAT": 1.0, "ATTITUDE": 100.0, "ATTITUDE_QUATERNION": 50.0, "GLOBAL_POSITION_INT": 50.0,
    "HIGHRES_IMU": 50.0, "LOCAL_POSITION_NED": 30.0, "ALTITUDE": 10.0, "ATTITUDE_TARGET": 10.0,
    "POSITION_TARGET_LOCAL_NED": 10.0, "SERVO_OUTPUT_RAW": 10.0, "VFR_HUD": 10.0, "SYS_STATUS": 5.0,
    "EXTENDED_SYS_STATE": 5.0, "GPS_RAW_INT": 5.0, "ESTIMATOR_STATUS": 1.0, "SYSTEM_TIME": 1.0,
    "HOME_POSITION": 0.5, "BATTERY_STATUS": 0.5,
}
NORMAL = {
    "HEARTBEAT": 1.0, "ATTITUDE": 50.0, "ATTITUDE_QUATERNION": 50.0, "ATTITUDE_TARGET": 50.0,
    "GLOBAL_POSITION_INT": 50.0, "LOCAL_POSITION_NED": 50.0, "POSITION_TARGET_LOCAL_NED": 50.0,
    "SERVO_OUTPUT_RAW": 50.0, "GPS_RAW_INT": 5.0, "VFR_HUD": 4.0, "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0, "ALTITUDE": 1.0, "SCALED_PRESSURE": 1.0, "HOME_POSITION": 0.5,
    "BATTERY_STATUS": 0.5, "ESTIMATOR_STATUS": 0.5,
}
MODES = {"onboard": ONBOARD, "normal": NORMAL}
#: what can be streamed or requested (name -> message id)
ID = {n: getattr(M, "MAVLINK_MSG_ID_" + n) for n in
      set(ONBOARD) | set(NORMAL) | {"AUTOPILOT_VERSION", "HIGHRES_IMU", "SCALED_PRESSURE"}}
NAME = {v: k for k, v in ID.items()}
ONE_SHOT = {"AUTOPILOT_VERSION"}

# SYS_STATUS as the PX4 1.16 SIH fixture has it, ready to arm (present, enabled, health)
SENSORS_PRESENT = 0x0300402F
SENSORS_ENABLED = 0x0301402F
SENSORS_HEALTH = 0x1320C83F
GPS_BIT = M.MAV_SYS_STATUS_SENSOR_GPS
PREARM_BIT = M.MAV_SYS_STATUS_PREARM_CHECK

#: PX4 v1.16.0, FIRMWARE_VERSION_TYPE_OFFICIAL
FLIGHT_SW_VERSION = (1 << 24) | (16 << 16) | (0 << 8) | 255
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2)


class LinkStreams:
    """One MAVLink instance's schedule: message name -> interval (us) and next due time."""

    def __init__(self, mode: str):
        self.mode = mode
        self.defaults = {n: int(round(1e6 / hz)) for n, hz in MODES[mode].items()}
        self.interval = dict(self.defaults)
        self.next_us = {n: 0 for n in self.interval}

    def due(self, t_us: int) -> list[str]:
        out = []
        for n, iv in self.interval.items():
            if iv > 0 and t_us >= self.next_us[n]:
                out.append(n)
                self.next_us[n] = (t_us // iv + 1) * iv
        return out

    def next_due_us(self) -> int | None:
        ts = [self.next_us[n] for n, iv in self.interval.items() if iv > 0]
        return min(ts) if ts else None

    def set_interval(self, name: str, interval_us: int, t_us: int) -> None:
        """SET_MESSAGE_INTERVAL: -1 off, 0 the default, else at least 1 ms."""
        if interval_us == 0:
            iv = self.defaults.get(name, 0)
        elif interval_us < 0:
            iv = 0
        else:
            iv = max(1000, int(interval_us))
        self.interval[name] = iv
        if iv > 0:
            self.next_us[name] = (t_us // iv + 1) * iv

    def interval_of(self, name: str) -> int:
        iv = self.interval.get(name, 0)
        return iv if iv > 0 else -1


class Builder:
    """Builds messages from the vehicle (plant, sensors, commander, startup, origin)."""

    def __init__(self, veh):
        self.veh = veh
        self._cache = None

    def _r(self, t_us: int) -> dict:
        """Noisy readings of one instant (every message of an instant agrees)."""
        if self._cache is not None and self._cache[0] == t_us:
            return self._cache[1]
        v = self.veh
        x = v.plant.x
        s = v.sensors
        pos = wire.ned_from_nwu(s.position(x) - v.commander.origin_nwu)
        vel = wire.ned_from_nwu(s.velocity(x))
        rpy = wire.euler_ned_from_model(*s.attitude(x))
        pqr = s.gyro(wire.body_rates_frd_from_model(x[6:9], x[9:12]))
        acc = s.accel(np.array(wire.frd_from_flu(v.plant.specific_force_body_flu())))
        d = {"pos": pos, "vel": vel, "rpy": rpy, "pqr": pqr, "acc": acc}
        self._cache = (t_us, d)
        return d

    def available(self, name: str, t_us: int) -> bool:
        if name in ("GLOBAL_POSITION_INT", "HOME_POSITION"):
            return self.veh.startup.position_ok(t_us)
        return True

    def build(self, name: str, t_us: int):
        return getattr(self, "_" + name.lower())(t_us)

    def latlon(self, pos_ned):
        lat0, lon0, alt0 = self.veh.origin_lla
        lat = lat0 + math.degrees(pos_ned[0] / EARTH_R)
        lon = lon0 + math.degrees(pos_ned[1] / (EARTH_R * math.cos(math.radians(lat0))))
        return int(round(lat * 1e7)), int(round(lon * 1e7)), alt0 - pos_ned[2]

    # --- messages --------------------------------------------------------------------------
    def _heartbeat(self, t_us):
        c = self.veh.commander
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, c.base_mode(),
                                           c.custom_mode(), c.system_status(), 3)

    def _attitude(self, t_us):
        d = self._r(t_us)
        return M.MAVLink_attitude_message(t_us // 1000, *d["rpy"], *d["pqr"])

    def _attitude_quaternion(self, t_us):
        d = self._r(t_us)
        return M.MAVLink_attitude_quaternion_message(t_us // 1000, *wire.quat_from_euler_ned(*d["rpy"]),
                                                     *d["pqr"], [0.0, 0.0, 0.0, 0.0])

    def _local_position_ned(self, t_us):
        d = self._r(t_us)
        return M.MAVLink_local_position_ned_message(t_us // 1000, *d["pos"], *d["vel"])

    def _global_position_int(self, t_us):
        d = self._r(t_us)
        lat, lon, alt = self.latlon(d["pos"])
        home_d = wire.ned_from_nwu(self.veh.commander.home_nwu - self.veh.commander.origin_nwu)[2]
        rel_mm = int(round(-(d["pos"][2] - home_d) * 1000))
        vx, vy, vz = (int(max(-32767, min(32767, round(v * 100)))) for v in d["vel"])
        hdg = int(round(math.degrees(d["rpy"][2]) * 100)) % 36000
        return M.MAVLink_global_position_int_message(t_us // 1000, lat, lon, int(round(alt * 1000)),
                                                     rel_mm, vx, vy, vz, hdg)

    def _gps_raw_int(self, t_us):
        d = self._r(t_us)
        lat, lon, alt = self.latlon(d["pos"])
        gs = math.hypot(d["vel"][0], d["vel"][1])
        cog = int(round(math.degrees(math.atan2(d["vel"][1], d["vel"][0])) * 100)) % 36000
        fix = M.GPS_FIX_TYPE_3D_FIX if self.veh.startup.gps_fix(t_us) else M.GPS_FIX_TYPE_NO_FIX
        return M.MAVLink_gps_raw_int_message(t_us, fix, lat, lon, int(round(alt * 1000)), 70, 110,
                                             int(round(gs * 100)), cog, 10 if fix == 3 else 0,
                                             int(round(alt * 1000)), 900, 1780, 400, 0, 0)

    def _home_position(self, t_us):
        c = self.veh.commander
        hp = wire.ned_from_nwu(c.home_nwu - c.origin_nwu)
        lat, lon, alt = self.latlon(hp)
        q = wire.quat_from_euler_ned(0.0, 0.0, self._r(t_us)["rpy"][2])
        return M.MAVLink_home_position_message(lat, lon, int(round(alt * 1000)), *hp, list(q), 0.0, 0.0, 0.0,
                                               c.home_set_us)

    def _sys_status(self, t_us):
        v = self.veh
        health = SENSORS_HEALTH
        if not v.startup.gps_fix(t_us) or not v.startup.position_ok(t_us):
            health &= ~GPS_BIT
        if not v.commander.armed and v.commander.arm_failure(t_us) is not None:
            health &= ~PREARM_BIT
        enabled = SENSORS_ENABLED | (M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS if v.commander.armed else 0)
        return M.MAVLink_sys_status_message(SENSORS_PRESENT, enabled, health, 137, 16200, -100, 100,
                                            0, 0, 0, 0, 0, 0, 0, 0, 1)

    def _extended_sys_state(self, t_us):
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, self.veh.commander.landed_state())

    def _altitude(self, t_us):
        d = self._r(t_us)
        c = self.veh.commander
        amsl = self.veh.origin_lla[2] - d["pos"][2]
        home_d = wire.ned_from_nwu(c.home_nwu - c.origin_nwu)[2]
        agl = float(self.veh.plant.x[2] - c.ground_z)
        return M.MAVLink_altitude_message(t_us, amsl, amsl, -d["pos"][2], -(d["pos"][2] - home_d), agl, agl)

    def _attitude_target(self, t_us):
        p = self.veh.plant
        att = p.cst[K.S_OUT_ATT:K.S_OUT_ATT + 3]
        q = wire.quat_ned_frd_from_model(*att)
        rates = wire.frd_from_flu(p.cst[K.S_OUT_RATE:K.S_OUT_RATE + 3])
        return M.MAVLink_attitude_target_message(t_us // 1000, 0, list(q), *rates, float(p.cst[K.S_OUT_THR]))

    def _position_target_local_ned(self, t_us):
        c = self.veh.commander
        t = self.veh.plant.tgt
        nan = float("nan")
        if int(t[K.T_MODE]) == K.M_POSVEL:
            pos = wire.ned_from_nwu(t[K.T_POS:K.T_POS + 3] - c.origin_nwu)
            n, e, d = pos
            if t[K.T_POS_XY] < 0.5:
                n = e = nan
            if t[K.T_POS_Z] < 0.5:
                d = nan
            vel = wire.ned_from_nwu(t[K.T_VEL:K.T_VEL + 3])
            yaw = wire.euler_ned_from_model(0.0, 0.0, float(t[K.T_ATT + 2]))[2]
            return M.MAVLink_position_target_local_ned_message(t_us // 1000, M.MAV_FRAME_LOCAL_NED, 0, n, e, d,
                                                               *vel, 0.0, 0.0, 0.0, yaw, 0.0)
        return M.MAVLink_position_target_local_ned_message(t_us // 1000, M.MAV_FRAME_LOCAL_NED, 0x3F,
                                                           nan, nan, nan, nan, nan, nan, 0.0, 0.0, 0.0, nan, 0.0)

    def _highres_imu(self, t_us):
        d = self._r(t_us)
        alt = self.veh.origin_lla[2] - d["pos"][2]
        press = 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588
        return M.MAVLink_highres_imu_message(t_us, *d["acc"], *d["pqr"], 0.2, 0.0, 0.4, press, 0.0, alt, 25.0,
                                             0x1FFF, 0)

    def _scaled_pressure(self, t_us):
        d = self._r(t_us)
        alt = self.veh.origin_lla[2] - d["pos"][2]
        press = 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588
        return M.MAVLink_scaled_pressure_message(t_us // 1000, press, 0.0, 2500, 0)

    def _servo_output_raw(self, t_us):
        """PX4's actuator outputs of the four motors, 1000..2000 us (900 disarmed, as SIH's
        PWM_MAIN_DISn), from the rotor commands. Motor order as PX4 numbers a quad's motors,
        the same as ArduCopter's (quad X, SIH 10040: 1 front-right, 2 back-left, 3 front-left,
        4 back-right; quad +: 1 right, 2 left, 3 front, 4 back), i.e.
        :data:`mavobs.model.mixing.SERVO_TO_ROTOR`; PWM 1000 + 1000 u, u the output PX4's thrust
        model ``thrust = (1 - f) u + f u^2`` (THR_MDL_FAC f) gives the rotor's thrust fraction
        (w / w_max)^2: ArduPilot's MOT_THST_EXPO curve has that very form
        (:func:`mavobs.model.mixing.servo_pwm_from_rotor_speeds`)."""
        p = self.veh.plant
        if not self.veh.commander.armed:
            return M.MAVLink_servo_output_raw_message(t_us & 0xFFFFFFFF, 0, *([900] * 8), *([900] * 8))
        f = float(self.veh.params["THR_MDL_FAC"])
        pwm = [int(round(v)) for v in mixing.servo_pwm_from_rotor_speeds(p.rotor_commands(), p.vehicle, f)]
        return M.MAVLink_servo_output_raw_message(t_us & 0xFFFFFFFF, 0, *pwm, 900, 900, 900, 900, *([900] * 8))

    def _vfr_hud(self, t_us):
        d = self._r(t_us)
        hdg = int(round(math.degrees(d["rpy"][2]))) % 360
        thr = int(round(float(self.veh.plant.cst[K.S_OUT_THR]) * 100))
        return M.MAVLink_vfr_hud_message(0.0, math.hypot(d["vel"][0], d["vel"][1]), hdg, thr,
                                         self.veh.origin_lla[2] - d["pos"][2], -d["vel"][2])

    def _system_time(self, t_us):
        return M.MAVLink_system_time_message(self.veh.unix_time_us(t_us), t_us // 1000)

    def _battery_status(self, t_us):
        return M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767,
                                                [16200] + [65535] * 9, -100, 0, -1, 100, 0,
                                                M.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)

    def _estimator_status(self, t_us):
        ok = self.veh.startup.position_ok(t_us)
        flags = 1023 if ok else 0x7
        return M.MAVLink_estimator_status_message(t_us, flags, 0.05, 0.02, 0.03, 0.08, 0.0, float("nan"),
                                                  0.3, 0.3)

    def _autopilot_version(self, t_us):
        return M.MAVLink_autopilot_version_message(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0,
                                                   [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18)
