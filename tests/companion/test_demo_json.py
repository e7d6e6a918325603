"""`mavobs demo --autopilot ardupilot-json BINARY` as a user runs it (a child process), with a fake
firmware: a Python script in an ArduPilot-like tree (build/sitl/bin/arducopter beside
Tools/autotest/default_params/copter.parm) that does what ArduCopter SITL does at the process
level, as libraries/AP_HAL_SITL reads at 4.7.0-dev: it prints ``SERIAL0 on TCP port 5760+10I``
and ``Waiting for connection``, serves TCP there, sends servo packets to UDP 9002+10I (the JSON
backend) and reads the replies, and sends HEARTBEATs as an ArduCopter.

What these prove: the demo starts sim-vehicle --physics json on the firmware's port and the
firmware with --model JSON:127.0.0.1, --speedup, the defaults file found in its tree, -I, in
OUT_DIR/firmware; connects the companion over TCP; names a firmware that dies (at once: exit 2;
in the flight: exit 3, its exit code and last line); stops both processes on SIGTERM and on
those deaths. What they cannot: that the real firmware boots, arms and flies on the backend
(its EKF, its controllers, the frames and motor order in flight) -- that is the manual check
in docs/json_backend.md; the backend's contract is tests/sim_vehicle/test_json_backend.py's.
"""

import json
import os
import random
import signal
import socket
import subprocess
import sys
import time

import pytest

from mavobs.companion import firmware

from .mavobs_proc import finish, read_until, spawn

pytestmark = pytest.mark.e2e

#: wall seconds for the demo to get as far as a test needs on a loaded 2-core machine (its
#: kernels and the backend's may compile, 7-41 s cold): the bound, not a figure checked
START_S = 600.0

FAKE = r'''
import json, os, socket, struct, sys, time
from pymavlink.dialects.v20 import ardupilotmega as m

argv = sys.argv[1:]
mode = os.environ.get("FAKE_FW_MODE", "serve")
status = {"argv": argv, "cwd": os.getcwd(), "pid": os.getpid(), "connected": False, "replies": 0}
def save():
    with open("fake_fw.json.part", "w") as f:
        json.dump(status, f)
    os.replace("fake_fw.json.part", "fake_fw.json")
save()
if mode == "die":
    print("fake firmware: I am not ArduCopter", flush=True)
    sys.exit(1)
inst = int(argv[argv.index("-I") + 1])
port, jport = 5760 + 10 * inst, 9002 + 10 * inst
srv = socket.socket()
srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
srv.bind(("127.0.0.1", port))
srv.listen(1)
print(f"bind port {port} for SERIAL0", file=sys.stderr, flush=True)
print(f"SERIAL0 on TCP port {port}", file=sys.stderr, flush=True)
print("Waiting for connection ....", flush=True)
conn, _ = srv.accept()
status["connected"] = True
save()
udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
udp.settimeout(5.0)
first = None
for k in range(50):               # the JSON side: motors at rest, one reply per frame
    udp.sendto(struct.pack("<HHI16H", 18458, 1200, k, *([1000] * 16)), ("127.0.0.1", jport))
    try:
        data, _ = udp.recvfrom(4096)
    except socket.timeout:
        continue
    status["replies"] += 1
    first = first or json.loads(data.decode())
status["first_reply"] = first
save()
mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
t0 = time.monotonic()
die_after = float(os.environ.get("FAKE_FW_DIE_AFTER", "1e9"))
while time.monotonic() - t0 < die_after:
    hb = mav.heartbeat_encode(m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, m.MAV_STATE_STANDBY)
    try:
        conn.sendall(hb.pack(mav))
    except OSError:
        break
    time.sleep(0.5)
print("fake firmware: stopping as the test asked", flush=True)
sys.exit(7)
'''


def _fake_tree(tmp_path):
    root = tmp_path / "ardupilot"
    binary = root / "build" / "sitl" / "bin" / "arducopter"
    binary.parent.mkdir(parents=True)
    binary.write_text(f"#!{sys.executable}\n{FAKE}")
    binary.chmod(0o755)
    parm = root / firmware.DEFAULTS_REL
    parm.parent.mkdir(parents=True)
    parm.write_text("FRAME_CLASS 1\nFRAME_TYPE 0\n")
    return binary, parm


def _free_instance():
    """An -I whose TCP and UDP ports are free now (seeded draws; a taken one is skipped)."""
    rng = random.Random(14)
    for _ in range(200):
        inst = rng.randrange(100, 256)
        try:
            firmware.check_ports_free(inst)
            return inst
        except firmware.UserError:
            continue
    pytest.skip("no free SITL instance ports")


