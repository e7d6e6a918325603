"""Test helpers: sim-vehicle as a bounded subprocess, a pymavlink client on real UDP loopback
(or the pty), and a lock-step driver that answers each ATTITUDE frame as docs/lockstep.md says."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import frames

GUIDED = 4


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class SimProc:
    """``python -m sim_vehicle ARGS``; stdout collected by a reader thread; killed in :meth:`stop`.

    ``ready`` (default): an autopilot ready to arm from boot (``--ekf-warmup 0`` before ARGS, so
    ARGS may still give their own), as ArduPilot's autotest flies its tests once
    wait_ready_to_arm() returns; the emulator's default is ArduCopter 4.x's 42 s EKF warm-up,
    which tests/sim_vehicle/test_ekf_warmup.py and the companion's arming tests meet."""

    def __init__(self, args, env=None, ready=True):
        import threading
        self.args = [sys.executable, "-m", "sim_vehicle", *(["--ekf-warmup", "0"] if ready else []), *args]
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=env)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def read_line_with(self, needle: str, timeout: float = 30.0) -> str:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            for line in list(self.lines):
                if needle in line:
                    return line
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.02)
        raise AssertionError(f"sim-vehicle never printed '{needle}': {self.lines}")

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self) -> tuple[str, str]:
        if getattr(self, "_result", None) is not None:
            return self._result
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._reader.join(timeout=5)
        err = self.proc.stderr.read() if self.proc.stderr else ""
        self.proc.stdout.close()
        self.proc.stderr.close()
        self._result = ("".join(self.lines), err or "")
        return self._result


def sim_client_factory(default_extra=(), lockstep_default=False):
    """Generator for a fixture: yields ``start(*extra, lockstep=, setup=, hb_timeout=)`` which
    starts sim-vehicle as a subprocess sending to a free loopback port where a pymavlink client
    (udpin) listens, runs ``setup(conn)`` (e.g. signing) before the first packet is read, and
    returns (sim, conn) once the vehicle's HEARTBEAT came; every process and socket is closed
    when the generator resumes (fixture teardown)."""
    started = []

    def start(*extra, lockstep=lockstep_default, setup=None, hb_timeout=60):
        port = free_udp_port()
        conn = connect(f"udpin:127.0.0.1:{port}")
        if setup is not None:
            setup(conn)
        args = ["--out", f"127.0.0.1:{port}", "--no-noise", "--stream-rate", "0", *default_extra, *extra]
        if lockstep:
            args.insert(0, "--lockstep")
        sim = SimProc(args)
        started.append((sim, conn))
        hb = wait_msg(conn, "HEARTBEAT", hb_timeout)
        conn.target_system = hb.get_srcSystem()
        conn.target_component = hb.get_srcComponent()
        return sim, conn

    yield start
    for sim, conn in started:
        try:
            sim.stop()
        finally:
            conn.close()


def connect(url: str, **kw):
    return mavutil.mavlink_connection(url, source_system=255, source_component=190, **kw)


def wait_msg(conn, mtype, timeout=10.0, cond=None):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.2)
        if m is not None and (cond is None or cond(m)):
            return m
    raise AssertionError(f"no {mtype} within {timeout} s")


def command(conn, cmd, *params, timeout=10.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system or 1, 1, cmd, 0, *p)
    ack = wait_msg(conn, "COMMAND_ACK", timeout, cond=lambda m: m.command == cmd)
    return ack.result


def set_interval(conn, name: str, hz: float):
    msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    return command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz if hz > 0 else -1)


def set_mode(conn, mode: int):
    return command(conn, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)


def level_quat(yaw_ned=0.0, pitch_ned=0.0, roll_ned=0.0):
    return [float(v) for v in frames.quat_from_euler(roll_ned, pitch_ned, yaw_ned)]


def send_att(conn, tb_ms, q, thrust, type_mask=mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
             | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
             | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE, rates=(0.0, 0.0, 0.0)):
    conn.mav.set_attitude_target_send(int(tb_ms), 1, 1, type_mask, q, *rates, thrust)


