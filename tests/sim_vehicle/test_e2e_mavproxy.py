"""A real ground station: MAVProxy (from PyPI) connects over UDP, loads the parameters, switches
to GUIDED and arms, driven by a bounded script on its stdin."""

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