def _start(tmp_path, binary, inst, mode, extra=(), **env):
    out = tmp_path / "out"
    e = dict(os.environ, FAKE_FW_MODE=mode, **{k: str(v) for k, v in env.items()})
    argv = [sys.executable, "-m", "mavobs", "demo", "--autopilot", "ardupilot-json", str(binary),
            "--instance", str(inst), "--out-dir", str(out), "--quiet", *extra]
    return spawn(argv, env=e), out


def _status(out):
    try:
        with open(out / "firmware" / "fake_fw.json") as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _wait(cond, timeout_s, p=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        if p is not None and p.poll() is not None:
            return cond()
        time.sleep(0.1)
    return cond()


def _gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:       # a zombie not yet reaped by its parent counts as gone
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] == "Z"
    except OSError:
        return True


def _ports_free(inst):
    try:
        firmware.check_ports_free(inst)
        return True
    except firmware.UserError:
        return False


def _backend_pid(out):
    """The physics backend's pid from /proc (a python -m sim_vehicle with our out dir's truth)."""
    want = str(out / "truth.csv")
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    cmd = f.read().split(b"\0")
            except OSError:
                continue
            if b"sim_vehicle" in cmd and want.encode() in cmd:
                return int(d)
    return None


def test_a_script_that_dies_at_once_is_one_line_exit_2_and_both_are_gone(tmp_path):
    binary, _ = _fake_tree(tmp_path)
    inst = _free_instance()
    p, out = _start(tmp_path, binary, inst, "die")
    try:
        stdout, err = finish(p, START_S)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 2, (stdout, err)
    line = err.strip().splitlines()
    assert len(line) == 1, err
    assert str(binary) in line[0] and "exited with code 1" in line[0], line[0]
    assert "fake firmware: I am not ArduCopter" in line[0] and "./waf copter" in line[0]
    st = _status(out)
    assert st is not None and _gone(st["pid"])
    assert _ports_free(inst) and _backend_pid(out) is None
    assert "physics json: listening" in (out / "physics.log").read_text()


def test_the_firmware_is_started_as_sitl_and_its_death_in_flight_is_named(tmp_path):
    binary, parm = _fake_tree(tmp_path)
    inst = _free_instance()
    p, out = _start(tmp_path, binary, inst, "serve", extra=("--speedup", "2"), FAKE_FW_DIE_AFTER=4)
    try:
        stdout, err = finish(p, START_S)
    finally:
        if p.poll() is None:
            p.kill()
    st = _status(out)
    assert st is not None, (stdout, err)
    argv = st["argv"]
    assert argv[argv.index("--model") + 1] == "JSON:127.0.0.1"
    assert argv[argv.index("--speedup") + 1] == "2"
    assert argv[argv.index("--defaults") + 1] == str(parm)
    assert argv[argv.index("-I") + 1] == str(inst) and "-w" in argv
    assert os.path.realpath(st["cwd"]) == os.path.realpath(out / "firmware")
    # the backend listened on the firmware's JSON port and answered its frames
    assert st["connected"] and st["replies"] >= 45, st
    r = st["first_reply"]
    assert r["imu"]["accel_body"][2] == pytest.approx(-9.81, abs=0.05) and "quaternion" in r
    # its death is the demo's last line: exit code and last words, exit 3 as for a lost autopilot
    assert p.returncode == 3, (stdout, err)
    last = err.strip().splitlines()[-1]
    assert "exited with code 7" in last and "fake firmware: stopping as the test asked" in last, err
    assert _gone(st["pid"]) and _ports_free(inst) and _backend_pid(out) is None
    assert "autopilot 1/1 on tcp:127.0.0.1:" in stdout + err or "autopilot 1/1" in (stdout + err), (stdout, err)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_while_the_firmware_runs_stops_both(tmp_path, sig, code):
    binary, _ = _fake_tree(tmp_path)
    inst = _free_instance()
    p, out = _start(tmp_path, binary, inst, "serve")
    try:
        st = _wait(lambda: (_status(out) or {}).get("first_reply") and _status(out), START_S, p)
        assert st, (p.poll(), _status(out))
        backend = _backend_pid(out)
        assert backend is not None
        lines = []
        # the companion has connected and waits on the firmware (heartbeats only, no position)
        read_until(p, lines, "autopilot 1/1", 60)
        p.send_signal(sig)
        stdout, err = finish(p, 120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == code, (lines, stdout, err)
    assert _wait(lambda: _gone(st["pid"]) and _gone(backend), 10), "a child outlived the demo"
    assert _ports_free(inst)
