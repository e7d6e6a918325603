"""``sim-vehicle --physics json`` against ArduPilot's JSON SITL contract (libraries/SITL/examples/JSON/
readme.md, SIM_JSON.cpp), with this test playing the firmware's side over real loopback UDP: servo
packets (magic 18458, frame_rate, frame_count, pwm[16]) to the backend run as a subprocess, its JSON
lines read back the way SIM_JSON.cpp's parse_sensors reads them. No firmware needed."""

from __future__ import annotations

import json
import math
import os
import re
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from mavobs.model import mixing
from mavobs.model.params import DEFAULT_VEHICLE, load_vehicle
from sv_helpers import free_udp_port

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
V = load_vehicle(DEFAULT_VEHICLE)
G = V.g_m_s2
EXPO = mixing.ARDUCOPTER_THST_EXPO
#: the PWM at which the four rotors together carry the weight (the plant's motor law)
HOVER_PWM = 1000.0 + 1000.0 * float(mixing.actuator_from_thrust_fraction(V.hover_throttle, EXPO))

NUM = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf|nan)"
KEYS = [("", "timestamp", 1, True), ("imu", "gyro", 3, True), ("imu", "accel_body", 3, True),
        ("", "position", 3, True), ("", "attitude", 3, False), ("", "quaternion", 4, False),
        ("", "velocity", 3, True), ("", "rng_1", 1, False)]


def parse_like_sitl(line: str) -> dict:
    """SIM_JSON.cpp parse_sensors: strstr the section, skip it and one char, strstr the key, skip
    it and two chars ('":'), then atof or sscanf("[%f, %f, %f]") right there."""
    out = {}
    for sec, key, n, required in KEYS:
        p = line.find(sec)
        if p < 0:
            assert not required, sec
            continue
        p += len(sec) + 1
        p = line.find(key, p)
        if p < 0:
            assert not required, key
            continue
        p += len(key) + 2
        if n == 1:
            m = re.match(r"\s*" + NUM, line[p:])
            assert m, f"{key}: atof finds no number at {line[p:p + 20]!r}"
            out[key] = float(m.group(1))
        else:
            m = re.match(r"\[\s*" + r",\s*".join([NUM] * n), line[p:])
            assert m, f"{key}: sscanf('[%f, ...') fails at {line[p:p + 20]!r} (SITL: 'Failed to parse')"
            out[key] = [float(v) for v in m.groups()]
    assert "attitude" in out or "quaternion" in out
    return out


class Backend:
    """The backend as a subprocess and a firmware-side client socket."""

    def __init__(self, *extra, wait=20.0):
        self.port = free_udp_port()
        env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sim_vehicle", "--physics", "json", "--json-port", str(self.port),
             "--json-wait", str(wait), *extra], cwd=ROOT, env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self._wait_listening()

    def _wait_listening(self):
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                raise AssertionError("backend exited: " + self.proc.stderr.read())
            if "listening on udp" in line:
                return
        raise AssertionError("backend never listened")

    def raw(self, data: bytes, expect_reply=True):
        self.sock.sendto(data, ("127.0.0.1", self.port))
        if not expect_reply:
            return None
        data, _ = self.sock.recvfrom(65536)
        return data

    def send(self, count, pwm, rate=400):
        pwm = list(pwm) + [0] * (16 - len(pwm))
        reply = self.raw(struct.pack("<HHI16H", 18458, rate, count, *[int(round(p)) for p in pwm]))
        text = reply.decode()
        assert text.startswith("\n") and text.endswith("\n") and text.count("\n") == 2
        st = json.loads(text)
        parsed = parse_like_sitl(text.strip())
        assert parsed["position"] == pytest.approx(st["position"], rel=1e-6, abs=1e-6)
        return st

    def stop(self) -> tuple[int, str, str]:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            out, err = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        self.sock.close()
        return self.proc.returncode, out, err


@pytest.fixture
def backend():
    started = []

    def start(*extra, **kw):
        b = Backend(*extra, **kw)
        started.append(b)
        return b
    yield start
    for b in started:
        b.stop()


def fly(b, n, pwm, count0, rate=400):
    st = None
    for i in range(n):
        st = b.send(count0 + i, pwm, rate)
    return st, count0 + n


