"""A real ground station: MAVProxy (from PyPI) connects over UDP, loads the parameters (over
PARAM_REQUEST_LIST, and with its default modules over MAVFTP first, as from a real ArduCopter),
switches to GUIDED and arms, driven by a bounded script on its stdin."""

import re
import select
import shutil
import subprocess
import time

import pytest

from sim_vehicle.params import default_table
from mavobs.model.params import load_vehicle
from sv_helpers import SimProc, free_udp_port

pytestmark = pytest.mark.e2e


def _pump(proc, lines, seconds, until=None):
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        r, _, _ = select.select([proc.stdout], [], [], 0.1)
        if r:
            line = proc.stdout.readline()
            if not line:
                return False
            lines.append(line)
            if until is not None and until in line:
                return True
    return False


@pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy not installed")
def test_mavproxy_loads_params_sets_guided_and_arms():
    port = free_udp_port()
    n_params = len(default_table(load_vehicle("ekbf_smc")))
    mp = subprocess.Popen(["mavproxy.py", f"--master=udpin:127.0.0.1:{port}", "--no-state",
                           "--default-modules=param,mode,arm,cmdlong,misc"],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim = SimProc(["--out", f"127.0.0.1:{port}"])
    lines: list[str] = []
    try:
        assert _pump(mp, lines, 60, until=f"Received {n_params} parameters"), "".join(lines)
        mp.stdin.write("param show GUID_TIMEOUT\n")
        mp.stdin.flush()
        assert _pump(mp, lines, 20, until="GUID_TIMEOUT"), "".join(lines)
        mp.stdin.write("mode GUIDED\n")
        mp.stdin.flush()
        assert _pump(mp, lines, 20, until="DO_SET_MODE: ACCEPTED"), "".join(lines)
        mp.stdin.write("arm throttle\n")
        mp.stdin.flush()
        assert _pump(mp, lines, 20, until="ARMED"), "".join(lines)
    finally:
        mp.kill()
        mp.wait(timeout=10)
        out, err = sim.stop()
    assert "Mode GUIDED" in out and "Arming motors" in out
    assert "Traceback" not in err


#: MAVProxy falls back to PARAM_REQUEST_LIST once its FTP open has timed out 10 times (about
#: 11-12 s); a download over FTP is well under a second (0.5 s measured at load 11 on 2 cores)
FTP_BOUND_S = 6.0


@pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy not installed")
def test_mavproxy_default_modules_get_every_parameter_over_ftp():
    """Issue 10 item 6: with its default modules MAVProxy asks for @PARAM/param.pck over MAVFTP
    first; answered as ArduCopter answers it, every parameter is there well before MAVProxy's
    12 s FTP fallback, and 'param show' prints the value."""
    port = free_udp_port()
    n_params = len(default_table(load_vehicle("ekbf_smc")))
    mp = subprocess.Popen(["mavproxy.py", f"--master=udpin:127.0.0.1:{port}", "--no-state"],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim = SimProc(["--out", f"127.0.0.1:{port}"])
    lines: list[str] = []
    try:
        assert _pump(mp, lines, 60, until="Detected vehicle"), "".join(lines)
        t_hb = time.monotonic()
        assert _pump(mp, lines, 30, until=f"Received {n_params} parameters"), "".join(lines)
        took = time.monotonic() - t_hb
        print(f"MAVProxy had all {n_params} parameters {took:.2f} s after the heartbeat")
        assert "(ftp)" in lines[-1], "".join(lines)
        assert took < FTP_BOUND_S, "".join(lines)
        # the value itself, and every parameter ('param status'); a command written while
        # MAVProxy is still busy starting its modules can be lost: asked again
        for cmd, want in (("param show GUID_TIMEOUT", re.compile(r"GUID_TIMEOUT\s+3\.0")),
                          ("param status", re.compile(rf"Have {n_params}/{n_params} params"))):
            for _ in range(5):
                mp.stdin.write(cmd + "\n")
                mp.stdin.flush()
                t_end = time.monotonic() + 4
                while time.monotonic() < t_end and not any(want.search(ln) for ln in lines):
                    _pump(mp, lines, 0.2)
                if any(want.search(ln) for ln in lines):
                    break
            assert any(want.search(ln) for ln in lines), "".join(lines)
    finally:
        mp.kill()
        mp.wait(timeout=10)
        out, err = sim.stop()
    text = "".join(lines)
    assert "FTP: request timed out" not in text and "ftp open failed" not in text, text
    stats = next(ln for ln in out.splitlines() if " stats " in ln)
    assert int(re.search(r"\bftp=(\d+)", stats).group(1)) >= 3      # open, burst, terminate
    assert "bad_ftp" not in stats, out
    assert "Traceback" not in err
