"""`mavobs demo` waits for the emulator it started (issue 10 item 2): the quick start failed on
a fresh machine, exit 3 'no autopilot HEARTBEAT ... within 20 s', because the fixed wait
included sim_vehicle compiling its numba kernels (7 s at load 5, 41 s at load 9).

sim_vehicle tells its start-up on a pipe and, held, sends nothing until it is let go; a cold
numba cache (NUMBA_CACHE_DIR: an empty folder) is said to compile and is waited for without a
deadline; a dying emulator is named with its exit code and last line."""

import json
import os
import select
import socket
import subprocess
import sys
import time

import pytest

from mavobs.companion.session import SessionOptions
from mavobs.companion.simproc import SimProcess, run_session_against_sim
from mavobs.mavlink.link import LinkError

pytestmark = pytest.mark.e2e

#: wall seconds for a cold start on a loaded 2-core machine (41 s measured at load 9 for the
#: emulator alone): the bound of these tests, not a figure they check
COLD_S = 600.0


def _wait_state(sim, states, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = sim.poll()
        if st in states or st == "exited":
            return st
        time.sleep(0.05)
    return sim.poll()


def test_a_held_emulator_sends_nothing_until_it_is_let_go(tmp_path):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sim = SimProcess(["--lockstep", "--stream-rate", "0", "--seed", "2"], port=sock.getsockname()[1],
                     log_path=str(tmp_path / "sim.log"), hold=True)
    try:
        sim.start()
        assert _wait_state(sim, ("waiting",), COLD_S) == "waiting", (tmp_path / "sim.log").read_text()
        assert sim.kernel_s is not None and sim.kernels_compiled is not None
        r, _, _ = select.select([sock], [], [], 1.0)
        assert not r, "a held emulator sent a packet"
        sim.go()
        assert _wait_state(sim, ("ready",), 60) == "ready", (tmp_path / "sim.log").read_text()
        r, _, _ = select.select([sock], [], [], 30.0)
        assert r, "no packet after go"
    finally:
        sim.stop()
        sock.close()
    log = (tmp_path / "sim.log").read_text()
    assert "sim-vehicle: kernels " in log and "sim-vehicle: ready" in log, log


def test_an_emulator_dying_at_start_is_named_with_its_code_and_last_line(tmp_path):
    opts = SessionOptions(url="", control=True, mission="hold@5", quiet=True)
    said = []
    with pytest.raises(LinkError) as err:
        run_session_against_sim(opts, ["--lockstep", "--wind", "x"], sim_log=str(tmp_path / "sim.log"),
                                say=said.append)
    msg = str(err.value)
    assert "sim_vehicle exited with code 2" in msg and "--wind 'x'" in msg, msg
    assert "HEARTBEAT" not in msg                      # not the user's link
    assert err.value.session is not None and err.value.session.loop is not None


def _demo(out_dir, env, extra=()):
    return subprocess.run([sys.executable, "-m", "mavobs", "demo", "--helix", "3", "--hold", "6",
                           "--quiet", "--json", "--out-dir", str(out_dir), *extra],
                          capture_output=True, text=True, env=env, timeout=COLD_S + 300)


@pytest.mark.slow
def test_the_demo_on_a_cold_numba_cache_says_so_waits_and_flies(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    r = _demo(tmp_path / "cold", env)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    doc = json.loads(r.stdout)                         # stdout is the document alone
    assert "compiling kernels (first run only" in r.stderr, r.stderr[-3000:]
    assert "mavobs demo:" not in r.stdout and "mavobs run summary" in r.stderr
    assert doc["exit_code"] == 0 and doc["outcome"] == "done"
    assert doc["emulator"]["kernels_compiled"] is True
    sim_log = (tmp_path / "cold" / "sim.log").read_text()
    assert "compiling kernels (first run only" in sim_log and "kernels compiled in" in sim_log, sim_log
    assert set(doc["tracking_rms_m"]) == {"x", "y", "z"}
    assert max(doc["tracking_rms_m"].values()) < 1.0
    assert set(doc["estimate_rms"]) >= {"x_m", "vz_m_s", "phi_rad", "dpsi_rad_s"}
    # a 4 s gust (6 s hold, 2 s in): cut to end with the hold, compensated as a force, and
    # not taken for the hover throttle
    g = doc["gust"]
    assert g["met"] is True and g["duration_s"] == pytest.approx(4.0) and g["force_n"] == 6.0
    hv = doc["companion"]["hover"]
    assert hv["hover_throttle"] == pytest.approx(hv["mot_thst_hover"], rel=0.03)
    assert hv["compensated_force_peak_n"] == pytest.approx(6.0, rel=0.2)
    # (faults are not asserted: a companion starved for 1.5 s on a loaded machine is a
    # 'telemetry stale' event, and that is not what this test is about)
    assert isinstance(doc["faults"], list) and any(e.startswith("autopilot ") for e in doc["events"])

    # the second start loads them from the cache
    r = _demo(tmp_path / "warm", env)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    doc = json.loads(r.stdout)
    assert doc["emulator"]["kernels_compiled"] is False
    assert "kernels loaded from the cache" in (tmp_path / "warm" / "sim.log").read_text()