def test_at_rest_specific_force_is_minus_g_on_frd_z_and_one_step_per_packet(backend):
    b = backend("--frame", "plus_ardupilot")
    st = b.send(0, [1000] * 4)
    assert st["timestamp"] == pytest.approx(0.0025, abs=1e-12)
    assert st["imu"]["accel_body"] == pytest.approx([0.0, 0.0, -G], abs=1e-12)
    assert st["imu"]["gyro"] == pytest.approx([0, 0, 0], abs=1e-12)
    assert st["position"] == st["velocity"] == [0.0, 0.0, 0.0]
    assert st["quaternion"] == pytest.approx([1, 0, 0, 0])
    for k in range(1, 400):
        st = b.send(k, [1000] * 4)
        assert st["timestamp"] == pytest.approx((k + 1) * 0.0025, abs=1e-9)
    # 1200 Hz (SITL's default SIM_RATE_HZ): 833/834 us steps, exact on average
    t0 = st["timestamp"]
    st, _ = fly(b, 1200, [1000] * 4, 400, rate=1200)
    assert st["timestamp"] == pytest.approx(t0 + 1.0, abs=1e-9)
    assert st["imu"]["accel_body"][2] == pytest.approx(-G)


def test_hover_pwm_is_the_equilibrium_and_every_axis_has_its_sign(backend, tmp_path):
    truth = tmp_path / "T.csv"
    b = backend("--frame", "plus_ardupilot", "--truth", str(truth), "--truth-rate", "400")
    # on the ground just below the hover PWM (whole us) it does not leave the ground, 1 us above it does
    st, c = fly(b, 400, [math.floor(HOVER_PWM)] * 4, 0)
    assert st["position"][2] == 0.0
    st, c = fly(b, 100, [math.ceil(HOVER_PWM)] * 4, c)
    assert st["position"][2] < 0.0
    # 10 % above: it climbs (NED down negative), the accelerometer reads the thrust
    st, c = fly(b, 400, [HOVER_PWM * 1.1] * 4, c)
    assert st["position"][2] < -0.2 and st["velocity"][2] < -0.2
    assert abs(st["position"][0]) < 1e-9 and abs(st["position"][1]) < 1e-9
    # back to the hover PWM in the air: thrust = weight, so the vertical specific force is -g
    # plus the quadratic drag of the climb (0.5 rho A Cd v^2 / m) and the vertical acceleration
    # is that drag alone
    k_drag = 0.5 * V.air_density_kg_m3 * V.drag_area_m2 * V.drag_cd[2] / V.mass_kg
    st, c = fly(b, 80, [HOVER_PWM] * 4, c)
    vd = st["velocity"][2]
    assert vd < -1.0
    assert st["imu"]["accel_body"][2] == pytest.approx(-G + k_drag * vd * vd, abs=0.03)
    st2, c = fly(b, 4, [HOVER_PWM] * 4, c)
    acc_d = (st2["velocity"][2] - vd) / 0.01
    assert acc_d == pytest.approx(k_drag * vd * vd, abs=0.03)
    assert acc_d == pytest.approx(st2["imu"]["accel_body"][2] + G, abs=0.03)

    def step(motors, n=40):
        nonlocal c
        pwm = [HOVER_PWM] * 4
        for m in motors:
            pwm[m - 1] += 40
        s, c = fly(b, n, pwm, c)
        return s
    # plus_ardupilot (AP_MotorsMatrix QUAD/PLUS): 1 right CCW, 2 left CCW, 3 front CW, 4 back CW
    s = step([1])             # more thrust on the right: rolls left
    assert s["imu"]["gyro"][0] < -0.1 and s["attitude"][0] < 0
    assert abs(s["imu"]["gyro"][1]) < 0.05 * abs(s["imu"]["gyro"][0])   # gyroscopic coupling only
    b.send(c, [1000] * 4)     # a frame count going back to 0: reset
    st = b.send(0, [1000] * 4)
    assert st["timestamp"] == pytest.approx(0.0025) and st["position"] == [0.0, 0.0, 0.0]
    c = 1
    st, c = fly(b, 400, [HOVER_PWM * 1.1] * 4, c)
    s = step([3])             # more on the front: nose up, pitch and pitch rate positive (FRD)
    assert s["imu"]["gyro"][1] > 0.1 and s["attitude"][1] > 0
    assert abs(s["imu"]["gyro"][0]) < 0.05 * abs(s["imu"]["gyro"][1])
    st, c = fly(b, 1, [1000] * 4, c)
    st = b.send(0, [1000] * 4)
    c = 1
    st, c = fly(b, 400, [HOVER_PWM * 1.1] * 4, c)
    s = step([1, 2], n=200)   # the CCW pair: yaw right, positive in NED, no roll or pitch
    assert s["imu"]["gyro"][2] > 0.05 and s["attitude"][2] > 0
    assert abs(s["imu"]["gyro"][0]) < 1e-3 and abs(s["imu"]["gyro"][1]) < 1e-3
    q = s["quaternion"]       # [w, x, y, z] of the same attitude: yaw = atan2(2(wz + xy), 1 - 2(y^2 + z^2))
    assert math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2)) == \
        pytest.approx(s["attitude"][2], abs=1e-9)
    code, out, err = b.stop()
    assert "resets=2" in out
    rows = truth.read_text().splitlines()
    head = rows[0].split(",")
    last = dict(zip(head, rows[-1].split(",")))
    # truth is the model frame (NWU, FLU): psi positive left = -yaw (NED)
    assert float(last["psi"]) == pytest.approx(-s["attitude"][2], abs=1e-6)
    assert float(last["z"]) == pytest.approx(-s["position"][2], abs=1e-6)


