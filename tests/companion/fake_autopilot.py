"""A tiny fake ArduCopter for unit tests of the companion's wiring (not the physics): it answers
HEARTBEAT, COMMAND_LONG, PARAM_REQUEST_READ/PARAM_SET and records SET_ATTITUDE_TARGET; time
is advanced by the test (``step(dt)``), never the wall clock. End-to-end tests use sim_vehicle."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


class FakeAutopilot:
    def __init__(self, conn, refuse_interval=False, params=None, drop_interval=None):
        self.conn = conn          # a MemoryConn or a pymavlink mavfile
        self.mav = conn.mav
        self.t_ms = 1000
        self.refuse_interval = refuse_interval
        # msg id -> how many of its SET_MESSAGE_INTERVAL requests to ignore (a lossy link);
        # a negative count ignores them all
        self.drop_interval = dict(drop_interval or {})
        self.params = {"MOT_THST_HOVER": 0.39, "GUID_OPTIONS": 0.0, "ATC_ANGLE_BOOST": 1.0,
                       "GUID_TIMEOUT": 3.0}
        self.params.update(params or {})
        self.received = []
        self.intervals = {}
        self.streams = {}
        self.mode = 0
        self.armed = False
        self.z_ned = 0.0

    def heartbeat(self):
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                base, self.mode, mavlink2.MAV_STATE_ACTIVE)

    def telemetry(self, roll=0.0, pitch=0.0, yaw=0.0):
        self.mav.attitude_send(self.t_ms, roll, pitch, yaw, 0.0, 0.0, 0.0)
        self.mav.local_position_ned_send(self.t_ms, 0.0, 0.0, self.z_ned, 0.0, 0.0, 0.0)

    def service(self):
        while True:
            m = self.conn.recv_msg()
            if m is None:
                return
            t = m.get_type()
            if t == "BAD_DATA":
                continue
            self.received.append(m)
            if t == "COMMAND_LONG":
                res = mavlink2.MAV_RESULT_ACCEPTED
                if m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                    left = self.drop_interval.get(int(m.param1), 0)
                    if left != 0:
                        self.drop_interval[int(m.param1)] = left - 1
                        continue
                    if self.refuse_interval:
                        res = mavlink2.MAV_RESULT_UNSUPPORTED
                    else:
                        self.intervals[int(m.param1)] = m.param2
                elif m.command == mavlink2.MAV_CMD_DO_SET_MODE:
                    self.mode = int(m.param2)
                elif m.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
                    self.armed = m.param1 > 0.5
                self.mav.command_ack_send(m.command, res)
            elif t == "REQUEST_DATA_STREAM":
                self.streams[m.req_stream_id] = m.req_message_rate
            elif t == "PARAM_REQUEST_READ":
                name = m.param_id
                if name in self.params:
                    self.mav.param_value_send(name.encode(), self.params[name],
                                              mavlink2.MAV_PARAM_TYPE_REAL32, len(self.params), 0)
            elif t == "PARAM_SET":
                if m.param_id in self.params:
                    self.params[m.param_id] = m.param_value
                    self.mav.param_value_send(m.param_id.encode(), m.param_value,
                                              mavlink2.MAV_PARAM_TYPE_REAL32, len(self.params), 0)

    def types(self):
        return [m.get_type() for m in self.received]


class FakePX4:
    """PX4 1.16's offboard link as far as the companion's flow goes (modes, arming, take-off,
    OFFBOARD, its loss failsafe, landing), with a vehicle that only climbs, holds and descends
    (no attitude physics: the end-to-end flights use sim-vehicle). Wall-clock driven: call
    :meth:`step` often (a thread; :func:`serve_px4`). The rules, measured on PX4 1.16 SITL:

    - HEARTBEAT autopilot 12, custom_mode = main << 16 | sub << 24; boots disarmed in
      AUTO.LOITER (HOLD);
    - DO_SET_MODE param2 main, param3 sub mode: always ACKed ACCEPTED, but OFFBOARD is entered
      only while SET_ATTITUDE_TARGETs arrive faster than 2 Hz;
    - arms only in AUTO.LOITER or POSCTL ("Arming denied: ..." otherwise), takes off with
      MAV_CMD_NAV_TAKEOFF to MIS_TAKEOFF_ALT, then AUTO.LOITER;
    - in OFFBOARD, no setpoint for COM_OF_LOSS_T: POSCTL after ``fallback_s`` (COM_OBL_RC_ACT);
    - AUTO.LAND (or MAV_CMD_NAV_LAND) descends, and on the ground "Disarmed by landing" after
      1 s, back in AUTO.LOITER;
    - STATUSTEXT only while a MAV_TYPE_GCS HEARTBEAT came in the last 2.5 s (PX4's
      streams/STATUSTEXT.hpp: an onboard controller, as the companion is, gets none).

    ``pilot_at_s``: (seconds after OFFBOARD was entered, mode name) of a pilot's mode change;
    ``silent_from_s`` / ``silent_for_s``: telemetry stops that long after OFFBOARD (everything
    when ``mute_all``, the HEARTBEATs too), as a link loss; ``drift_m_s``: the vehicle drifts
    north that fast in OFFBOARD whatever it is told (a force the controller cannot hold)."""

    OFFBOARD = 6 << 16
    LOITER = 4 << 16 | 3 << 24
    TAKEOFF = 4 << 16 | 2 << 24
    LAND = 4 << 16 | 6 << 24
    POSCTL = 3 << 16

    def __init__(self, conn, armed=False, params=None, pilot_at_s=None, silent_from_s=None,
                 silent_for_s=0.0, mute_all=False, fallback_s=1.45, drift_m_s=0.0, clock=None):
        import time
        self.clock = clock or time.monotonic
        self.conn = conn
        self.mav = conn.mav
        self.t0 = self.clock()
        self.params = {"MPC_THR_HOVER": 0.49, "COM_OF_LOSS_T": 1.0, "MIS_TAKEOFF_ALT": 2.5,
                       "THR_MDL_FAC": 0.0, "COM_OBL_RC_ACT": 0.0}
        self.params.update(params or {})
        self.mode = self.LOITER
        self.armed = armed
        self.z_up = 3.0 if armed else 0.0
        self.x_m = 0.5
        self.drift_m_s = drift_m_s
        self.vz_up = 0.0
        self.received = []
        self.setpoint_t = []           # wall times of SET_ATTITUDE_TARGETs
        self.offboard_t = None         # when OFFBOARD was entered
        self.offboard_asks = []        # (time, setpoints received before) of OFFBOARD requests
        self.modes_seen = [self.mode]
        self.pilot_at_s = pilot_at_s
        self.silent_from_s, self.silent_for_s, self.mute_all = silent_from_s, silent_for_s, mute_all
        self.fallback_s = fallback_s
        self._ground_since = None
        self._last = self.t0
        self._next_tel = self._next_hb = self.t0
        self._gcs_hb_t = None          # wall time of the last MAV_TYPE_GCS HEARTBEAT heard

    # -- helpers
    def ms(self, now=None):
        return int(((self.clock() if now is None else now) - self.t0) * 1000) + 1000

    def _set_mode(self, mode):
        if mode != self.mode:
            self.mode = mode
            self.modes_seen.append(mode)
            if mode == self.OFFBOARD:
                self.offboard_t = self.clock()

    def _streaming(self, now):
        """Setpoints faster than 2 Hz: more than two in the last second, the last one fresh."""
        recent = [t for t in self.setpoint_t if now - t <= 1.0]
        return len(recent) > 2 and now - recent[-1] < 0.5

    def _silent(self, now):
        if self.silent_from_s is None or self.offboard_t is None:
            return False
        dt = now - self.offboard_t - self.silent_from_s
        return 0.0 <= dt < self.silent_for_s

    def _text(self, text):
        if self._gcs_hb_t is not None and self.clock() - self._gcs_hb_t < 2.5:
            self.mav.statustext_send(mavlink2.MAV_SEVERITY_INFO, text.encode())

    # -- the loop
    def step(self):
        now = self.clock()
        dt, self._last = now - self._last, now
        self.service(now)
        self._fly(now, dt)
        silent = self._silent(now)
        if now >= self._next_hb and not (silent and self.mute_all):
            self._next_hb = now + 0.5
            base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            self.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base,
                                    self.mode, mavlink2.MAV_STATE_ACTIVE if self.armed else mavlink2.MAV_STATE_STANDBY)
            pre = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
            self.mav.sys_status_send(pre, pre, pre, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        if now >= self._next_tel and not silent:
            self._next_tel = now + 0.01
            ms = self.ms(now)
            self.mav.attitude_send(ms, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0)
            vx = self.drift_m_s if self.mode == self.OFFBOARD else 0.0
            self.mav.local_position_ned_send(ms, self.x_m, -0.2, -self.z_up, vx, 0.0, -self.vz_up)

    def _fly(self, now, dt):
        if self.mode == self.OFFBOARD:
            self.x_m += self.drift_m_s * dt
            since = now - self.offboard_t
            if self.pilot_at_s is not None and since >= self.pilot_at_s[0]:
                self.pilot_at_s, mode = None, self.pilot_at_s[1]
                self._set_mode(rq_px4_custom_mode(mode))
            last = self.setpoint_t[-1] if self.setpoint_t else self.offboard_t
            if now - max(last, self.offboard_t) > self.fallback_s:
                self._text("Failsafe activated: offboard lost, switching to Position mode")
                self._set_mode(self.POSCTL)
        self.vz_up = 0.0
        if self.armed and self.mode == self.TAKEOFF:
            target = self.params["MIS_TAKEOFF_ALT"]
            self.vz_up = 1.0 if self.z_up < target else 0.0
            self.z_up = min(target, self.z_up + dt * 1.0)
            if self.z_up >= target:
                self._set_mode(self.LOITER)
        elif self.armed and self.mode == self.LAND:
            self.vz_up = -0.7 if self.z_up > 0 else 0.0
            self.z_up = max(0.0, self.z_up - dt * 0.7)
            if self.z_up <= 0.0:
                self._ground_since = self._ground_since or now
                if now - self._ground_since > 1.0:
                    self.armed = False
                    self._text("Disarmed by landing")
                    self._set_mode(self.LOITER)

    def service(self, now):
        while True:
            m = self.conn.recv_msg()
            if m is None:
                return
            t = m.get_type()
            if t == "BAD_DATA":
                continue
            self.received.append(m)
            if t == "HEARTBEAT" and m.type == mavlink2.MAV_TYPE_GCS:
                self._gcs_hb_t = now
            elif t == "SET_ATTITUDE_TARGET":
                self.setpoint_t.append(now)
                del self.setpoint_t[:-200]
            elif t == "COMMAND_LONG":
                self.mav.command_ack_send(m.command, self._command(m, now))
            elif t == "PARAM_REQUEST_READ":
                if m.param_id in self.params:
                    self.mav.param_value_send(m.param_id.encode(), self.params[m.param_id],
                                              mavlink2.MAV_PARAM_TYPE_REAL32, len(self.params), 0)
            elif t == "PARAM_SET":
                if m.param_id in self.params:
                    self.params[m.param_id] = m.param_value
                    self.mav.param_value_send(m.param_id.encode(), m.param_value,
                                              mavlink2.MAV_PARAM_TYPE_REAL32, len(self.params), 0)

    def _command(self, m, now):
        c = m.command
        ok, denied = mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_DENIED
        if c == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            return ok
        if c == mavlink2.MAV_CMD_DO_SET_MODE:
            mode = int(m.param2) << 16 | int(m.param3) << 24
            if mode == self.OFFBOARD:
                self.offboard_asks.append((now, len(self.setpoint_t)))
                if self._streaming(now):
                    self._set_mode(mode)
                return ok                      # accepted either way: the HEARTBEAT says
            self._set_mode(mode)
            return ok
        if c == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            if m.param1 > 0.5:
                if self.mode not in (self.LOITER, self.POSCTL):
                    self._text("Arming denied: Resolve system health failures first")
                    return denied
                self.armed = True
                self._ground_since = None
                self._text("Armed by external command")
                return ok
            if self.z_up > 0.05:
                return denied
            self.armed = False
            self._text("Disarmed by external command")
            return ok
        if c == mavlink2.MAV_CMD_NAV_TAKEOFF:
            if not self.armed:
                return denied
            self._set_mode(self.TAKEOFF)
            return ok
        if c == mavlink2.MAV_CMD_NAV_LAND:
            self._set_mode(self.LAND)
            return ok
        return mavlink2.MAV_RESULT_UNSUPPORTED

    def mode_names(self):
        from mavobs.mavlink import requests as rq
        return [rq.mode_name(_Hb(cm)) for cm in self.modes_seen]


class _Hb:
    autopilot = mavlink2.MAV_AUTOPILOT_PX4

    def __init__(self, custom_mode):
        self.custom_mode = custom_mode


def rq_px4_custom_mode(name):
    from mavobs.mavlink import requests as rq
    return rq.px4_custom_mode(name)


def serve_px4(px4, stop, period_s=0.002):
    """Step ``px4`` until ``stop`` (a threading.Event) is set: the body of its thread."""
    import time
    while not stop.is_set():
        px4.step()
        time.sleep(period_s)
