"""The emulator `mavobs demo` started dies mid-flight (SIGKILL): the companion names it (exit
code and the last line of its log; the link's exit code, 3) within a second or so, not after
--link-timeout."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from mavobs.companion import simproc
from mavobs.companion.report import Console
from mavobs.companion.session import SessionOptions
from mavobs.mavlink.link import LinkError

pytestmark = pytest.mark.e2e

LINK_TIMEOUT_S = 60.0


def test_killed_emulator_is_named_long_before_the_link_timeout(tmp_path, monkeypatch):
    started = []
    real_start = simproc.SimProcess.start

    def start(self):
        started.append(self)
        return real_start(self)

    monkeypatch.setattr(simproc.SimProcess, "start", start)
    console = Console(quiet=True)
    killed_at = []

    def killer():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if any(e.startswith("control:") for e in console.events) and started:
                time.sleep(0.5)
                started[0].proc.send_signal(signal.SIGKILL)
                killed_at.append(time.monotonic())
                return
            time.sleep(0.02)

    opts = SessionOptions(url="", observer="hgo", controller="backstepping", mission="hold@30",
                          control=True, quiet=True, link_timeout_s=LINK_TIMEOUT_S,
                          heartbeat_timeout_s=20.0)
    t = threading.Thread(target=killer, daemon=True)
    t.start()
    with pytest.raises(LinkError) as err:
        simproc.run_session_against_sim(opts, ["--lockstep", "--seed", "3", "--stream-rate", "0",
                                               "--lockstep-timeout", "1.0"],
                                        sim_log=str(tmp_path / "sim.log"), console=console)
    noticed = time.monotonic()
    t.join(5)
    assert killed_at, console.events
    assert f"was killed by SIGKILL (exit code {-signal.SIGKILL})" in str(err.value), str(err.value)
    # the link-timeout path would take 60 s; the peer check answers after 0.5 s of quiet
    assert noticed - killed_at[0] < 10.0, noticed - killed_at[0]
    assert any("link lost while flying: LAND sent once" in e for e in console.events), console.events


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"     # a zombie has exited
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_emulator_stops_when_the_companion_is_killed(tmp_path):
    """The demo starts its emulator in a session of its own (so a terminal's Ctrl-C reaches the
    companion only); if the companion is SIGKILLed, the emulator must not run on forever."""
    log = tmp_path / "sim.log"
    code = ("import sys, time\n"
            "from mavobs.companion.simproc import SimProcess\n"
            f"s = SimProcess(['--lockstep', '--no-out'], log_path={str(log)!r}, udp=False)\n"
            "s.start(); print(s.proc.pid, flush=True); time.sleep(120)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    child = None
    try:
        child = int(parent.stdout.readline())
        # running: its kernels loaded (or compiled: a cold cache under load takes a minute)
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and "kernels " not in (log.read_text() if log.exists() else ""):
            time.sleep(0.1)
        parent.kill()
        parent.wait(10)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and _running(child):
            time.sleep(0.1)
        assert not _running(child), "the emulator outlived its killed parent"
        assert "terminated; logs closed" in log.read_text()
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if child is not None and _running(child):
            os.kill(child, signal.SIGKILL)