def test_x_frame_motor_order(backend):
    b = backend("--frame", "x")
    st, c = fly(b, 400, [HOVER_PWM * 1.1] * 4, 0)
    pwm = [HOVER_PWM] * 4
    pwm[0] += 40              # QUAD/X motor 1 front-right: rolls left, pitches up
    s, c = fly(b, 40, pwm, c)
    assert s["imu"]["gyro"][0] < -0.05 and s["imu"]["gyro"][1] > 0.05


def test_repeated_frame_is_answered_again_without_a_step(backend):
    b = backend()
    fly(b, 10, [1500] * 4, 0)
    a = b.raw(struct.pack("<HHI16H", 18458, 400, 10, *([1600] * 4 + [0] * 12)))
    again = b.raw(struct.pack("<HHI16H", 18458, 400, 10, *([1900] * 4 + [0] * 12)))
    assert again == a
    nxt = b.send(11, [1600] * 4)
    assert nxt["timestamp"] == pytest.approx(json.loads(a)["timestamp"] + 0.0025)
    code, out, _ = b.stop()
    assert "repeats=1" in out and "frames=12" in out


def test_deterministic_with_wind_turbulence_and_seed(backend):
    seq = [[1000 + (37 * k + 11 * m) % 900 for m in range(4)] for k in range(300)]
    replies = []
    for _ in range(2):
        b = backend("--wind", "5,270,1.0", "--seed", "3", "--gust", "1,0,0,0.2,0.3")
        replies.append([b.raw(struct.pack("<HHI16H", 18458, 400, k, *(p + [0] * 12))) for k, p in enumerate(seq)])
        b.stop()
    assert replies[0] == replies[1]


def test_wrong_magic_is_counted_and_dropped(backend):
    b = backend()
    assert b.raw(struct.pack("<HHI16H", 1234, 400, 0, *([1000] * 16)), expect_reply=False) is None
    with pytest.raises(socket.timeout):
        b.sock.recvfrom(4096)
    st = b.send(0, [1000] * 4)
    assert st["timestamp"] == pytest.approx(0.0025)
    code, out, err = b.stop()
    assert "magic 1234" in err and len(err.strip().splitlines()) == 1
    assert "bad_magic=1" in out


def test_32_channel_packets(backend):
    b = backend()
    reply = b.raw(struct.pack("<HHI32H", 29569, 400, 0, *([1000] * 32)))
    assert json.loads(reply)["imu"]["accel_body"][2] == pytest.approx(-G)


def test_frame_rate_too_low_exits_2(backend):
    b = backend()
    b.sock.sendto(struct.pack("<HHI16H", 18458, 50, 0, *([1000] * 16)), ("127.0.0.1", b.port))
    b.proc.wait(timeout=20)
    code, out, err = b.stop()
    assert code == 2
    assert "frame_rate is 50 Hz" in err and "SIM_RATE_HZ" in err and len(err.strip().splitlines()) == 1


def test_nothing_arriving_exits_2_and_says_what_to_start(backend):
    b = backend(wait=1.0)
    t0 = time.monotonic()
    code = b.proc.wait(timeout=20)
    assert time.monotonic() - t0 < 10
    _, out, err = b.stop()
    assert code == 2 and "nothing arrived" in err and "--model JSON:127.0.0.1" in err
    assert len(err.strip().splitlines()) == 1


