"""The serial link dies mid-flight (the emulator behind the pty killed, as a USB cable pulled):
`mavobs run` as a subprocess says so in its own words, sends LAND once blind and exits 3;
pymavlink's unprefixed "Device ... is dead" print does not reach the user."""

import signal
import time

import pytest

from mavobs.companion.simproc import SimProcess, wait_for_file_line

from .mavobs_proc import finish, read_until, spawn

pytestmark = pytest.mark.e2e


def test_a_serial_link_that_dies_mid_flight_is_a_link_loss_in_our_words(tmp_path):
    log = tmp_path / "sim.log"
    sim = SimProcess(["--seed", "5", "--stream-rate", "0", "--serial", "--no-out"],
                     log_path=str(log), udp=False)
    with sim:
        line = wait_for_file_line(str(log), "serial /dev/", timeout_s=60, proc=sim)
        pty = line.split("serial ", 1)[1].split()[0]
        p = spawn(["python", "-m", "mavobs", "run", "--connect", pty, "--baud", "115200", "--arm",
                   "--mission", "hold@60", "--thrust-expo", "1", "--quiet"])
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
            time.sleep(1.0)
            sim.proc.send_signal(signal.SIGKILL)
            t0 = time.monotonic()
            out, err = finish(p, 60)
            took = time.monotonic() - t0
        finally:
            if p.poll() is None:
                p.kill()
    text = "".join(lines) + out
    assert "Traceback" not in text + err
    assert "is dead" not in text + err, text + err           # pymavlink's own print
    assert "link lost while flying: LAND sent once" in text, text + err
    summary = text[text.index("mavobs run summary"):]
    assert "faults               link lost while flying" in summary, summary
    assert p.returncode == 3, text + err
    assert took < 20, took
