"""Bad input on every command a QA pass found unchecked: one line on stderr, exit 2, nothing
started, no traceback. Each case names the flag and, where there is one, the limit."""

import subprocess
import sys

import pytest

from mavobs import cli
from mavobs.config import SEED_MAX, ConfigError, check_seed
from mavobs.errors import UserError
from mavobs.mavlink.link import LinkError, LinkURLError, open_link
from mavobs.model.params import load_vehicle
from mavobs.trajectories import make_trajectory
from sim_vehicle import cli as sv_cli
from mavobs.data import SAMPLE_TLOG

TLOG = str(SAMPLE_TLOG)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


# --- mavobs commands, in-process -----------------------------------------------------------
MAVOBS_CASES = [
    # 1. seeds
    (["experiment", "ekbf_smc", "--seed", "-1", "--quick"], "--seed -1: choose an integer 0..4294967295"),
    (["experiment", "ekbf_smc", "--seed", str(2**32), "--quick"], "--seed 4294967296: choose"),
    (["tune", "smc", "--seed", "-1", "--generations", "1", "--population", "2"], "--seed -1: choose"),
    (["demo", "--seed", "-1", "--out-dir", "OUT"], "--seed -1: choose"),
    (["bench", "soak", "--seed", "-1", "--out-dir", "OUT"], "--seed -1: choose"),
    # 2. bench flags
    (["bench", "sim", "--sim-seconds", "nan"], "--sim-seconds nan: choose a number >= 1"),
    (["bench", "sim", "--sim-seconds", "-5"], "--sim-seconds -5: choose a number >= 1"),
    (["bench", "sim", "--sim-seconds", "1e9"], "<= 86400"),
    (["bench", "sim", "--repeat", "0"], "--repeat 0: choose a number >= 1"),
    (["bench", "observers", "--steps", "0"], "--steps 0: choose a number >= 1"),
    (["bench", "observers", "--repeat", "-3"], "--repeat -3"),
    (["bench", "observers", "--only", "nope"], "unknown observer 'nope'"),
    (["bench", "observers", "--only", "hgo,nope"], "unknown observer 'nope'"),
    (["bench", "link", "--seconds", "nan"], "--seconds must be > 0"),
    (["bench", "link", "--seconds", "1e9"], "<= 3600 s"),
    (["bench", "link", "--rate", "inf"], "--rate inf: choose 1..1000 Hz"),
    (["bench", "link", "--observers", ","], "give at least one observer"),
    (["bench", "replay", "--repeat", "0"], "--repeat 0"),
    (["bench", "soak", "--sim-hours", "nan", "--out-dir", "OUT"], "simulated time must be > 0"),
    (["bench", "soak", "--sim-seconds", "-1", "--out-dir", "OUT"], "simulated time must be > 0"),
    (["bench", "soak", "--kill-gap-s", "nan", "--out-dir", "OUT"], "--kill-gap-s must be >= 0"),
    (["bench", "soak", "--wall-limit", "nan", "--out-dir", "OUT"], "--wall-limit must be > 0"),
    (["bench", "soak", "--sample-s", "inf", "--out-dir", "OUT"], "--sample-s must be > 0"),
    (["bench", "soak", "--observer", "nope", "--out-dir", "OUT"], "unknown observer 'nope'"),
    # 3. physical values
    (["demo", "--gust", "1e9", "--out-dir", "OUT"], "at most 10 x the weight of vehicle ekbf_smc"),
    (["demo", "--gust", "nan", "--out-dir", "OUT"], "--gust must be"),
    (["demo", "--helix", "1e9", "--out-dir", "OUT"], "--helix must be > 0 and <= 600 s"),
    (["demo", "--rate", "1e6", "--out-dir", "OUT"], "--rate must be > 0 and <= 400 Hz"),
    # 4. replay
    (["replay", TLOG, "--observer", "hgo", "--gap", "nan"], "--gap must be a finite number"),
    (["replay", TLOG, "--observer", "hgo", "--gap", "inf"], "--gap must be a finite number"),
    (["replay", TLOG, "--observer", "hgo", "--from", "-5"], "--from -5: give seconds >= 0"),
    (["replay", TLOG, "--observer", "hgo", "--to", "-1"], "--to -1: give seconds >= 0"),
    # checked before any log is read: the file does not even exist
    (["replay", "no-such.tlog", "--observer", "hgo", "--from", "5", "--to", "5"], "--to 5 must be after --from 5"),
    (["replay", TLOG, "--observer", "hgo", "--sysid", "0"], "--sysid 0: choose 1..255"),
    # 5. connection strings
    (["run", "--connect", "/tmp"], "--connect /tmp: is a directory, not a serial device"),
    (["run", "--connect", "foo:bar"], "unknown connection string 'foo:bar' (try udpin:"),
    (["run", "--connect", "pyproject.toml"], "is a regular file, not a serial device"),
    # 6. paths that are directories or missing files
    (["experiment", "ekbf_smc", "--config", "/tmp"], "experiment file /tmp: is a directory"),
    (["experiment", "ekbf_smc", "--config", "/no/such.toml"], "experiment file /no/such.toml: no such file"),
    (["experiment", "ekbf_smc", "--gains", "/tmp"], "controller file /tmp: is a directory"),
    (["replay", TLOG, "--observer", "hgo", "--vehicle", "/tmp"], "vehicle file /tmp: is a directory"),
    (["tune", "smc", "--vehicle", "/tmp"], "vehicle file /tmp: is a directory"),
    (["demo", "--vehicle", "/tmp", "--out-dir", "OUT"], "vehicle file /tmp: is a directory"),
    # 7. bounds
    (["tune", "smc", "--duration", "1e9"], "--duration 1e+09: choose 0 < S <= 120"),
    (["tune", "smc", "--duration", "inf"], "<= 120"),
    (["tune", "smc", "--dt", "1e-9"], "--dt 1e-09: choose 0.0001..0.05 s"),
    (["tune", "smc", "--generations", "1000000"], "--generations <= 10000"),
    # 8. soak fault specs, checked before either program starts (loss=2 started both, then
    # "sim_vehicle exited early")
    (["bench", "soak", "--faults", "loss=2", "--out-dir", "OUT"], "--loss 2.0: a probability must be between 0 and 1"),
    (["bench", "soak", "--faults", "corrupt=1.5", "--out-dir", "OUT"], "between 0 and 1"),
    (["bench", "soak", "--faults", "jitter=1e9", "--out-dir", "OUT"], "--jitter 1000000000.0: milliseconds from 0 to 60000"),
    (["bench", "soak", "--faults", "delay=-1", "--out-dir", "OUT"], "0 to 60000"),
    (["bench", "soak", "--faults", "blackout=30", "--out-dir", "OUT"], "want START:LEN"),
    (["bench", "soak", "--faults", "blackout=-1:5", "--out-dir", "OUT"], "START >= 0"),
    (["bench", "soak", "--faults", "blackout=30:0", "--out-dir", "OUT"], "LEN > 0"),
]


