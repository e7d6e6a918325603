"""Output that goes away (``mavobs ... | head``) never changes what a command does: it runs to
the end, writes its files and exits with its own code; no traceback."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mavobs import cli
import mavobs.commands.experiment as experiment_cmd

FIXTURE = Path(__file__).resolve().parent / "data" / "real-3dr-arducopter-2015.tlog"


def test_a_closed_pipe_keeps_the_commands_exit_code(monkeypatch):
    def fake_run(args):
        for i in range(2000):                 # far more than a pipe buffer holds
            print(f"line {i} " + "x" * 60)
        return 4
    monkeypatch.setattr(experiment_cmd, "run", fake_run)
    r, w = os.pipe()
    os.close(r)                               # the reader (head) is gone before we write
    stream = os.fdopen(w, "w", buffering=1)
    monkeypatch.setattr(sys, "stdout", stream)
    try:
        assert cli.main(["experiment", "ireaco2013"]) == 4
    finally:
        monkeypatch.undo()
        try:
            stream.close()
        except OSError:
            pass


def test_replay_piped_to_head_still_writes_its_csv(tmp_path):
    out = tmp_path / "r.csv"
    p = subprocess.Popen([sys.executable, "-m", "mavobs", "replay", str(FIXTURE), "--observer", "hgo",
                          "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        first = p.stdout.readline()           # `| head -1`
        p.stdout.close()
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert first.startswith(b"== ")
    assert p.returncode == 0, err
    assert b"Traceback" not in err, err
    assert out.exists() and out.stat().st_size > 1000


@pytest.mark.parametrize("argv", [["-m", "mavobs", "experiment", "smfo2023", "--quick"],
                                  ["-m", "mavobs", "--help"],
                                  ["-m", "sim_vehicle", "--lockstep", "--no-out", "--duration", "1"]])
def test_started_with_stdout_closed_no_traceback(argv):
    """`cmd >&-` (or a launcher with no stdout): Python's sys.stdout is None; print() must
    still be silent, as it is without our wrapper."""
    p = subprocess.run([sys.executable, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True, timeout=120, pass_fds=(), close_fds=True,
                       preexec_fn=lambda: os.close(1))
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode in (0, 2), p.stderr


def test_a_hung_up_terminal_is_dropped_like_a_closed_pipe():
    """A pty whose master is closed (the ssh session gone, SIGHUP ignored as under nohup):
    writes fail with EIO; the stream drops them and the command goes on."""
    import pty
    from mavobs.pipesafe import PipeSafe
    master, slave = pty.openpty()
    os.close(master)
    raw = os.fdopen(slave, "w", buffering=1)
    safe = PipeSafe(raw)
    try:
        with pytest.raises(OSError):
            raw.write("x\n")              # the terminal is really gone
        assert safe.write("summary\n") == len("summary\n") and safe.broken
        safe.flush()
    finally:
        try:
            raw.close()
        except OSError:
            pass
