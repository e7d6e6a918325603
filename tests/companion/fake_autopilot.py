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