@pytest.mark.parametrize("argv, words", MAVOBS_CASES, ids=[" ".join(a) for a, _ in MAVOBS_CASES])
def test_mavobs_mistakes_are_one_line_exit_2(argv, words, capsys, tmp_path):
    out = tmp_path / "out"
    argv = [str(out) if a == "OUT" else a for a in argv]
    rc = cli.main(argv)
    err = _one_line(capsys)
    assert rc == 2 and words in err, err
    assert not out.exists(), "nothing may start (or create its output) before the flags are checked"


def test_mission_file_missing_is_named_not_unknown():
    with pytest.raises(ConfigError) as ei:
        make_trajectory("waypoints:/nonexist.csv")
    assert "/nonexist.csv: no such file" in str(ei.value) and "choose one of" not in str(ei.value)
    with pytest.raises(ConfigError, match="is a directory"):
        make_trajectory("waypoints:/tmp")
    # a shipped name still resolves, an unknown bare name still lists the shipped ones
    assert make_trajectory("waypoints:square").duration_s > 0
    with pytest.raises(ConfigError, match="unknown mission 'nosuch': choose one of .*square"):
        make_trajectory("waypoints:nosuch")


def test_run_mission_waypoint_file_missing(capsys):
    rc = cli.main(["run", "--connect", "udpin:127.0.0.1:9", "--arm", "--mission", "waypoints:/nonexist.csv"])
    err = _one_line(capsys)
    assert rc == 2 and "no such file" in err and "choose one of" not in err, err


