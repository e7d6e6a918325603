"""Test helpers for ``sim-vehicle --autopilot px4``: the emulator as a bounded subprocess on a
free loopback port (its offboard/API link sends there, binds any free local port), and a
pymavlink client that reads everything while it streams setpoints at a chosen rate.

The client speaks plain MAVLink (common dialect) the way a PX4 user's script does; nothing
here knows the emulator's internals."""

from __future__ import annotations

import math
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from sv_helpers import SimProc, free_udp_port

#: pymavlink's process-wide dialect before anyone changes it
DEFAULT_DIALECT = mavutil.current_dialect if hasattr(mavutil, "current_dialect") else "ardupilotmega"
HOLD = 0x03040000        # AUTO.LOITER: main 4, sub 3
TAKEOFF = 0x02040000
LAND = 0x06040000
OFFBOARD = 0x00060000
POSCTL = 0x00030000
ALTCTL = 0x00020000
ARMED = M.MAV_MODE_FLAG_SAFETY_ARMED
POS_ONLY = 0b110111111000      # position + yaw (MAVSDK's set_position_ned)
RATES_IGNORE = 0x07


class Px4:
    """One emulator and one client. ``warmup``: None = the default start-up (PX4's), else the
    --ekf-warmup seconds (0: ready from boot)."""

    def __init__(self, *extra, warmup: float | None = 0.0, gcs: bool = False):
        self.port = free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=245,
                                               source_component=190, dialect="common")
        args = ["--autopilot", "px4", "--offboard-port", str(self.port), "--offboard-local-port", "0"]
        self.gcs = None
        if gcs:
            self.gcs_port = free_udp_port()
            self.gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.gcs_port}", source_system=255,
                                                  source_component=190, dialect="common")
            args += ["--gcs-port", str(self.gcs_port), "--gcs-local-port", "0"]
        else:
            args += ["--gcs-port", "0"]
        # mavlink_connection(dialect=...) sets pymavlink's dialect for the whole process: put the
        # default back, or every later connection of this test worker decoded ArduPilot's
        # EKF_STATUS_REPORT and SIMSTATE as UNKNOWN (two ArduCopter tests failed after a PX4 one)
        mavutil.set_dialect(DEFAULT_DIALECT)
        if warmup is not None:
            args += ["--ekf-warmup", str(warmup)]
        self.sim = SimProc([*args, *extra], ready=False)
        self.texts: list[str] = []
        self._chunks: dict[int, list[str]] = {}
        #: called at every read (e.g. to read the ground-station link too)
        self.also = None
        self.acks: list = []
        self._send = None
        self._period = 0.05
        self._next_send = 0.0
        self.hb = self.wait("HEARTBEAT", 60)

    def close(self):
        try:
            self.sim.stop()
        finally:
            self.conn.close()
            if self.gcs is not None:
                self.gcs.close()

    # --- reading (and streaming meanwhile) ---------------------------------------------------
    def stream(self, send=None, hz: float = 20.0) -> None:
        """Call ``send(self)`` at ``hz`` (wall) while reading, until changed (None: stop)."""
        self._send = send
        self._period = 1.0 / hz
        self._next_send = 0.0
        self._tick()

    def _tick(self):
        if self._send is not None and time.monotonic() >= self._next_send:
            self._next_send = time.monotonic() + self._period
            self._send(self)

    def _one(self, timeout: float):
        self._tick()
        if self.also is not None:
            self.also()
        m = self.conn.recv_match(blocking=True, timeout=min(timeout, self._period if self._send else 0.05))
        if m is None:
            return None
        t = m.get_type()
        if t == "STATUSTEXT":
            self._statustext(m)
        elif t == "COMMAND_ACK":
            self.acks.append(m)
        elif t == "HEARTBEAT" and m.get_srcComponent() == 1:
            self.hb = m
        return m

    def _statustext(self, m) -> None:
        """STATUSTEXT as MAVLink 2 chunks it (id != 0: parts joined until one shorter than 50)."""
        if not m.id:
            self.texts.append(m.text)
            return
        self._chunks.setdefault(m.id, []).append(m.text)
        if len(m.text.encode()) < 50:
            self.texts.append("".join(self._chunks.pop(m.id)))

    def wait(self, mtype: str, timeout: float = 10.0, cond=None):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            m = self._one(t_end - time.monotonic())
            if m is not None and m.get_type() == mtype and (cond is None or cond(m)):
                return m
        raise AssertionError(f"no {mtype} within {timeout} s; texts {self.texts}; sim {self.sim.lines[-5:]}")

    def pump(self, seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self._one(t_end - time.monotonic())

    def until(self, pred, timeout: float, what: str):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            if pred(self):
                return
            self._one(0.05)
        raise AssertionError(f"{what} not within {timeout} s; texts {self.texts}; last HEARTBEAT {self.hb}")

    def wait_mode(self, custom_mode: int, timeout: float = 20.0):
        self.until(lambda s: s.hb is not None and s.hb.custom_mode == custom_mode, timeout,
                   f"custom_mode {custom_mode:#x}")

    @property
    def armed(self) -> bool:
        return bool(self.hb.base_mode & ARMED)

    def latest(self, mtype: str):
        return self.conn.messages.get(mtype)

    # --- commands -----------------------------------------------------------------------------
    def command(self, cmd: int, *params, timeout: float = 10.0) -> int:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        n = len(self.acks)
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            for a in self.acks[n:]:
                if a.command == cmd:
                    return a.result
            self._one(0.05)
        raise AssertionError(f"no COMMAND_ACK for {cmd} within {timeout} s")

    def set_mode(self, custom_mode: int) -> int:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)

    def arm(self, force: bool = False) -> int:
        return self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0)

    def takeoff(self) -> int:
        nan = float("nan")
        return self.command(M.MAV_CMD_NAV_TAKEOFF, nan, nan, nan, nan, nan, nan, nan)

    def param(self, name: str, timeout: float = 10.0):
        self.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        return self.wait("PARAM_VALUE", timeout, cond=lambda m: m.param_id == name)

    # --- setpoints ----------------------------------------------------------------------------
    def send_position(self, n: float, e: float, d: float, yaw: float = 0.0) -> None:
        self.conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, POS_ONLY, n, e, d,
                                                         0, 0, 0, 0, 0, 0, yaw, 0)

    def send_attitude(self, q, thrust: float, type_mask: int = RATES_IGNORE) -> None:
        self.conn.mav.set_attitude_target_send(0, 1, 1, type_mask, [float(v) for v in q], 0, 0, 0, thrust)

    def takeoff_and_hold(self, timeout: float = 40.0) -> None:
        """Arm in Hold, take off to MIS_TAKEOFF_ALT, back in Hold."""
        assert self.arm() == M.MAV_RESULT_ACCEPTED, self.texts
        assert self.takeoff() == M.MAV_RESULT_ACCEPTED, self.texts
        self.wait_mode(TAKEOFF, 10)
        self.wait_mode(HOLD, timeout)


def quat_from_euler(roll: float, pitch: float, yaw: float):
    """NED -> FRD quaternion (w, x, y, z) of Z-Y-X Euler angles (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
