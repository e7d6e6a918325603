"""Tlogs written in the tests with pymavlink: a vehicle whose every message is chosen, for what
no fixture holds (a crash, an estimator reset at a known time, two vehicles).

:class:`TlogBuilder` packs messages as an ArduCopter would send them (system 1, component 1
unless told) and writes them with the 8-byte tlog stamp. Kinematics are given as functions of
time in NED (as on the wire), so velocities are the true derivatives of positions.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
ARMED = 128 | 1                     # MAV_MODE_FLAG_SAFETY_ARMED | CUSTOM_MODE_ENABLED
DISARMED = 1
GUIDED = 4


class TlogBuilder:
    """Collects (stamp_us, packed bytes) and writes them as a tlog."""

    def __init__(self, sysid: int = 1, compid: int = 1, t0_us: int = 1_700_000_000_000_000):
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.t0_us = t0_us
        self.records: list[tuple[int, bytes]] = []

    def add(self, t_s: float, msg) -> None:
        self.records.append((self.t0_us + int(round(t_s * 1e6)), msg.pack(self.mav)))

    def heartbeat(self, t_s: float, armed: bool) -> None:
        self.add(t_s, mavlink.MAVLink_heartbeat_message(
            MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA, ARMED if armed else DISARMED, GUIDED,
            4 if armed else 3, 3))

    def statustext(self, t_s: float, text: str, severity: int = 0) -> None:
        self.add(t_s, mavlink.MAVLink_statustext_message(severity, text.encode()))

    def state(self, t_s: float, pos_ned, vel_ned, rpy, rates=(0.0, 0.0, 0.0)) -> None:
        """ATTITUDE then LOCAL_POSITION_NED of the same time_boot_ms (ArduCopter 4.x order)."""
        ms = int(round(t_s * 1000))
        self.add(t_s, mavlink.MAVLink_attitude_message(ms, *rpy, *rates))
        self.add(t_s + 1e-4, mavlink.MAVLink_local_position_ned_message(ms, *pos_ned, *vel_ned))

    def write(self, path) -> None:
        with open(path, "wb") as f:
            for stamp, buf in sorted(self.records, key=lambda r: r[0]):
                f.write(stamp.to_bytes(8, "big") + buf)


def _smoothstep(x: float) -> tuple[float, float]:
    """s(x) = 3x^2 - 2x^3 on [0, 1] and ds/dx."""
    x = min(max(x, 0.0), 1.0)
    return 3 * x * x - 2 * x ** 3, 6 * x - 6 * x * x


def crash_log(path, *, seed: int = 0, rate_hz: float = 10.0, crash_s: float = 40.0,
              lie_s: float = 190.0) -> dict:
    """A GUIDED flight that ends in a crash: disarmed 0-5 s, armed on the ground 5-8 s, a climb
    to 5 m (8-12 s), a 1.5 m circle at 5 m until ``crash_s``, then "Crash: Disarming", HEARTBEAT
    disarmed, a 1 s fall to the ground and ``lie_s`` seconds lying inverted (roll pi) and still.
    Seeded noise on the angles. Returns the times (s) of each part."""
    rng = np.random.default_rng(seed)
    b = TlogBuilder()
    dt = 1.0 / rate_hz
    end = crash_s + 1.0 + lie_s
    n = int(round(end * rate_hz)) + 1
    arm_s, climb_s, top_s = 5.0, 8.0, 12.0
    w = 2 * math.pi / 10.0                    # circle: 10 s a turn
    last_xy = (0.0, 0.0)
    for k in range(n):
        t = k * dt
        if t >= arm_s and int(round((t - arm_s) * rate_hz)) % int(rate_hz) == 0 and t < crash_s:
            b.heartbeat(t, armed=True)
        elif int(round(t * rate_hz)) % int(rate_hz) == 0 and (t < arm_s or t > crash_s):
            b.heartbeat(t, armed=False)
        x = y = vx = vy = 0.0
        if t < climb_s:
            h, vh = 0.0, 0.0
        elif t < top_s:
            s, ds = _smoothstep((t - climb_s) / (top_s - climb_s))
            h, vh = 5.0 * s, 5.0 * ds / (top_s - climb_s)
        elif t < crash_s:
            h, vh = 5.0, 0.0
            s, ds = _smoothstep((t - top_s) / 4.0)
            r, dr, a = 1.5 * s, 1.5 * ds / 4.0, w * (t - top_s)
            x, y = r * (math.cos(a) - 1.0), r * math.sin(a)        # from where it hovered
            vx = dr * (math.cos(a) - 1.0) - r * w * math.sin(a)
            vy = dr * math.sin(a) + r * w * math.cos(a)
            last_xy = (x, y)
        elif t < crash_s + 1.0:
            s, ds = _smoothstep(t - crash_s)
            h, vh = 5.0 * (1 - s), -5.0 * ds
            x, y = last_xy
        else:
            h, vh = 0.0, 0.0
            x, y = last_xy
        inverted = t >= crash_s + 1.0
        roll = math.pi - 0.02 if inverted else float(rng.normal(0, 0.01))
        pitch = float(rng.normal(0, 0.01))
        b.state(t, (x, y, -h), (vx, vy, -vh), (roll, pitch, 0.3))
        if abs(t - crash_s) < dt / 2:
            b.statustext(t + 0.001, "Crash: Disarming", severity=0)
    b.write(path)
    return {"disarmed": (0.0, arm_s), "on_ground": (arm_s, climb_s), "flight": (climb_s, crash_s),
            "crashed": (crash_s, end)}