@pytest.mark.parametrize("spec, words", [
    ("hold:0,0,1e9", "|z| must be <= 1000 m"),
    ("p2p:1e5,0,2", "|x|, |y| must be <= 10000 m"),
    ("helix:radius_m=1e9", "|radius_m| must be <= 10000 m"),
    ("helix:z0_m=nan", "z0_m must be finite"),
])
def test_mission_points_are_bounded(spec, words):
    with pytest.raises(ConfigError) as ei:
        make_trajectory(spec)
    assert words in str(ei.value)


@pytest.mark.parametrize("mission", ["hold@1e308", "helix@86401", "hold@3+gust@inf"])
def test_mission_phase_durations_are_bounded_before_connecting(capsys, mission):
    rc = cli.main(["run", "--connect", "udpin:127.0.0.1:9", "--arm", "--mission", mission])
    err = _one_line(capsys)
    assert rc == 2 and "@SECONDS must be > 0 and at most 86400" in err, err


@pytest.mark.parametrize("mission, words", [
    ("hold:0,0,0", "hold point at z = 0 m is below 0.5 m"),
    ("hold@2+p2p:1,1,0.2", "p2p target at z = 0.2 m is below 0.5 m"),
    ("gust:0,0,0.1@5", "gust point at z = 0.1 m"),
])
def test_mission_points_on_the_ground_are_refused_before_connecting(capsys, mission, words):
    rc = cli.main(["run", "--connect", "udpin:127.0.0.1:9", "--arm", "--mission", mission])
    err = _one_line(capsys)
    assert rc == 2 and words in err and "fly into the ground" in err, err


def test_a_waypoint_on_the_ground_is_refused_and_the_shipped_missions_are_clear(tmp_path):
    from mavobs.companion.mission import parse_mission
    f = tmp_path / "low.toml"
    f.write_text('name = "low"\n[[waypoints]]\npos_m = [0.0, 0.0, 2.0]\n'
                 '[[waypoints]]\npos_m = [1.0, 0.0, 0.0]\n')
    with pytest.raises(ConfigError, match=r"waypoint 2 at z = 0 m is below 0.5 m"):
        parse_mission(f"waypoints:{f}")
    for name in ("square", "ireaco2013_p2p"):
        assert parse_mission(f"waypoints:{name}")[0].kind == "waypoints"


def test_waypoint_file_z_is_bounded(tmp_path):
    f = tmp_path / "high.toml"
    f.write_text('name = "high"\n[[waypoints]]\npos_m = [0.0, 0.0, 1e9]\n')
    with pytest.raises(ConfigError, match=r"pos_m .*\|z\| must be <= 1000 m"):
        make_trajectory(f"waypoints:{f}")
    f.write_text('name = "ok"\n[[waypoints]]\npos_m = [0.0, 0.0, 999.0]\n')
    assert make_trajectory(f"waypoints:{f}").sample(0.0).pos_m[2] == pytest.approx(999.0)


def test_check_seed_range():
    assert check_seed(0) == 0 and check_seed(SEED_MAX) == SEED_MAX
    for bad in (-1, SEED_MAX + 1, True):
        with pytest.raises(UserError, match="choose an integer 0..4294967295"):
            check_seed(bad)


def test_bench_observers_only_accepts_table_names(capsys):
    assert cli.main(["bench", "observers", "--only", "controller:smc", "--steps", "5", "--repeat", "1",
                     "--no-pin", "--json"]) == 0
    out = capsys.readouterr().out
    assert '"controller:smc"' in out and '"hgo"' not in out


