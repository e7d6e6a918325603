"""--msg-order and --cycle-jitter-ms (issue 12): ArduCopter 4.x's order of a cycle and stamp jitter
as sim-vehicle options, over real UDP; bad values one line and exit 2."""

import pytest

from sim_vehicle import cli
from sv_helpers import set_interval, wait_msg

pytestmark = pytest.mark.e2e


def _cycles(conn, n=40):
    """The first ``n`` cycles that carry ATTITUDE: [(type, time_boot_ms), ...] each, starting
    at the message after a HEARTBEAT or at an ATTITUDE / GLOBAL_POSITION_INT."""
    for name in ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
        assert set_interval(conn, name, 50) == 0
    wait_msg(conn, "LOCAL_POSITION_NED", 20)
    seq = []
    while len([1 for t, _ in seq if t == "ATTITUDE"]) < n:
        m = conn.recv_match(type=["ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"],
                            blocking=True, timeout=10)
        assert m is not None
        seq.append((m.get_type(), m.time_boot_ms))
    return seq


def test_ardupilot4_order_is_the_default_attitude_before_the_positions_of_its_cycle(udp_sim):
    sim, conn = udp_sim()
    seq = _cycles(conn)
    att = [i for i, (t, _) in enumerate(seq) if t == "ATTITUDE"]
    for i in att[1:-1]:
        # the two positions right after it carry its time_boot_ms (no jitter)
        assert [t for t, _ in seq[i + 1:i + 3]] == ["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"]
        assert {tb for _, tb in seq[i:i + 3]} == {seq[i][1]}


def test_position_first_and_jitter_spreads_the_stamps(udp_sim):
    sim, conn = udp_sim("--msg-order", "position-first", "--cycle-jitter-ms", "5", "--seed", "3")
    seq = _cycles(conn)
    att = [i for i, (t, _) in enumerate(seq) if t == "ATTITUDE"]
    spread = []
    for i in att[1:]:
        assert [t for t, _ in seq[i - 2:i]] == ["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"]
        first = seq[i - 2][1]
        assert seq[i - 2][1] <= seq[i - 1][1] <= seq[i][1] <= first + 5
        spread.append(seq[i][1] - first)
    assert max(spread) > 0


@pytest.mark.parametrize("argv, needle", [
    (["--cycle-jitter-ms", "51"], "--cycle-jitter-ms 51: choose 0..50 ms"),
    (["--cycle-jitter-ms", "nan"], "--cycle-jitter-ms nan: choose 0..50 ms"),
])
def test_bad_jitter_is_one_line_exit_2(argv, needle, capsys):
    assert cli.main(argv + ["--lockstep", "--duration", "1", "--no-out"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_bad_environment_order_is_one_line_exit_2(monkeypatch, capsys):
    monkeypatch.setenv("SIM_VEHICLE_MSG_ORDER", "px4")
    assert cli.main(["--lockstep", "--duration", "1", "--no-out"]) == 2
    assert "SIM_VEHICLE_MSG_ORDER=px4: choose ardupilot4 or position-first" in capsys.readouterr().err


def test_help_names_every_arducopter_option_and_its_arducopter_like_value(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    for opt in ("--msg-order", "--cycle-jitter-ms", "--ekf-warmup", "--ekf-align", "--prearm-fail",
                "--ekf-reset", "--crash", "--crash-check"):
        assert opt in out, opt
    assert "default 42; ArduCopter-like: 42" in out and "0: ready from boot" in out
    assert "default ardupilot4" in out and "--no-crash-check" in out
