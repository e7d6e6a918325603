"""End-to-end: sim_vehicle flying ArduPilot's QUAD X (``--frame x``, FRAME_TYPE 1) in real time,
a pilot client flying it through roll, pitch and yaw over one UDP port, ``mavobs run
--monitor`` on another with servo inputs: the companion reads FRAME_CLASS/FRAME_TYPE, says so
once, and its input torques match the sim's true torques; the papers' "+" mixing applied to
the same SERVO_OUTPUT_RAW does not. Every wait is bounded."""

import math
import threading
import time

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.report import Console
from mavobs.companion.score import read_csv
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import SimProcess, free_udp_port
from mavobs.mavlink import frames
from mavobs.mavlink.measurement import inputs_from_servo
from mavobs.model.params import load_vehicle

pytestmark = pytest.mark.e2e

GUIDED = 4
FLIGHT_S = 9.0            # manoeuvres after take-off (sim time, real time x1)
MONITOR_S = 12.0          # the monitor's --duration (telemetry time)
BIN_S = 0.2               # torques compared as means over these windows


def _wait(conn, mtype, timeout, cond=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.2)
        if m is not None and (cond is None or cond(m)):
            return m
    raise AssertionError(f"pilot: no {mtype} within {timeout} s")


def _command(conn, cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return _wait(conn, "COMMAND_ACK", 10, cond=lambda m: m.command == cmd).result


def _pilot(url, out: dict):
    """Take off to 3 m, then roll, pitch and yaw with SET_ATTITUDE_TARGET at 25 Hz."""
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    try:
        _wait(conn, "HEARTBEAT", 30)
        ok = mavlink2.MAV_RESULT_ACCEPTED
        assert _command(conn, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                        mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / 20) == ok
        assert _command(conn, mavlink2.MAV_CMD_DO_SET_MODE,
                        mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED) == ok
        assert _command(conn, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ok
        assert _command(conn, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == ok
        _wait(conn, "LOCAL_POSITION_NED", 30, cond=lambda m: m.z < -2.9)
        mask = (mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
        t0 = time.monotonic()
        while (t := time.monotonic() - t0) < FLIGHT_S:
            roll = 0.25 * math.sin(2 * math.pi * 0.4 * t)
            pitch = 0.2 * math.sin(2 * math.pi * 0.3 * t + 1.0)
            yaw = 1.2 * math.sin(2 * math.pi * 0.2 * t)
            q = [float(c) for c in frames.quat_from_euler(roll, pitch, yaw)]
            conn.mav.set_attitude_target_send(0, 1, 1, mask, q, 0.0, 0.0, 0.0, 0.5)
            while conn.recv_match(blocking=False) is not None:
                pass
            time.sleep(0.04)
        out["flown"] = True
    except Exception as exc:          # reported by the test, not lost in the thread
        out["error"] = repr(exc)
    finally:
        conn.close()


def _servo_log(path):
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    rows = []
    while True:
        m = log.recv_match(type="SERVO_OUTPUT_RAW")
        if m is None:
            return rows
        if m.get_srcSystem() == 1:
            rows.append(m)


def _rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def _bin_means(t, y, edges):
    """Mean of y over each [edges[k], edges[k+1]) (NaN where empty)."""
    k = np.digitize(t, edges) - 1
    out = np.full(len(edges) - 1, np.nan)
    for i in range(len(edges) - 1):
        sel = (k == i) & np.isfinite(y)
        if sel.any():
            out[i] = y[sel].mean()
    return out


def test_monitor_of_an_x_frame_uses_the_x_mixer_from_frame_type(tmp_path):
    truth_csv, tlog, mlog = tmp_path / "truth.csv", tmp_path / "sim.tlog", tmp_path / "monitor.csv"
    pilot_port, mon_port = free_udp_port(), free_udp_port()
    sim = SimProcess(["--out", f"udpout:127.0.0.1:{mon_port}", "--ekf-warmup", "0", "--frame", "x", "--seed", "4", "--no-noise",
                      "--truth", str(truth_csv), "--truth-rate", "200", "--tlog", str(tlog)],
                     port=pilot_port, log_path=str(tmp_path / "sim.log"))
    opts = SessionOptions(url=f"udpin:127.0.0.1:{mon_port}", observer="hgo", control=False,
                          inputs="servo", duration_s=MONITOR_S, quiet=True, log=str(mlog),
                          heartbeat_timeout_s=30.0, frame="auto")   # --frame auto: read FRAME_*
    console = Console(quiet=True)
    session = Session(opts, console=console)
    out: dict = {}
    pilot = threading.Thread(target=_pilot, args=(sim.url, out), daemon=True)
    with sim:
        pilot.start()
        res = session.run()
        pilot.join(timeout=60)
    assert not pilot.is_alive() and out.get("flown"), out
    assert res.exit_code == 0, console.events
    said = [e for e in console.events if "FRAME_TYPE" in e]
    assert len(said) == 1 and "FRAME_CLASS 1 FRAME_TYPE 1 (QUAD/X)" in said[0], said
    assert session.loop.vehicle.frame == "x"

    truth = read_csv(str(truth_csv))
    tt = truth["t_s"]
    air = truth["z"] > 1.0
    names = ("tau_x_nm", "tau_y_nm", "tau_z_nm")
    # the servo outputs are the rotor commands (100 Hz, PWM in whole us), the truth the lagging
    # rotors: compare 0.2 s means (the manoeuvres). Sensor noise is off: with it, the 400 Hz
    # rate loop's torque jitter sampled at 100 Hz blurs the means (error ~30 % instead of ~15 %)
    log = read_csv(str(mlog))
    edges = np.arange(max(tt[air][0], log["t_s"][0]) + 0.5, min(tt[air][-1], log["t_s"][-1]) - 0.5, BIN_S)
    assert len(edges) > 20, len(edges)                           # at least 4 s of flight monitored
    true_b = {n: _bin_means(tt, truth[n], edges) for n in names}
    size = {n: _rms(true_b[n]) for n in names}

    def error(t_s, u):
        """rms (over the bins) of the input torques u (N, 5) minus the truth."""
        out = {}
        for i, n in enumerate(names):
            a = _bin_means(t_s, u[:, 1 + i], edges)
            ok = np.isfinite(a) & np.isfinite(true_b[n])
            assert ok.sum() > 0.8 * len(edges), (n, ok.sum())
            out[n] = _rms(a[ok] - true_b[n][ok])
        return out

    # what the monitor fed its observer (servo outputs through the X mixer of FRAME_TYPE 1)
    u_log = np.column_stack([log[f"u_{n}"] for n in ("thrust_n", *names, "omega_r_rad_s")])
    err_mon = error(log["t_s"], u_log)
    # the same SERVO_OUTPUT_RAW (the sim's tlog) through ArduPilot's X and the papers' "+"
    servo = _servo_log(tlog)
    t_s = np.array([m.time_usec * 1e-6 for m in servo])
    veh = load_vehicle("ekbf_smc")
    err = {frame: error(t_s, np.array([inputs_from_servo(m, veh.replace(frame=frame), 0.65) for m in servo]))
           for frame in ("x", "plus")}
    report = f"truth rms {size}, monitor err {err_mon}, tlog err {err}"
    for n in names:
        assert size[n] > 3e-3, report                              # the flight did move each axis
        assert err["x"][n] < 0.35 * size[n], report                # X mixer: the sim's torques
        assert err_mon[n] < 0.35 * size[n], report                 # and the monitor used it
        assert err["x"][n] < 0.4 * err["plus"][n], report          # "+" mixer: wrong torques