# --- links ------------------------------------------------------------------------------------
def test_url_mistakes_are_exit_2_and_a_missing_device_stays_a_link_error():
    for url in ("/tmp", "foo:bar", "udpin:0.0.0.0:port", "x.tlog", ""):
        with pytest.raises(LinkURLError) as ei:
            open_link(url)
        assert ei.value.exit_code == 2 and isinstance(ei.value, LinkError) and "\n" not in str(ei.value)
    with pytest.raises(LinkError) as ei:
        open_link("/dev/no-such-tty-42")
    assert ei.value.exit_code == 3 and not isinstance(ei.value, LinkURLError)


# --- sim-vehicle ---------------------------------------------------------------------------------
SIM_CASES = [
    (["--seed", "-1"], "--seed -1: choose an integer 0..4294967295"),
    (["--seed", str(2**32)], "--seed 4294967296"),
    (["--gust", "0,0,-1e12,0"], "at most 10 x its weight = 70.93 N"),
    (["--vehicle", "smfo2023", "--gust", "200,0,0,0"], "at most 10 x its weight = 137.3 N"),
    (["--wind", "1e9,0"], "at most 50 m/s"),
    (["--wind", "5,0,40"], "turbulence 40 m/s"),
    (["--input-dist", "u1:sine:1e12:1"], "amplitude 1e+12 N is beyond"),
    (["--input-dist", "tz:square:100:2"], "on tz"),
    (["--vehicle", "/tmp"], "vehicle file /tmp: is a directory"),
]


@pytest.mark.parametrize("argv, words", SIM_CASES, ids=[" ".join(a) for a, _ in SIM_CASES])
def test_sim_vehicle_mistakes_are_one_line_exit_2(argv, words, capsys):
    rc = sv_cli.main([*argv, "--no-out", "--quiet", "--lockstep", "--duration", "1"])
    err = _one_line(capsys)
    assert rc == 2 and words in err, err


def test_sim_vehicle_limits_are_inclusive_of_what_flies():
    w = load_vehicle("ekbf_smc").hover_thrust_n
    g = sv_cli.parse_gust(f"0,0,{-9.99 * w},0", w)
    assert abs(g.force_n[2]) == pytest.approx(9.99 * w)
    assert sv_cli.parse_wind("50,270,16", 0).speed_m_s == 50.0
    assert sv_cli.parse_input_dist("u1:square:2:1", load_vehicle("smfo2023")).amplitude == 2.0


@pytest.mark.parametrize("module, argv, words", [
    ("sim_vehicle", ["--seed", "-1"], "--seed -1"),
    ("sim_vehicle", ["--gust", "0,0,-1e12,0"], "--gust"),
    ("mavobs", ["run", "--connect", "/tmp"], "is a directory"),
    ("mavobs", ["bench", "sim", "--sim-seconds", "nan"], "--sim-seconds nan"),
])
def test_no_traceback_in_a_subprocess(module, argv, words):
    p = subprocess.run([sys.executable, "-m", module, *argv], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and words in p.stderr, p.stderr
    assert "Traceback" not in p.stderr + p.stdout and len(p.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("key,lo,hi", [("loss", 0.0, 1.0), ("duplicate", 0.0, 1.0),
                                        ("reorder", 0.0, 1.0), ("corrupt", 0.0, 1.0),
                                        ("delay", 0.0, 60_000.0), ("jitter", 0.0, 60_000.0)])
def test_soak_fault_ranges_are_sim_vehicles(key, lo, hi):
    """bench soak's up-front check accepts exactly what sim_vehicle's FaultSpec accepts at
    each end of the range, and refuses just beyond it as sim_vehicle would."""
    from mavobs.bench.soak import parse_faults
    from sim_vehicle.link_faults import FaultSpec

    field = {"delay": "delay_ms", "jitter": "jitter_ms"}.get(key, key)
    for v in (lo, hi):
        assert parse_faults(f"{key}={v!r}") == [f"--{key}", repr(v)]
        FaultSpec(**{field: v})
    for v in (lo - 1e-6, hi * 1.000001 + 1e-6, float("nan")):
        with pytest.raises(UserError):
            parse_faults(f"{key}={v!r}")
        with pytest.raises(UserError):
            FaultSpec(**{field: v})