"""`mavobs run --arm`, as a user runs it, against an emulator that behaves like an ArduCopter
4.x that has just booted (sim-vehicle --ekf-warmup 42: the 4.7 SITL's 42 s to its EKF origin,
arming refused with "Arm: ..." and "PreArm: ..." texts, no position until then): the
companion waits, says what for, arms once the autopilot is ready and flies. A refusal that
needs a person (a safety switch) ends it at once, in the autopilot's words."""

import json
import socket
import subprocess
import sys
import time

import pytest

from mavobs.companion.simproc import SimProcess, free_udp_port
from tests.companion.mavobs_proc import default_signals

pytestmark = pytest.mark.e2e


def _run(sim, *extra, timeout=240):
    argv = [sys.executable, "-m", "mavobs", "run", "--connect", sim.url, "--quiet", "--json",
            "--heartbeat-timeout", "60", *extra]
    with default_signals():
        r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    return r, (json.loads(r.stdout) if r.stdout.strip() else {})


def _bound(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return False
    except OSError:
        return True
    finally:
        s.close()


def test_arms_after_the_ekf_warm_up_and_flies(tmp_path):
    """The companion is up first (as on a vehicle whose companion boots faster), so it meets
    the autopilot's whole warm-up."""
    port = free_udp_port()
    argv = [sys.executable, "-m", "mavobs", "run", "--connect", f"udpin:127.0.0.1:{port}", "--quiet",
            "--json", "--heartbeat-timeout", "120", "--arm", "--mission", "hold@3", "--thrust-expo", "1"]
    with default_signals():
        p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not _bound(port):
            assert p.poll() is None and time.monotonic() < deadline, "mavobs run never listened"
            time.sleep(0.1)
        with SimProcess(["--lockstep", "--seed", "4", "--stream-rate", "0", "--ekf-warmup", "42"],
                        port=port, log_path=str(tmp_path / "sim.log")):
            out, err = p.communicate(timeout=240)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    doc = json.loads(out) if out.strip() else {}
    ev = " | ".join(doc.get("events", []))
    assert p.returncode == 0, (err[-2000:], ev)
    # it said what it waits for: the readiness it read (SYS_STATUS, EKF_STATUS_REPORT) or, when
    # none came within its first wait (a loaded machine: the emulator starts its streams late),
    # the refusal of its first attempt in the autopilot's words
    waits = [e for e in doc["events"] if e.startswith("waiting for the autopilot to be ready to arm")
             or e.startswith("arming not accepted yet")]
    assert waits and any(w in waits[0] for w in ("EKF", "pre-arm", "waiting for home")), ev
    assert "armed" in doc["events"] and "landed and disarmed" in doc["events"], ev
    # it armed once the EKF had its origin: the mission starts after 42 s of autopilot time
    hold = [ph["t_start_s"] for ph in doc["phases"] if ph["name"] == "hold"]
    assert hold and hold[0] > 42.0, doc["phases"]
    assert "refused" not in " ".join(doc["faults"]), doc["faults"]


def test_a_safety_switch_ends_the_arming_at_once_in_the_autopilots_words(tmp_path):
    with SimProcess(["--lockstep", "--seed", "4", "--stream-rate", "0",
                     "--prearm-fail", "Hardware safety switch"],
                    log_path=str(tmp_path / "sim.log")) as sim:
        t0 = time.monotonic()
        r, doc = _run(sim, "--arm", "--mission", "hold@3", "--thrust-expo", "1", "--arm-timeout", "120")
        took = time.monotonic() - t0
    assert r.returncode == 4, (r.stderr[-2000:], doc.get("events"))
    err = r.stderr.strip().splitlines()[-1]
    assert "Hardware safety switch" in err and "needs a person" in err, err
    assert "Traceback" not in r.stderr
    assert took < 60, took                  # not the 120 s --arm-timeout
