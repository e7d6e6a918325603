"""sim-vehicle's command line: user mistakes are one clear line and exit 2; Ctrl-C closes the
tlog cleanly; --truth writes the true state; --duration ends a lock-step run."""

import csv
import signal
import time

import pytest
from pymavlink import mavutil

from sim_vehicle import cli
from sv_helpers import SimProc


@pytest.mark.parametrize("argv, needle", [
    (["--vehicle", "nosuch"], "unknown vehicle 'nosuch': choose one of ekbf_smc"),
    (["--vehicle", "/nonexistent/v.toml"], "no such file"),
    (["--wind", "5"], "--wind '5': expected SPEED,FROM_DEG"),
    (["--wind", "5,abc"], "--wind '5,abc': expected"),
    (["--wind=-1,90"], "speed >= 0"),
    (["--home", "1,2"], "--home '1,2': expected LAT,LON,ALT"),
    (["--home", "95,0,0"], "|lat| <= 90"),
    (["--gust", "0,0,6"], "--gust '0,0,6': expected N,E,D,START_S"),
    (["--input-dist", "u9:sine:1:2"], "CHANNEL u1|tx|ty|tz"),
    (["--out", "tcp:127.0.0.1:5760"], "only udpout:HOST:PORT"),
    (["--out", "127.0.0.1:notaport"], "is not a number"),
    (["--sysid", "0"], "--sysid 0: choose 1..255"),
    (["--physics-hz", "300"], "--physics-hz 300"),
    # negative values after a space (the help's own --home example), SITL's heading field
    (["--home", "-35.36,149.16"], "--home '-35.36,149.16': expected LAT,LON,ALT[,HEADING]"),
    (["--home", "-35.36,149.16,584,361"], "heading 361 must be 0..360"),
    (["--home", "-35.36,149.16,584,-1"], "heading -1 must be 0..360"),
    (["--home", "-95,149.16,584"], "|lat| <= 90"),
    (["--home", "-35.36,149.16,584,90,1"], "expected LAT,LON,ALT[,HEADING]"),
    (["--wind", "-5,90"], "speed >= 0"),
])
def test_user_mistakes_are_one_line_exit_2(argv, needle, capsys):
    assert cli.main(argv + ["--lockstep", "--duration", "1", "--no-out"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sim-vehicle: ") and needle in err[0], err
    assert "Traceback" not in err[0]


def test_help_explains_each_option(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--vehicle", "--out", "--listen", "--serial", "--speedup", "--lockstep", "--wind",
                "--noise", "--no-noise", "--seed", "--tlog", "--truth", "--sysid", "--home", "--duration"):
        assert opt in out


def test_truth_csv_and_duration_in_lockstep(tmp_path):
    truth = tmp_path / "truth.csv"
    rc = cli.main(["--lockstep", "--duration", "3", "--no-out", "--quiet", "--truth", str(truth),
                   "--truth-rate", "20", "--gust", "0,0,-6,1", "--wind", "3,90"])
    assert rc == 0
    rows = list(csv.DictReader(truth.open()))
    assert len(rows) == 61 and float(rows[-1]["t_s"]) == pytest.approx(3.0)   # 0, 0.05, ..., 3.0
    # on the ground, disarmed: the gust (6 N up, from t = 1 s) and the wind appear in the truth
    assert float(rows[10]["fz_n"]) == 0.0 and float(rows[30]["fz_n"]) == pytest.approx(6.0)
    assert float(rows[5]["wind_w"]) == pytest.approx(3.0, abs=1e-9)   # from the east: air moves west
    assert float(rows[30]["z"]) >= 0.0


@pytest.mark.parametrize("sig, rc_want, said, not_said", [
    (signal.SIGINT, 130, "interrupted; logs closed", None),
    (signal.SIGTERM, 143, "terminated; logs closed", "interrupted"),   # 128 + SIGTERM, not 130
])
def test_ctrl_c_and_sigterm_close_the_tlog_cleanly(tmp_path, sig, rc_want, said, not_said):
    tlog = tmp_path / "sig.tlog"
    sim = SimProc(["--no-out", "--listen", "127.0.0.1:0", "--speedup", "20", "--stream-rate", "50",
                   "--tlog", str(tlog)])
    try:
        sim.read_line_with("link udpin", timeout=60)
        time.sleep(1.0)
        sim.proc.send_signal(sig)
        rc = sim.wait(timeout=20)
    finally:
        out, err = sim.stop()
    assert rc == rc_want and "Traceback" not in err
    assert said in out and (not_said is None or not_said not in out)
    log = mavutil.mavlink_connection(str(tlog))
    n = 0
    while (m := log.recv_match()) is not None:
        assert m.get_type() != "BAD_DATA"
        n += 1
    assert n > 100
