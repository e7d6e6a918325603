"""Replay user mistakes through the real CLI: one line, exit 2, no traceback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mavobs import cli
from mavobs.data import SAMPLE_TLOG

SIM20 = SAMPLE_TLOG


def _one_error_line(capsys) -> str:
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert err.startswith("mavobs: ") and "\n" not in err and "Traceback" not in err, err
    assert "scored on" not in cap.out
    return err


@pytest.mark.parametrize("window", [["--to", "0"], ["--from", "5", "--to", "5.01"],
                                    ["--from", "29.99"]])
def test_a_window_with_fewer_than_two_samples_is_a_user_mistake(capsys, window):
    # --to 0 selected the first sample alone: "scored on 0 samples", exit 0
    assert cli.main(["replay", str(SIM20), "--observer", "hgo", *window]) == 2
    err = _one_error_line(capsys)
    assert "in that window" in err and "covers autopilot time" in err


def test_a_window_of_two_samples_still_replays(capsys):
    # the first second of the log is disarmed, not scored unless --all-phases
    assert cli.main(["replay", str(SIM20), "--observer", "hgo", "--from", "0", "--to", "0.06",
                     "--all-phases"]) == 0
    assert "scored on 1 sample common" in capsys.readouterr().out
    assert cli.main(["replay", str(SIM20), "--observer", "hgo", "--from", "5", "--to", "5.1"]) == 0
    assert "scored on 1 sample common" in capsys.readouterr().out


def test_a_window_with_nothing_airborne_says_all_phases_would_score_it(capsys):
    assert cli.main(["replay", str(SIM20), "--observer", "hgo", "--from", "0", "--to", "0.5"]) == 2
    assert "--all-phases" in _one_error_line(capsys)


def _png(path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(path, np.random.default_rng(0).random((800, 800, 3)))


def test_a_png_is_not_a_tlog_even_when_a_packet_decodes_by_chance(tmp_path, capsys):
    # 2 MB of PNG noise: one 237-byte "packet" with a matching CRC in 70 records passed the
    # records test and the answer was "no vehicle sends ATTITUDE"
    p = tmp_path / "image.png"
    _png(p)
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    err = _one_error_line(capsys)
    assert "not a tlog" in err and "bytes of garbage" in err and "PNG" in err


def test_random_bytes_are_not_a_tlog(tmp_path, capsys):
    p = tmp_path / "x.tlog"
    p.write_bytes(np.random.default_rng(1).bytes(2_000_000))
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    err = _one_error_line(capsys)
    assert "not a tlog" in err and "bytes of garbage" in err


def test_one_bad_log_of_several_is_skipped_and_the_others_are_kept(capsys, tmp_path):
    """A garbage file among good logs: said and skipped; the good log's table and CSV are still
    written, and the exit code (2) says something was skipped."""
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(b"not a log " * 400)
    out = tmp_path / "both.csv"
    assert cli.main(["replay", str(SIM20), str(bad), "--observer", "hgo", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert "scored on" in cap.out and "Traceback" not in cap.err
    assert "not a tlog" in cap.err and "(skipped)" in cap.err and "1 of 2 logs skipped" in cap.err
    rows = out.read_text().splitlines()
    assert len(rows) > 100 and not any("bad" in r.split(",")[0] for r in rows[1:])
