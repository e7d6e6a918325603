"""``mavobs replay`` end to end through cli.main: the two real fixtures, vehicle selection,
segments, time windows, CSV/PNG, the golden CSV, and one-line errors."""

import csv
import os
from pathlib import Path

import numpy as np
import pytest

from mavobs import cli
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay import golden
from mavobs.replay.reader import ReplayError
from mavobs.replay.session import replay_file
from mavobs.data import SAMPLE_TLOG

DATA = Path(__file__).resolve().parents[1] / "data"
SIM20 = SAMPLE_TLOG
SIM4 = DATA / "sim-guided-4hz-sysid7.tlog"
VEHICLE = load_vehicle("ekbf_smc")


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("mavobs: ") and "\n" not in err and "Traceback" not in err
    return err


def test_2015_fixture_replays_with_sensible_estimates(real_2015, tmp_path, capsys):
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    rc = cli.main(["replay", str(real_2015), "--observer", "hgo,smo", "--out", str(out),
                   "--plot", str(png)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "CRC failures: 1314 over 1 message id (id:count 142:1314)" in text
    assert "reboot" in text and "truncated last record: 19 bytes" in text
    assert "vz is positive up" in text                # ArduCopter 3.2's sign, corrected
    assert "input-free" in text and "BQR" in text
    assert png.stat().st_size > 10_000
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) > 2500 and {r["segment"] for r in rows} == {"0", "1"}
    t = np.array([float(r["t_s"]) for r in rows])
    assert np.all(np.diff(t) >= 0)                 # continued across the reboot
    # the vehicle climbs to about 13 m (README): local altitude from the first fix, datum fixed
    z = np.array([float(r["meas_z_m"]) for r in rows])
    assert 8 < z.max() < 25 and z.min() > -3
    # sensible: velocity within 0.6 m/s RMS of the autopilot's at 3.5 Hz (vz needs the
    # corrected sign of GLOBAL_POSITION_INT.vz: 0.89 m/s RMS without it)
    for name in ("hgo", "smo"):
        e = np.array([[float(r[f"{name}_v{a}_m_s"]) - float(r[f"ref_v{a}_m_s"]) for a in "xyz"]
                      for r in rows if r[f"{name}_vx_m_s"]])
        assert np.all(np.sqrt(np.mean(e ** 2, axis=0)) < 0.6)


def test_sitl_fixture_replays_through_its_damage(sitl_corrupt, capsys):
    rc = cli.main(["replay", str(sitl_corrupt), "--observer", "hgo"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "over 27 message ids" in text and "'Bad prefix'" in text
    assert "autopilot time gaps > 1 s: 2" in text and "backwards" in text
    assert "vz is positive up" in text
    res = replay_file(sitl_corrupt, ["hgo"], VEHICLE, progress=False)
    # airborne only by default: 20 s disarmed and armed on the ground before the take-off
    assert res.track.n == 365 and 250 < res.scores[0].n < 300
    assert np.all(res.scores[0].rms[:3] < 0.5) and np.all(res.scores[0].rms[3:] < 0.1)
    every = replay_file(sitl_corrupt, ["hgo"], VEHICLE, progress=False, all_phases=True)
    assert every.scores[0].n > 300


def test_several_vehicles_are_listed_then_chosen_by_sysid(tmp_path, capsys):
    both = tmp_path / "two.tlog"
    both.write_bytes(SIM20.read_bytes() + SIM4.read_bytes())   # tlogs concatenate
    assert cli.main(["replay", str(both), "--observer", "hgo"]) == 2
    err = _one_error_line(capsys)
    assert "several vehicles" in err and "sysid 1: 601 ATTITUDE" in err and "sysid 7" in err
    res = replay_file(both, ["hgo"], VEHICLE, sysid=7, progress=False)
    assert res.track.sysid == 7 and res.replay.idx.size > 70
    with pytest.raises(ReplayError, match="no ATTITUDE from sysid 9"):
        replay_file(both, ["hgo"], VEHICLE, sysid=9, progress=False)


def test_a_reboot_starts_a_new_segment_and_resets_the_observers(tmp_path):
    twice = tmp_path / "twice.tlog"
    twice.write_bytes(SIM20.read_bytes() * 2)    # time_boot_ms starts again from 0
    res = replay_file(twice, ["hgo"], VEHICLE, progress=False)
    assert res.track.stats.resets == 1 and set(res.track.segment) == {0, 1}
    assert res.replay.runs[0].resets == 2
    assert np.all(np.diff(res.replay.t_s) >= 0)


def test_from_to_select_autopilot_time(tmp_path):
    res = replay_file(SIM20, ["hgo"], VEHICLE, t_from=5.0, t_to=10.0, progress=False)
    t = res.replay.t_s
    assert t.min() >= 5.0 and t.max() <= 10.0 and 95 <= t.size <= 101


def test_input_modes_are_honoured():
    none = replay_file(SIM20, ["hgo"], VEHICLE, input_mode="none", t_to=5, progress=False)
    assert none.replay.input_mode == "none"
    assert np.all(none.replay.u == [VEHICLE.hover_thrust_n, 0, 0, 0, 0])
    servo = replay_file(SIM20, ["hgo"], VEHICLE, input_mode="servo", t_to=5, progress=False)
    assert servo.replay.input_mode == "servo" and servo.replay.u[:, S.U_THRUST].max() > 10


def test_golden_replay_csv_is_unchanged(tmp_path):
    new = tmp_path / "golden.csv"
    rows = golden.generate(new)
    assert rows > 200
    diffs = golden.compare(new)
    assert not diffs, "golden replay changed (if on purpose: python -m mavobs.replay.golden " \
                      "--regenerate):\n" + "\n".join(diffs)


def test_golden_compare_catches_a_change(tmp_path):
    new = tmp_path / "g.csv"
    lines = golden.GOLDEN_CSV.read_text().splitlines()
    head = lines[0].split(",")
    j = head.index("hgo_vx_m_s")
    row = lines[50].split(",")
    row[j] = str(float(row[j]) + 1e-3)
    lines[50] = ",".join(row)
    new.write_text("\n".join(lines) + "\n")
    assert any("hgo_vx_m_s" in d for d in golden.compare(new))


@pytest.mark.parametrize("argv, needle", [
    (["replay", "nope.tlog", "--observer", "hgo"], "no such file"),
    (["replay", str(SIM20), "--observer", "hgo,nosuch"], "unknown observer 'nosuch'"),
    (["replay", str(SIM20), "--observer", "hgo", "--vehicle", "nosuch"], "unknown vehicle"),
    (["replay", str(SIM20), "--observer", "hgo", "--from", "5", "--to", "2"], "must be after"),
    (["replay", str(SIM20), "--observer", "hgo", "--from", "500", "--to", "600"],
     "--from 500 --to 600: no sample in that window; "),
    (["replay", str(SIM20), "--observer", "hgo", "--from", "31"], "covers autopilot time 0 .. 30.0 s"),
    (["replay", str(SIM20), "--observer", "hgo", "--from", "nan"], "--from nan: give a finite"),
    (["replay", str(SIM20), "--observer", "hgo", "--to=-inf"], "time_boot_ms 0 .. 30000"),
    (["replay", str(SIM20), "--observer", "hgo", "--sysid", "3"], "no ATTITUDE from sysid 3"),
    (["replay", str(SIM20), "--observer", "hgo", "--out", "/nonexistent-dir/x.csv"], "does not exist"),
    (["replay", str(SIM20), "--observer", "hgo", "--plot", "/tmp"], "is a directory"),
])
def test_user_mistakes_are_one_line(argv, needle, capsys):
    assert cli.main(argv) == 2
    assert needle in _one_error_line(capsys)


@pytest.mark.parametrize("opt, value, needle", [
    ("--plot", "x.jpgx", "format 'jpgx' is not supported; choose an extension of"),
    ("--out", "/proc/mavobs-x.csv", "cannot write"),
    ("--plot", "/proc/mavobs-x.png", "cannot write"),
])
def test_bad_outputs_are_refused_before_the_run(opt, value, needle, tmp_path, capsys):
    """--plot x.jpgx was a matplotlib traceback after the whole run; --out in an unwritable
    place an error after it. Now one line before any work (no table printed)."""
    value = str(tmp_path / value) if not value.startswith("/") else value
    assert cli.main(["replay", str(SIM4), "--observer", "hgo", opt, value]) == 2
    cap = capsys.readouterr()
    assert "==" not in cap.out and needle in cap.err and "Traceback" not in cap.err
    assert not Path(value).exists()


def test_an_output_over_the_input_log_is_refused_and_the_log_kept(tmp_path, capsys):
    log = tmp_path / "flight.tlog"
    log.write_bytes(SIM4.read_bytes())
    before = log.read_bytes()
    for out in (str(log), str(tmp_path / "." / "flight.tlog")):
        assert cli.main(["replay", str(log), "--observer", "hgo", "--out", out]) == 2
        assert "that is the input" in _one_error_line(capsys)
    assert log.read_bytes() == before


def test_a_fifo_is_one_line(tmp_path, capsys):
    fifo = tmp_path / "pipe.tlog"
    os.mkfifo(fifo)
    assert cli.main(["replay", str(fifo), "--observer", "hgo"]) == 2
    assert "is a pipe or device, not a file" in _one_error_line(capsys)


def test_plot_format_follows_the_extension(tmp_path, capsys):
    svg = tmp_path / "r.svg"
    assert cli.main(["replay", str(SIM4), "--observer", "hgo", "--plot", str(svg)]) == 0
    assert svg.read_text().lstrip().startswith("<?xml")


def test_not_a_tlog_is_one_line(tmp_path, capsys):
    p = tmp_path / "notes.tlog"
    p.write_text("this is not a log\n" * 100)
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    assert "not a tlog" in _one_error_line(capsys)


def test_several_files_share_one_csv_and_get_a_plot_each(tmp_path, capsys):
    out, png = tmp_path / "both.csv", tmp_path / "p.png"
    rc = cli.main(["replay", str(SIM20), str(SIM4), "--observer", "hgo,smco", "--out", str(out),
                   "--plot", str(png), "--to", "8"])
    text = capsys.readouterr().out
    assert rc == 0 and "own mask" in text            # smco needs every state measured
    with open(out, newline="") as f:
        files = {r["file"] for r in csv.DictReader(f)}
    assert files == {SIM20.name, SIM4.name}
    assert (tmp_path / f"p-{SIM20.stem}.png").exists() and (tmp_path / f"p-{SIM4.stem}.png").exists()
    assert not png.exists()
    assert f"plot: {tmp_path / f'p-{SIM4.stem}.png'} (one plot per log: --plot {png} with several " \
           f"logs is named p-<log>.png)" in text


def test_logs_of_the_same_name_in_different_folders_keep_apart(tmp_path, capsys):
    """MAVProxy writes flightN/mav.tlog: each log gets its own plot and its own CSV label (the
    first plot was silently overwritten and both rows said mav.tlog)."""
    a, b = tmp_path / "flight1" / "mav.tlog", tmp_path / "flight2" / "mav.tlog"
    for p, src in ((a, SIM4), (b, SIM20)):
        p.parent.mkdir()
        p.write_bytes(src.read_bytes())
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    rc = cli.main(["replay", str(a), str(b), "--observer", "hgo", "--out", str(out),
                   "--plot", str(png), "--to", "6"])
    text = capsys.readouterr().out
    assert rc == 0
    p1, p2 = tmp_path / "r-flight1-mav.png", tmp_path / "r-flight2-mav.png"
    assert p1.stat().st_size > 10_000 and p2.stat().st_size > 10_000
    assert f"plot: {p1} " in text and f"plot: {p2} " in text
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["file"] for r in rows} == {"flight1/mav.tlog", "flight2/mav.tlog"}
    n1 = sum(r["file"] == "flight1/mav.tlog" for r in rows)
    assert 0 < n1 < len(rows)


def test_file_labels_are_the_shortest_distinguishing_suffix():
    from mavobs.commands.replay import file_labels, plot_paths

    assert file_labels(["x/a/m.tlog", "y/a/m.tlog", "b/m.tlog", "c/n.tlog"]) == \
        ["x/a/m.tlog", "y/a/m.tlog", "b/m.tlog", "n.tlog"]
    assert file_labels(["a/m.tlog", "a/m.tlog"]) == ["m.tlog", "m.tlog#2"]   # the same file twice
    paths = plot_paths("r.png", ["a/x.tlog", "a-x.tlog"])          # both would be r-a-x.png
    assert len(set(paths)) == 2


def test_plot_without_extension_prints_the_file_it_writes(tmp_path, capsys):
    png = tmp_path / "myplot"
    assert cli.main(["replay", str(SIM4), "--observer", "hgo", "--plot", str(png), "--to", "6"]) == 0
    text = capsys.readouterr().out
    assert f"plot: {png}.png" in text.splitlines()
    assert (tmp_path / "myplot.png").exists() and not png.exists()


def test_a_gap_below_the_sample_period_is_one_clear_error(tmp_path, capsys):
    """--gap 0.001 on a 20 Hz log made every step a gap: 0 samples scored, exit 0."""
    out = tmp_path / "g.csv"
    assert cli.main(["replay", str(SIM20), "--observer", "hgo", "--gap", "0.001",
                     "--out", str(out)]) == 2
    err = _one_error_line(capsys)
    assert "--gap 0.001" in err and "median 0.05 s" in err and "nothing would be scored" in err
    assert not out.exists()
    # just above the period is the user's choice: it replays
    assert cli.main(["replay", str(SIM20), "--observer", "hgo", "--gap", "0.06", "--to", "5"]) == 0
    assert "scored on" in capsys.readouterr().out


def test_help_says_several_logs_get_a_plot_each(capsys):
    with pytest.raises(SystemExit):
        cli.main(["replay", "--help"])
    helptext = " ".join(capsys.readouterr().out.split())
    assert "With several logs, one plot per log named FILE-<log name without .tlog/.ulg>.png" in helptext


def test_progress_bar_on_request(capsys):
    res = replay_file(SIM4, ["hgo"], VEHICLE, progress=True)
    assert res.replay.idx.size > 70
    assert "sim-guided-4hz" in capsys.readouterr().err      # tqdm writes to stderr


def test_bench_replay_runs_and_reports_json(capsys):
    """A smoke run on the short sim log (the goal is checked by the benchmark, not here)."""
    import json
    assert cli.main(["bench", "replay", "--file", str(SIM4), "--repeat", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    names = [r["name"] for r in res["rows"]]
    assert names[0].startswith("replay") and "mavlogdump" in names
    assert res["rows"][0]["msgs_per_s"] > 0 and res["rows"][1]["msgs_per_s"] > 0
    assert res["ratio_incl_startup"] > 0
    assert res["ratio"] is None or res["ratio"] > 0      # None: start-up dominates a short file


def test_a_gimbal_sending_attitude_on_the_same_system_is_not_mixed_in(tmp_path):
    """Rewrite the sim log record by record with sim_vehicle's tlog writer (pymavlink's
    mavlogfile) and add a gimbal (component 154) ATTITUDE after each of the autopilot's."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    from sim_vehicle.links import TlogWriter

    from mavobs.replay.reader import read_tlog

    out = tmp_path / "gimbal.tlog"
    w = TlogWriter(str(out))
    gimbal = mavlink.MAVLink(None, srcSystem=1, srcComponent=154)
    for m in read_tlog(SIM20):
        stamp = int(m._timestamp * 1e6)
        w.record(m.get_msgbuf(), stamp)
        if m.get_type() == "ATTITUDE":
            g = mavlink.MAVLink_attitude_message(m.time_boot_ms + 1, 1.0, -0.5, 2.0, 0.3, 0.2, 0.1)
            w.record(g.pack(gimbal), stamp + 4)
    w.close()
    a = replay_file(SIM20, ["hgo"], VEHICLE, t_to=10, progress=False)
    b = replay_file(out, ["hgo"], VEHICLE, t_to=10, progress=False)
    assert b.track.stats.other_system > 100
    np.testing.assert_array_equal(a.replay.y, b.replay.y)
    np.testing.assert_allclose(a.replay.runs[0].x, b.replay.runs[0].x)


def test_a_log_without_position_scores_the_rates_only(tmp_path):
    from sim_vehicle.links import TlogWriter

    from mavobs.replay.reader import read_tlog

    out = tmp_path / "nopos.tlog"
    w = TlogWriter(str(out))
    for m in read_tlog(SIM20):
        if m.get_type() not in ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"):
            w.record(m.get_msgbuf(), int(m._timestamp * 1e6))
    w.close()
    res = replay_file(out, ["hgo", "smo"], VEHICLE, progress=False)
    assert any("no position in the log" in n for n in res.replay.notes)
    assert not res.replay.mask[S.POS].any() and res.replay.mask[S.ATT].all()
    s = res.scores[0]
    assert np.all(np.isnan(s.rms[:3])) and np.all(s.rms[3:] < 0.3) and s.n > 500
    assert "velocity" not in res.verdict and "rates" in res.verdict
    from mavobs.replay.score import table_lines
    table = table_lines(res.scores, res.verdict)
    assert not any("nan" in line for line in table)          # '-' where there is no reference
    vx = next(line for line in table if line.split()[:2] == ["hgo", "vx"])
    assert vx.split()[3:] == ["-"] * 4


def test_a_log_without_attitude_is_one_clear_error(tmp_path, capsys):
    from sim_vehicle.links import TlogWriter

    from mavobs.replay.reader import read_tlog

    out = tmp_path / "noatt.tlog"
    w = TlogWriter(str(out))
    for m in read_tlog(SIM4):
        if m.get_type() != "ATTITUDE":
            w.record(m.get_msgbuf(), int(m._timestamp * 1e6))
    w.close()
    assert cli.main(["replay", str(out), "--observer", "hgo"]) == 2
    assert "no vehicle sends ATTITUDE" in _one_error_line(capsys)


def test_servo_inputs_that_do_not_fit_the_flight_are_refused(sitl_corrupt):
    """The SITL fixture logs MOT_THST_EXPO 0.65: its servo thrust then matches the model's hover
    thrust on median, but does not predict the vertical acceleration (another airframe and
    ArduCopter's spin/expo details), so auto replays input-free and says why."""
    res = replay_file(sitl_corrupt, ["hgo"], VEHICLE, progress=False)
    rep = res.replay
    assert res.track.thrust_expo == pytest.approx(0.65) and rep.input_mode == "none"
    assert any("vertical acceleration" in n for n in rep.notes)
    forced = replay_file(sitl_corrupt, ["hgo"], VEHICLE, input_mode="servo", progress=False)
    assert forced.replay.input_mode == "servo" and np.any(forced.replay.u[:, S.U_TAU] != 0)


def test_sim_servo_outputs_fit_with_their_thrust_curve():
    """sim_vehicle's PWM follows ArduCopter's thrust curve with its default MOT_THST_EXPO 0.65
    (mixing.servo_pwm_from_rotor_speeds), which replay assumes when the log holds no
    MOT_THST_EXPO: thrust, roll and pitch torques then predict the motion and are kept; the
    yaw torque (none in this flight) is not."""
    res = replay_file(SIM20, ["hgo"], VEHICLE, progress=False)
    assert res.track.thrust_expo == pytest.approx(0.65)
    rep = res.replay
    assert rep.input_mode == "servo"
    assert np.any(rep.u[:, S.U_TAU_X] != 0) and np.any(rep.u[:, S.U_TAU_Y] != 0)
    assert np.all(rep.u[:, S.U_TAU_Z] == 0) and any("tau_z" in n for n in rep.notes)
    air = rep.u[:, S.U_THRUST] != VEHICLE.hover_thrust_n
    assert np.median(rep.u[air, S.U_THRUST]) == pytest.approx(VEHICLE.hover_thrust_n, rel=0.1)


def test_a_wrong_thrust_curve_is_refused_by_the_fit_check():
    """Read with the wrong curve (expo 0: thrust linear in PWM) the same servo outputs give a
    hover thrust far from m g: auto refuses them and says so."""
    res = replay_file(SIM20, ["hgo"], VEHICLE, thrust_expo=0.0, progress=False)
    assert res.replay.input_mode != "servo"
    assert any("servo thrust" in n for n in res.replay.notes)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_corruption_is_counted_never_fatal(tmp_path, seed):
    """Seeded damage of the sim log: flipped bytes, a dropped chunk, a duplicated chunk."""
    rng = np.random.default_rng(seed)
    data = bytearray(SIM4.read_bytes())
    for i in rng.integers(0, len(data), 300):
        data[i] ^= int(rng.integers(1, 256))
    a = int(rng.integers(0, len(data) - 10_000))
    b = a + int(rng.integers(1, 5000))
    data = data[:a] + data[b:] + data[a:a + 2000]
    p = tmp_path / "bad.tlog"
    p.write_bytes(bytes(data))
    res = replay_file(p, ["hgo", "smo"], VEHICLE, progress=False)
    d = res.damage
    assert d.bad > 50 and d.decoded > 500 and d.crc_fail_total > 0
    assert res.replay.idx.size > 10
    assert all(r.errors == 0 for r in res.replay.runs)


def test_bqr_leaves_out_an_observer_scored_on_its_own_input():
    """smfo measures every state (C = I12): scored against the autopilot's estimate it gets
    its own input back, and BQR used to crown it on every channel."""
    from mavobs.replay.score import table_lines
    res = replay_file(SIM20, ["smfo", "hgo"], VEHICLE, t_to=8, progress=False)
    assert res.scores[0].measured[:6] == ("vx", "vy", "vz", "dphi", "dtheta", "dpsi")
    assert res.scores[1].measured == ("phi", "theta", "psi")        # a pose observer's angles
    assert "smfo" not in res.verdict.values() and res.verdict["velocity"] == "hgo"
    assert any(line.startswith("BQR excluded smfo on vx") for line in table_lines(res.scores, res.verdict))
    only = replay_file(SIM20, ["smfo"], VEHICLE, t_to=8, progress=False)
    assert set(only.verdict.values()) == {"none"}


def test_plot_gives_psi_its_own_axis_and_names_the_inputs(monkeypatch, tmp_path):
    """psi (unwrapped: up to 70 rad on the 2015 log) shared an axis with phi and theta, which
    it flattened; the title said '(none inputs)'."""
    from matplotlib.figure import Figure
    seen = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: seen.append(self))
    assert cli.main(["replay", str(SIM4), "--observer", "hgo", "--inputs", "none",
                     "--plot", str(tmp_path / "r.png")]) == 0
    fig = seen[-1]
    assert "input-free (hover input)" in fig._suptitle.get_text()
    by_label = {ax.get_ylabel(): ax for ax in fig.axes}
    psi = next(ax for lab, ax in by_label.items() if lab.startswith("yaw psi"))
    assert [ln.get_label() for ln in psi.get_lines()] == ["psi measured", "psi hgo"]
    assert [ln.get_label() for ln in by_label["angle (rad)"].get_lines()] == [
        "phi measured", "theta measured", "phi hgo", "theta hgo"]