class LockstepDriver:
    """Answers ATTITUDE frames every ``period_ms`` of time_boot_ms with ``setpoint(state, tb)``,
    where state holds the newest message of each type. One driver spans consecutive phases:
    a phase that ends leaves its last frame unanswered and the next :meth:`run` answers it
    first, so the simulation never waits in vain between phases.

    After a free-running stretch (e.g. a takeoff without setpoints) call :meth:`sync`: it makes
    this client the lock-step peer, then reads the backlog until the simulation has stopped to
    wait, so the next phase starts on live frames instead of stale buffered ones."""

    def __init__(self, conn, period_ms: int = 20):
        self.conn = conn
        self.period_ms = period_ms
        self.next_ms = None
        self.pending_tb = None
        self.state: dict = {}
        self.log: list = []
        self.sent = 0

    def _answer(self, setpoint, tb):
        setpoint(self.state, tb)
        self.sent += 1
        self.next_ms = tb + self.period_ms

    def sync(self, setpoint, quiet_s: float = 0.15, timeout: float = 30.0):
        t_end = time.monotonic() + timeout
        att = None
        while time.monotonic() < t_end:           # the newest frame now readable
            m = self.conn.recv_match(blocking=False)
            if m is None:
                break
            self.state[m.get_type()] = m
            if m.get_type() == "ATTITUDE":
                att = m
        if att is None:
            att = wait_msg(self.conn, "ATTITUDE", timeout)
            self.state["ATTITUDE"] = att
        setpoint(self.state, att.time_boot_ms)    # now the simulation waits for us
        last = time.monotonic()
        while time.monotonic() < t_end:
            m = self.conn.recv_match(blocking=True, timeout=0.02)
            if m is None:
                if time.monotonic() - last > quiet_s:
                    break
                continue
            last = time.monotonic()
            self.state[m.get_type()] = m
            if m.get_type() == "ATTITUDE":
                att = m
        self.pending_tb = att.time_boot_ms

    def _rest_of_frame(self, tb, wait_s: float = 0.1):
        """ArduCopter 4.x sends ATTITUDE first in its cycle, the positions of the same
        time_boot_ms after it: once LOCAL_POSITION_NED streams, read on until the one of ``tb``
        is in (at most ``wait_s``), so a setpoint answers the frame's own position; returns a
        next frame's ATTITUDE read meanwhile (a lock-step timeout), else None."""
        lp = self.state.get("LOCAL_POSITION_NED")
        t_end = time.monotonic() + wait_s
        while lp is not None and lp.time_boot_ms < tb and time.monotonic() < t_end:
            m = self.conn.recv_match(blocking=True, timeout=max(t_end - time.monotonic(), 0.001))
            if m is None:
                continue
            if m.get_type() == "ATTITUDE":
                return m
            self.state[m.get_type()] = m
            lp = self.state["LOCAL_POSITION_NED"]
        return None

    def run(self, setpoint, until, sim_budget_s: float, wall_timeout: float = 60.0):
        t_end = time.monotonic() + wall_timeout
        start_ms = None
        if self.pending_tb is not None:
            start_ms = self.pending_tb
            self._answer(setpoint, self.pending_tb)
            self.pending_tb = None
        self.phase_start_ms = start_ms
        ahead = None
        while time.monotonic() < t_end:
            if ahead is not None:
                m, ahead = ahead, None
            else:
                m = self.conn.recv_match(blocking=True, timeout=0.5)
            if m is None:
                continue
            typ = m.get_type()
            self.state[typ] = m
            if typ != "ATTITUDE":
                continue
            tb = m.time_boot_ms
            ahead = self._rest_of_frame(tb)
            if start_ms is None:
                start_ms = self.phase_start_ms = tb
            self.log.append((tb, dict(self.state)))
            due = self.next_ms is None or tb >= self.next_ms
            if until(self.state) or tb - start_ms >= sim_budget_s * 1000:
                self.pending_tb = tb if due else None
                return True
            if due:
                self._answer(setpoint, tb)
        raise AssertionError("lock-step run exceeded its wall-clock timeout")
