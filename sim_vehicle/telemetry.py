"""What is streamed at which interval, and how each message is built from the truth + sensors.

Streams as ArduCopter groups them (GCS_MAVLink_Copter.cpp STREAM_*_msgs), so that
REQUEST_DATA_STREAM sets the interval of every message of a group, overriding earlier
MAV_CMD_SET_MESSAGE_INTERVAL values for those messages, as ArduPilot does. Divergences, on
purpose: ATTITUDE_QUATERNION and ATTITUDE_TARGET ride in EXTRA1 with ATTITUDE, HIGHRES_IMU in
RAW_SENSORS (ArduCopter streams them only on SET_MESSAGE_INTERVAL).

By default every group streams at ``default_hz`` (4 Hz, what ArduCopter does once a ground
station asks); ``default_hz = 0`` behaves like a real ArduCopter: HEARTBEAT only until asked.
Intervals are integer microseconds of simulated time; message schedules are aligned to
multiples of their interval from boot, so messages of commensurate rates share frames.

Order within a frame (``order``): ``ardupilot4`` as ArduCopter 4.x sends a cycle:
GCS_MAVLINK::update_send sends a bucket's messages lowest ap_message first
(bucket_message_ids_to_send.first_set(), GCS.h's enum: MSG_ATTITUDE 3 ... MSG_LOCATION 5
(GLOBAL_POSITION_INT) ... MSG_SERVO_OUTPUT_RAW 12 ... MSG_LOCAL_POSITION 56 ...
MSG_ATTITUDE_TARGET 92), so ATTITUDE comes *before* the positions of its time_boot_ms (the
real 4.7 SITL fixture: all 1108 cycles); ``position-first``: sim_vehicle's old order, ATTITUDE last
of its frame (the default is ``ardupilot4``: sim_vehicle/defaults.py). ``cycle_jitter_ms`` > 0: each message after the first of a frame is stamped
up to that many ms later than the one before it (seeded, non-decreasing, at most that much
after the first in all), as ArduPilot stamps each message with millis() when it sends it while
the values are the cycle's; the values stay the frame's.

All values leave in MAVLink's NED / FRD through :mod:`sim_vehicle.wire` (the emulator's own
conversions, independent of the companion's :mod:`mavobs.mavlink.frames`).
"""

from __future__ import annotations

import math
import random

import numpy as np

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model import mixing
from sim_vehicle import kernel as K
from sim_vehicle import wire

M = mavlink
ID = {
    "HEARTBEAT": M.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": M.MAVLINK_MSG_ID_SYS_STATUS,
    "SYSTEM_TIME": M.MAVLINK_MSG_ID_SYSTEM_TIME,
    "GPS_RAW_INT": M.MAVLINK_MSG_ID_GPS_RAW_INT,
    "RAW_IMU": M.MAVLINK_MSG_ID_RAW_IMU,
    "SCALED_IMU": M.MAVLINK_MSG_ID_SCALED_IMU,
    "SCALED_PRESSURE": M.MAVLINK_MSG_ID_SCALED_PRESSURE,
    "HIGHRES_IMU": M.MAVLINK_MSG_ID_HIGHRES_IMU,
    "ATTITUDE": M.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "SERVO_OUTPUT_RAW": M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
    "RC_CHANNELS": M.MAVLINK_MSG_ID_RC_CHANNELS,
    "ATTITUDE_TARGET": M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    "SIMSTATE": M.MAVLINK_MSG_ID_SIMSTATE,
    "VFR_HUD": M.MAVLINK_MSG_ID_VFR_HUD,
    "EXTENDED_SYS_STATE": M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "HOME_POSITION": M.MAVLINK_MSG_ID_HOME_POSITION,
    "GPS_GLOBAL_ORIGIN": M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
    "AUTOPILOT_VERSION": M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    "EKF_STATUS_REPORT": M.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
}
NAME = {v: k for k, v in ID.items()}