def test_port_in_use_exits_2(tmp_path):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        r = subprocess.run([sys.executable, "-m", "sim_vehicle", "--physics", "json", "--json-port", str(port)],
                           cwd=ROOT, capture_output=True, text=True, timeout=60)
    finally:
        s.close()
    assert r.returncode == 2
    assert f"127.0.0.1:{port}" in r.stderr and "in use" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_mavlink_options_are_refused():
    r = subprocess.run([sys.executable, "-m", "sim_vehicle", "--physics", "json", "--lockstep"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--lockstep does not apply" in r.stderr


def test_reply_fields_equal_the_wire_conversions_at_any_attitude():
    """The written-out NED/FRD conversions of JsonPlant.state are sim_vehicle.wire's (the reference,
    also used by the MAVLink emulator's telemetry), to rounding, at random states."""
    from sim_vehicle.json_backend import JsonPlant

    jp = JsonPlant(V.replace(frame="plus_ardupilot"))
    rng = np.random.default_rng(7)
    for _ in range(500):
        jp.plant.x[:] = rng.uniform(-3, 3, 12)
        jp.plant.x[7] = rng.uniform(-1.5, 1.5)
        jp.acc[:] = rng.uniform(-5, 5, 3)
        a, b = jp.state(), jp.state_via_wire()
        for k in ("position", "velocity", "attitude", "quaternion"):
            assert a[k] == pytest.approx(b[k], abs=1e-12), k
        for k in ("gyro", "accel_body"):
            assert a["imu"][k] == pytest.approx(b["imu"][k], abs=1e-12), k
        assert all(type(v) is float for v in a["imu"]["accel_body"] + a["quaternion"] + a["position"])
        parse_like_sitl(jp.reply().decode().strip())


def _qmul(a, b):
    return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]]


def _rot(q, v):
    """Body FRD vector -> earth NED by the quaternion [w, x, y, z]."""
    w, x, y, z = q
    p = _qmul(_qmul(q, [0.0, *v]), [w, -x, -y, -z])
    return np.array(p[1:])


def test_position_velocity_attitude_and_imu_agree_over_many_steps(backend):
    """What an INS does with the replies: velocity integrates to position, gyro (FRD, q body->NED)
    integrates to the attitude, and R accel_body + g down is the velocity's derivative."""
    b = backend("--frame", "x")
    c = 0
    states = []
    for k in range(1200):
        pwm = [HOVER_PWM * 1.1] * 4 if k < 400 else [HOVER_PWM + 15 * math.sin(k / (20 + 7 * m)) for m in range(4)]
        states.append(b.send(c, pwm))
        c += 1
    dt = 0.0025
    worst = np.zeros(3)
    for s0, s1 in zip(states[480:], states[481:]):   # the motors settled after the switch at 400
        v0, v1 = np.array(s0["velocity"]), np.array(s1["velocity"])
        dp = np.array(s1["position"]) - np.array(s0["position"])
        worst[0] = max(worst[0], np.abs(dp - 0.5 * (v0 + v1) * dt).max())
        a0 = _rot(s0["quaternion"], s0["imu"]["accel_body"]) + [0, 0, G]
        a1 = _rot(s1["quaternion"], s1["imu"]["accel_body"]) + [0, 0, G]
        worst[1] = max(worst[1], np.abs((v1 - v0) / dt - 0.5 * (a0 + a1)).max())
        w = 0.5 * (np.array(s0["imu"]["gyro"]) + np.array(s1["imu"]["gyro"]))
        q_pred = _qmul(s0["quaternion"], [1.0, *(0.5 * w * dt)])
        q1 = s1["quaternion"]
        worst[2] = max(worst[2], min(np.abs(np.array(q_pred) / np.linalg.norm(q_pred) - q1).max(),
                                     np.abs(np.array(q_pred) / np.linalg.norm(q_pred) + q1).max()))
    assert abs(states[-1]["attitude"][0]) + abs(states[-1]["attitude"][1]) > 0.01   # it moved
    assert worst[0] < 1e-5          # m per step
    assert worst[1] < 0.012         # m/s^2 (0.006; the kernel's start-of-step acceleration was 0.023)
    assert worst[2] < 1e-5


def test_bench_json_figure(capsys):
    from mavobs import cli

    assert cli.main(["bench", "sim", "--only-json", "--json-steps", "1000", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)["json_backend"]
    assert res["steps"] == 999 and res["steps_per_s"] > 0 and res["final_alt_m"] > 0.5   # it flew
    assert res["goal_steps_per_s"] == 2000
