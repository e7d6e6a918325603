"""Ctrl-C at the terminal during `mavobs demo`: the terminal signals the whole foreground
process group. The emulator the demo started must not die with it (it used to: the companion
then found no one to land with, "LAND refused or unanswered", exit 3, no plot): the companion
lands and disarms the vehicle, stops the emulator, writes its plot and exits 130."""

import os
import signal
import sys

import pytest

from .mavobs_proc import finish, kill, read_until, spawn

pytestmark = pytest.mark.e2e


def test_ctrl_c_to_the_demos_process_group_lands_and_disarms(tmp_path):
    out_dir = tmp_path / "demo"
    p = spawn([sys.executable, "-m", "mavobs", "demo", "--out-dir", str(out_dir), "--quiet"],
              start_new_session=True)
    lines = []
    try:
        assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
        os.killpg(p.pid, signal.SIGINT)      # what a terminal's Ctrl-C does
        out, err = finish(p, 90)
    except BaseException:
        kill(p)
        raise
    text = "".join(lines) + out
    assert p.returncode == 130, text + err
    assert "interrupted: landing and disarming" in text, text
    assert "landed and disarmed" in text and "parameters restored" in text, text
    assert "LAND refused" not in text and "Traceback" not in text + err, text + err
    assert (out_dir / "demo.png").exists(), text
    log = (out_dir / "sim.log").read_text()
    assert "Mode LAND" in log and "Disarming motors" in log, log[-2000:]