STREAMS = {
    M.MAV_DATA_STREAM_RAW_SENSORS: ("RAW_IMU", "SCALED_IMU", "SCALED_PRESSURE", "HIGHRES_IMU"),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE"),
    M.MAV_DATA_STREAM_RC_CHANNELS: ("SERVO_OUTPUT_RAW", "RC_CHANNELS"),
    M.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    M.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "SIMSTATE", "ATTITUDE_QUATERNION", "ATTITUDE_TARGET"),
    M.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    M.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME", "EKF_STATUS_REPORT"),
}
STREAMABLE = {n for g in STREAMS.values() for n in g} | {"HEARTBEAT"}
ONE_SHOT = {"HOME_POSITION", "GPS_GLOBAL_ORIGIN", "AUTOPILOT_VERSION"}
MIN_INTERVAL_US = 1000   # up to 1 kHz (>= 200 Hz required); ArduPilot's floor is 1 ms too
MAX_INTERVAL_US = 60_000_000   # GCS_MAVLINK::set_message_interval caps at 60 s

EARTH_R = 6378137.0

#: ArduPilot's ap_message number of each message (libraries/GCS_MAVLink/GCS.h): the order of a
#: 4.x cycle; GPS_RAW_INT is MSG_GPS_RAW. HEARTBEAT (MSG_HEARTBEAT 0) is no stream message:
#: Copter's 1 Hz task pushes it (gcs_send_heartbeat) and a later update_send sends it, so here
#: it leaves after the stream messages of its instant (a disarm is then told by the frame's
#: EXTENDED_SYS_STATE before its HEARTBEAT)
AP_MESSAGE = {
    "HEARTBEAT": 1000, "ATTITUDE": 3, "ATTITUDE_QUATERNION": 4, "GLOBAL_POSITION_INT": 5,
    "VFR_HUD": 6, "SYS_STATUS": 7, "SERVO_OUTPUT_RAW": 12, "RC_CHANNELS": 13, "RAW_IMU": 15,
    "SCALED_IMU": 16, "SCALED_PRESSURE": 19, "GPS_RAW_INT": 22, "SYSTEM_TIME": 26,
    "SIMSTATE": 33, "EKF_STATUS_REPORT": 50, "LOCAL_POSITION_NED": 56, "EXTENDED_SYS_STATE": 72, "ATTITUDE_TARGET": 92,
    "HIGHRES_IMU": 96,
}
ORDERS = ("ardupilot4", "position-first")
#: messages ArduPilot sends only from a stage of its EKF warm-up (sim_vehicle.ekf): the origin
#: (home set), a horizontal position (GCS_MAVLINK::send_local_position: 4.7 SITL sent none before
#: "EKF3 IMU0 is using GPS", 22 s after the origin), EKF3 running (NavEKF3::send_status_report)
NEED_ORIGIN = frozenset({"HOME_POSITION", "GPS_GLOBAL_ORIGIN"})
NEED_POSITION = frozenset({"LOCAL_POSITION_NED"})
NEED_EKF = frozenset({"EKF_STATUS_REPORT"})


def _i16(v: float) -> int:
    """Round and saturate to int16 (NaN -> 0)."""
    if v != v:
        return 0
    return int(round(max(-32767.0, min(32767.0, v))))


