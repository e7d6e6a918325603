"""Record the replay tests' own short logs from sim_vehicle, where the true state is known.

    python tests/data/record_sim.py            # rewrites the sim-*.tlog and *-truth.csv logs
    python -m mavobs.replay.golden --regenerate   # then the golden CSV made from the 20 Hz log

sim_vehicle runs in a subprocess in lock-step (``--lockstep``): this script is its ground
station over UDP loopback (pymavlink), answering every ATTITUDE frame with a GUIDED
SET_POSITION_TARGET_LOCAL_NED from a fixed plan (take off, three waypoints), so the simulated
flight does not depend on the wall clock. sim_vehicle writes the tlog (``--tlog``) and the true
state (``--truth``). Two logs are recorded:

- ``sim-guided-20hz``: telemetry at 20 Hz (ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
  SERVO_OUTPUT_RAW), sensor noise on, seed 1, 30 s;
- ``sim-guided-4hz-sysid7``: the default 4 Hz telemetry, system id 7, seed 2, 20 s (for vehicle
  selection and low rates).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SAMPLES = ROOT / "mavobs" / "data"

#: (start s of sim time, north, east, down) position targets, NED metres
PLAN = ((0.0, 0.0, 0.0, -4.0), (8.0, 6.0, -4.0, -5.0), (15.0, 0.0, 4.0, -3.0), (22.0, -3.0, 0.0, -6.0))
POS_ONLY = 0b0000_1111_1111_1000   # ignore velocity, acceleration, yaw, yaw rate


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def target(t_s: float) -> tuple[float, float, float]:
    cur = PLAN[0]
    for p in PLAN:
        if t_s >= p[0]:
            cur = p
    return cur[1:]


def record(name: str, duration_s: float, stream_hz: float, sysid: int, seed: int) -> None:
    where = SAMPLES if name == "sim-guided-20hz" else HERE   # the 20 Hz log ships in the package
    tlog, truth = where / f"{name}.tlog", where / f"{name}-truth.csv"
    port = free_port()
    cmd = [sys.executable, "-m", "sim_vehicle", "--out", f"udpout:127.0.0.1:{port}", "--lockstep",
           "--lockstep-timeout", "2", "--duration", str(duration_s), "--tlog", str(tlog),
           "--truth", str(truth), "--truth-rate", "25", "--stream-rate", str(stream_hz),
           "--sysid", str(sysid), "--seed", str(seed), "--quiet",
           # as the shipped logs were recorded (before sim_vehicle's defaults became ArduCopter
           # 4.x's): ready from boot, the positions before ATTITUDE; a recording is reproducible
           "--ekf-warmup", "0", "--msg-order", "position-first"]
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, dialect="ardupilotmega")
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        t0_ms = None
        stage = 0
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            m = gcs.recv_match(type="ATTITUDE", blocking=True, timeout=0.5)
            if m is None:
                continue
            tb = m.time_boot_ms
            t0_ms = tb if t0_ms is None else t0_ms
            t = (tb - t0_ms) / 1000.0
            if stage == 0:
                gcs.mav.set_mode_send(sysid, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)  # GUIDED
                stage = 1
            elif stage == 1 and t >= 0.5:
                gcs.mav.command_long_send(sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                          1, 0, 0, 0, 0, 0, 0)
                stage = 2
            elif stage == 2 and t >= 1.0:
                gcs.mav.command_long_send(sysid, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0,
                                          0, 0, 0, 0, 0, 0, 4.0)
                stage = 3
            n, e, d = target(t) if stage == 3 and t >= 6.0 else (0.0, 0.0, -4.0)
            gcs.mav.set_position_target_local_ned_send(
                tb, sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, n, e, d, 0, 0, 0, 0, 0, 0, 0, 0)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        gcs.close()
    print(f"{tlog.name}: {tlog.stat().st_size} bytes; {truth.name}: {truth.stat().st_size} bytes")


if __name__ == "__main__":
    record("sim-guided-20hz", 30.0, 20.0, 1, 1)
    record("sim-guided-4hz-sysid7", 20.0, 4.0, 7, 2)