class Telemetry:
    """Message intervals and builders. ``veh`` is the :class:`sim_vehicle.simulator.Simulator`
    (plant, sensors, autopilot, params, home)."""

    def __init__(self, veh, default_hz: float = 4.0, order: str = "ardupilot4",
                 cycle_jitter_ms: float = 0.0, seed: int = 0):
        if order not in ORDERS:
            raise ValueError(f"message order '{order}': choose {' or '.join(ORDERS)}")
        if not (math.isfinite(cycle_jitter_ms) and 0 <= cycle_jitter_ms <= 50):
            raise ValueError(f"cycle jitter must be 0..50 ms, got {cycle_jitter_ms}")
        self.order = order
        self.cycle_jitter_ms = int(cycle_jitter_ms)
        self._jit = random.Random(f"cycle-jitter/{seed}")   # its own stream: noise unchanged
        self.veh = veh
        self.interval_us: dict[str, int] = {"HEARTBEAT": 1_000_000}
        self.default_hz = default_hz
        if default_hz > 0:
            for names in STREAMS.values():
                for n in names:
                    self.interval_us[n] = int(round(1e6 / default_hz))
        self.next_us: dict[str, int] = {n: 0 for n in self.interval_us}
        self.sent = 0

    # --- intervals -------------------------------------------------------------------------
    def set_interval(self, name: str, interval_us: int, t_us: int) -> None:
        """interval_us > 0: period; 0: off."""
        if interval_us <= 0:
            self.interval_us.pop(name, None)
            self.next_us.pop(name, None)
            return
        iv = min(max(int(interval_us), MIN_INTERVAL_US), MAX_INTERVAL_US)
        self.interval_us[name] = iv
        self.next_us[name] = (t_us // iv + 1) * iv

    def default_interval_us(self, name: str) -> int:
        if name == "HEARTBEAT":
            return 1_000_000
        return int(round(1e6 / self.default_hz)) if self.default_hz > 0 else 0

    def handle_set_message_interval(self, msgid: float, interval: float, t_us: int) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL as GCS_MAVLINK::set_message_interval: param2 is cast
        to int32 us; -1 stops the message, 0 restores its default rate (none: stopped), any
        other value below 1 ms (other negatives too) is 1 ms, above 60 s is 60 s. Divergence:
        intervals keep microsecond resolution (ArduPilot rounds down to whole ms)."""
        if not (math.isfinite(msgid) and math.isfinite(interval)):
            return M.MAV_RESULT_DENIED
        name = NAME.get(int(msgid))
        if name is None or name not in STREAMABLE:
            # ArduPilot: an id it has no message for fails (set_mavlink_message_id_interval)
            return M.MAV_RESULT_FAILED if name is None else M.MAV_RESULT_DENIED
        iv = int(max(-2.0 ** 31, min(interval, 2.0 ** 31 - 1)))   # C's (int32_t) cast, saturated
        if iv == -1:
            self.set_interval(name, 0, t_us)
        elif iv == 0:
            self.set_interval(name, self.default_interval_us(name), t_us)
        else:
            self.set_interval(name, min(max(iv, MIN_INTERVAL_US), MAX_INTERVAL_US), t_us)
        return M.MAV_RESULT_ACCEPTED

    def handle_request_data_stream(self, stream_id: int, rate_hz: int, start: int, t_us: int) -> None:
        ids = list(STREAMS) if stream_id == M.MAV_DATA_STREAM_ALL else [stream_id]
        for sid in ids:
            for n in STREAMS.get(sid, ()):
                if not start or rate_hz <= 0:
                    self.set_interval(n, 0, t_us)
                else:
                    self.set_interval(n, int(round(1e6 / min(rate_hz, 400))), t_us)

    def interval_of(self, msgid: int) -> int:
        """For MESSAGE_INTERVAL replies: us, -1 off, 0 unknown message."""
        name = NAME.get(int(msgid))
        if name is None:
            return 0
        return self.interval_us.get(name, -1)

    # --- scheduling ------------------------------------------------------------------------
    def next_due_us(self) -> int | None:
        return min(self.next_us.values()) if self.next_us else None

    def due(self, t_us: int) -> list[str]:
        out = []
        for n, nx in self.next_us.items():
            if nx <= t_us:
                out.append(n)
                iv = self.interval_us[n]
                nx += iv
                if nx <= t_us:
                    nx = (t_us // iv + 1) * iv
                self.next_us[n] = nx
        if self.order == "ardupilot4":
            if len(out) > 1:
                out.sort(key=AP_MESSAGE.__getitem__)   # ATTITUDE before the positions
        elif "ATTITUDE" in out and out[-1] != "ATTITUDE":
            out.remove("ATTITUDE")
            out.append("ATTITUDE")     # position-first: a frame's other messages precede its trigger
        return out

    def stamp_offsets_ms(self, n: int) -> list[int]:
        """ms added to the time_boot_ms of each of a frame's ``n`` messages (cycle_jitter_ms):
        0 for the first, then non-decreasing, at most cycle_jitter_ms."""
        j = self.cycle_jitter_ms
        if j <= 0 or n <= 1:
            return [0] * n
        cuts = sorted(self._jit.randint(0, j) for _ in range(n - 1))
        return [0, *cuts]

    def available(self, name: str, t_us: int) -> bool:
        """Whether the autopilot has ``name`` to send at t: send_home_position and the origin's
        sender return without sending before the EKF has an origin, send_local_position before
        it has a horizontal position, the EKF report before EKF3 has started (try_send_message
        still counts them sent)."""
        ekf = self.veh.ekf
        if name in NEED_ORIGIN:
            return ekf.has_origin(t_us)
        if name in NEED_POSITION:
            return ekf.position_ok(t_us)
        return name not in NEED_EKF or ekf.started(t_us)

    # --- builders --------------------------------------------------------------------------
    def build(self, name: str, t_us: int):
        return getattr(self, "_" + name.lower())(t_us)

    def _ned(self, t_us):
        """Cached noisy NED readings for one frame (all messages of a frame agree)."""
        c = getattr(self, "_cache", None)
        if c is not None and c[0] == t_us:
            return c[1]
        v = self.veh
        x = v.plant.x
        s = v.sensors
        gps = wire.ned_from_nwu(s.position(x))
        vel = wire.ned_from_nwu(s.velocity(x))
        att_model = s.attitude(x)
        rpy = wire.euler_ned_from_model(*att_model)
        ekf = v.ekf
        pos = gps
        if ekf.offset:                  # after a reset: the estimate's frame (sim_vehicle.ekf)
            pos = ekf.estimate_pos_ned(gps)
            rpy = (rpy[0], rpy[1], ekf.estimate_yaw_ned(rpy[2]))
        pqr = s.gyro(wire.body_rates_frd_from_model(x[6:9], x[9:12]))
        acc = s.accel(np.array(wire.frd_from_flu(v.plant.specific_force_body_flu())))
        d = {"pos": pos, "gps": gps, "vel": vel, "rpy": rpy, "pqr": pqr, "acc": acc}
        self._cache = (t_us, d)
        return d

    def latlon(self, pos_ned):
        lat0, lon0, alt0 = self.veh.home
        lat = lat0 + math.degrees(pos_ned[0] / EARTH_R)
        lon = lon0 + math.degrees(pos_ned[1] / (EARTH_R * math.cos(math.radians(lat0))))
        return int(round(lat * 1e7)), int(round(lon * 1e7)), alt0 - pos_ned[2]

    def _heartbeat(self, t_us):
        ap = self.veh.ap
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           ap.base_mode(), ap.mode, ap.system_status(), 3)

    def _attitude(self, t_us):
        d = self._ned(t_us)
        r, p, y = d["rpy"]
        return M.MAVLink_attitude_message(t_us // 1000, r, p, y, *d["pqr"])

    def _attitude_quaternion(self, t_us):
        d = self._ned(t_us)
        q = wire.quat_from_euler_ned(*d["rpy"])
        return M.MAVLink_attitude_quaternion_message(t_us // 1000, *q, *d["pqr"], [0.0, 0.0, 0.0, 0.0])

    def _local_position_ned(self, t_us):
        d = self._ned(t_us)
        return M.MAVLink_local_position_ned_message(t_us // 1000, *d["pos"], *d["vel"])

    def _global_position_int(self, t_us):
        """Before the EKF has an origin ArduPilot sends what AP_AHRS::get_location left in its
        location: the raw GPS fix once there is one (NavEKF3_core::getLLH), else lat 0, lon 0,
        alt 0; relative_alt 0 (no home). From the origin, the estimate."""
        d = self._ned(t_us)
        ekf = self.veh.ekf
        lat, lon, alt = self.latlon(d["pos"])
        rel_mm = int(round(-d["pos"][2] * 1000))
        if not ekf.has_origin(t_us):
            lat, lon, alt = self.latlon(d["gps"]) if ekf.gps_fix(t_us) else (0, 0, 0.0)
            rel_mm = 0
        vx, vy, vz = (int(max(-32767, min(32767, round(v * 100)))) for v in d["vel"])
        hdg = int(round(math.degrees(d["rpy"][2]) * 100)) % 36000
        return M.MAVLink_global_position_int_message(t_us // 1000, lat, lon, int(round(alt * 1000)),
                                                     rel_mm, vx, vy, vz, hdg)

    def _gps_raw_int(self, t_us):
        d = self._ned(t_us)
        lat, lon, alt = self.latlon(d["gps"])       # the receiver's fix: no estimator offset
        gs = math.hypot(d["vel"][0], d["vel"][1])
        cog = int(round(math.degrees(math.atan2(d["vel"][1], d["vel"][0])) * 100)) % 36000
        ekf = self.veh.ekf          # AP_GPS: NO_GPS until the receiver is detected, then its fix
        fix = M.GPS_FIX_TYPE_3D_FIX if ekf.gps_fix(t_us) else \
            M.GPS_FIX_TYPE_NO_FIX if ekf.reached("gps detected", t_us) else M.GPS_FIX_TYPE_NO_GPS
        return M.MAVLink_gps_raw_int_message(t_us, fix, lat, lon, int(round(alt * 1000)), 70, 120,
                                             int(round(gs * 100)), cog, 12)

    def _imu_values(self, t_us):
        """Accelerometer (m/s^2) and gyro (rad/s) in FRD; the int16 messages saturate them at
        +-32.767 g and +-32.767 rad/s as a real IMU's range does (a ground impact can spike the
        specific force past that: found by fuzzing, RAW_IMU then failed to pack)."""
        d = self._ned(t_us)
        return d["acc"], d["pqr"]

    def _raw_imu(self, t_us):
        acc, pqr = self._imu_values(t_us)
        a = [_i16(v / 9.80665 * 1000) for v in acc]
        g = [_i16(v * 1000) for v in pqr]
        return M.MAVLink_raw_imu_message(t_us, *a, *g, 200, 0, -400, 0, 4500)

    def _scaled_imu(self, t_us):
        acc, pqr = self._imu_values(t_us)
        a = [_i16(v / 9.80665 * 1000) for v in acc]
        g = [_i16(v * 1000) for v in pqr]
        return M.MAVLink_scaled_imu_message(t_us // 1000, *a, *g, 200, 0, -400, 4500)

    def _highres_imu(self, t_us):
        acc, pqr = self._imu_values(t_us)
        alt = -self._ned(t_us)["pos"][2] + self.veh.home[2]
        press = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
        return M.MAVLink_highres_imu_message(t_us, *acc, *pqr, 0.2, 0.0, -0.4, press, 0.0, alt, 25.0, 0x1FFF)

    def _scaled_pressure(self, t_us):
        alt = -self._ned(t_us)["pos"][2] + self.veh.home[2]
        press = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
        return M.MAVLink_scaled_pressure_message(t_us // 1000, press, 0.0, 2500)

    def servo_pwm(self) -> list[int]:
        """SERVO1..4 from the rotor commands in ArduCopter's "+" order: motor1 right, motor2
        left, motor3 front, motor4 back = the papers' rotors 2, 4, 1, 3. Each rotor's thrust
        fraction (w_cmd / w_max)^2 goes through ArduPilot's thrust curve (MOT_THST_EXPO) to the
        actuator output, PWM = MOT_PWM_MIN + a (MOT_PWM_MAX - MOT_PWM_MIN): the one law of
        mavobs.model.mixing.servo_pwm_from_rotor_speeds, which companions invert."""
        v = self.veh
        wc = v.plant.cst[K.S_WCMD:K.S_WCMD + 4]
        lo, hi = float(v.params["MOT_PWM_MIN"]), float(v.params["MOT_PWM_MAX"])
        frac = (np.asarray(wc, dtype=float) / float(v.plant.lim[1])) ** 2   # SIM_WMAX may change live
        a = mixing.actuator_from_thrust_fraction(frac, float(v.params["MOT_THST_EXPO"]))
        return [int(round(lo + a[r] * (hi - lo))) for r in SERVO_FROM_ROTOR]

    def _servo_output_raw(self, t_us):
        pw = self.servo_pwm()
        return M.MAVLink_servo_output_raw_message(t_us & 0xFFFFFFFF, 0, *pw, 0, 0, 0, 0)

    def _rc_channels(self, t_us):
        rc = self.veh.ap.rc
        ch = [rc.get(i, 1000 if i == 3 else 1500) for i in range(1, 19)]
        return M.MAVLink_rc_channels_message(t_us // 1000, 16, *ch, 255)

    def _sys_status(self, t_us):
        sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
        st = self.veh.stats
        # ArduPilot reports the fence healthy whenever it has not been breached, present or not;
        # a clear GEOFENCE health bit makes MAVProxy announce a fence breach
        health = sensors | M.MAV_SYS_STATUS_GEOFENCE
        # GCS::get_sensor_status_flags: the AHRS healthy once the EKF is aligned, the GPS once
        # it has its fix; MAV_SYS_STATUS_PREARM_CHECK present and enabled (ARMING_CHECK on), healthy
        # while armed or while the pre-arm checks pass (AP_Arming::update at 1 Hz)
        ap = self.veh.ap
        sensors |= M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_PREARM_CHECK
        health |= M.MAV_SYS_STATUS_AHRS
        if not self.veh.ekf.aligned(t_us):
            health &= ~M.MAV_SYS_STATUS_AHRS
        if not self.veh.ekf.gps_fix(t_us):
            health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
        if ap.armed or ap.prearm_ok:
            health |= M.MAV_SYS_STATUS_PREARM_CHECK
        return M.MAVLink_sys_status_message(sensors, sensors, health, 100, 12600, -1, -1,
                                            0, min(st.get("bad", 0), 65535), 0, 0, 0, 0)

    def _ekf_status_report(self, t_us):
        """NavEKF3_core::send_status_report: the flags of the warm-up stage (sim_vehicle.ekf);
        variances of the order of the 4.7 SITL log's on the ground. Sent from EKF3's start
        (:meth:`available`)."""
        return M.MAVLink_ekf_status_report_message(self.veh.ekf.flags(t_us), 0.0075, 0.0042, 1.5e-5, 0.026, 0.0)

    def _system_time(self, t_us):
        return M.MAVLink_system_time_message(int(self.veh.unix_time_us(t_us)), t_us // 1000)

    def _attitude_target(self, t_us):
        c = self.veh.plant.cst
        ekf = self.veh.ekf
        if ekf.dyaw:
            r, p, y = wire.euler_ned_from_model(*c[K.S_OUT_ATT:K.S_OUT_ATT + 3])
            q = list(wire.quat_from_euler_ned(r, p, ekf.estimate_yaw_ned(y)))
        else:
            q = list(wire.quat_ned_frd_from_model(*c[K.S_OUT_ATT:K.S_OUT_ATT + 3]))
        rates = wire.frd_from_flu(c[K.S_OUT_RATE:K.S_OUT_RATE + 3])
        return M.MAVLink_attitude_target_message(t_us // 1000, 0, q, *rates, float(c[K.S_OUT_THR]))

    def _simstate(self, t_us):
        """SITL's true state: attitude NED, specific force and rates FRD, position."""
        p = self.veh.plant
        x = p.x
        r, pi, y = wire.euler_ned_from_model(*x[6:9])
        acc = wire.frd_from_flu(p.specific_force_body_flu())
        pqr = wire.body_rates_frd_from_model(x[6:9], x[9:12])
        lat, lon, _ = self.latlon(wire.ned_from_nwu(x[0:3]))
        return M.MAVLink_simstate_message(r, pi, y, *acc, *pqr, lat, lon)

    def _vfr_hud(self, t_us):
        d = self._ned(t_us)
        gs = math.hypot(d["vel"][0], d["vel"][1])
        hdg = int(round(math.degrees(d["rpy"][2]))) % 360
        thr = int(round(100 * self.veh.plant.cst[K.S_OUT_THR]))
        return M.MAVLink_vfr_hud_message(gs, gs, hdg, thr, self.veh.home[2] - d["pos"][2], -d["vel"][2])

    def _extended_sys_state(self, t_us):
        # GCS_Common.cpp send_extended_sys_state: vtol_state, landed_state() (Copter's, from
        # ap.land_complete and the mode: see Autopilot.landed_state), not ground contact
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, self.veh.ap.landed_state())

    def _home_position(self, t_us):
        """Home: where the vehicle last armed (the origin before the first arming), as
        GCS_MAVLINK::send_home_position; x, y, z its NED position from the origin."""
        ned = wire.ned_from_nwu(self.veh.ap.home_nwu)
        o = self.veh.ap.home_offset_ned          # home is where the estimate was when it was set
        ned = (ned[0] + o[0], ned[1] + o[1], ned[2] + o[2])
        lat, lon, alt = self.latlon(ned)
        return M.MAVLink_home_position_message(lat, lon, int(round(alt * 1000)),
                                               *(float(v) for v in ned), [1.0, 0.0, 0.0, 0.0],
                                               0.0, 0.0, 0.0, t_us)

    def _gps_global_origin(self, t_us):
        lat, lon, alt = self.veh.home
        return M.MAVLink_gps_global_origin_message(int(lat * 1e7), int(lon * 1e7), int(alt * 1000), t_us)

    def _autopilot_version(self, t_us):
        caps = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | M.MAV_PROTOCOL_CAPABILITY_FTP)   # sim_vehicle.ftp
        ver = (4 << 24) | (5 << 16) | (0 << 8) | 255   # reports as ArduCopter 4.5.0 official
        return M.MAVLink_autopilot_version_message(caps, ver, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                   0, 0, self.veh.sysid)


#: SERVO1..4 <- model rotor index (0-based), the same for every layout (mixing.SERVO_TO_ROTOR:
#: ArduPilot motor k is servo k); the layout (papers' "+" = QUAD/PLUSREV, X, PLUS) sets the
#: positions and spin directions of those rotors (mixing.LAYOUTS).
SERVO_FROM_ROTOR = mixing.SERVO_TO_ROTOR
