"""Damaged and wrong ULogs: truncated at several points, bytes flipped (seeded), a tlog named
.ulg, a text file, an empty file, a ULog without the topics replay needs. Each gives one clear
line: exit 2 where nothing can be used, else a replay whose damage report says what was wrong;
never a traceback, and pyulog's own printed warnings never reach stdout (--json stays one
JSON document)."""

import json
import random
from pathlib import Path

import numpy as np
import pytest

from mavobs import cli
from mavobs.replay.ulog import UlogDamage, read_ulog

DATA = Path(__file__).resolve().parents[1] / "data"
SITL = DATA / "px4-1.16-sih-offboard.ulg"
SITL_TLOG = DATA / "px4-1.16-sih-offboard.tlog"
HW = DATA / "px4-auav-x21-hardware.ulg"


def _one_error_line(capsys) -> str:
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert err.startswith("mavobs: ") and "\n" not in err and "Traceback" not in err, err
    assert cap.out == ""
    return err


@pytest.fixture(scope="module")
def sitl_bytes():
    return SITL.read_bytes()


@pytest.mark.parametrize("cut, needle", [
    (16, "nothing to replay: no vehicle_attitude"),       # the header alone
    (1000, "nothing to replay: no vehicle_attitude"),     # inside the definitions
    (50_000, "nothing to replay: no vehicle_attitude"),
    (200_000, "it ends inside a message: cut short?"),    # data, but no attitude yet
])
def test_a_ulog_cut_before_its_attitude_is_one_line(tmp_path, capsys, sitl_bytes, cut, needle):
    p = tmp_path / "cut.ulg"
    p.write_bytes(sitl_bytes[:cut])
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    assert needle in _one_error_line(capsys)


@pytest.mark.parametrize("cut", [5_812_633, 11_625_260])       # half way, 7 bytes short
def test_a_ulog_cut_later_replays_and_says_it_was_cut(tmp_path, capsys, sitl_bytes, cut):
    p = tmp_path / "cut.ulg"
    p.write_bytes(sitl_bytes[:cut])
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 0
    out = capsys.readouterr().out
    assert "damage: truncated: the file ends inside a message" in out
    assert "Traceback" not in out and "BQR" in out


def test_a_ulog_cut_one_byte_into_its_header(tmp_path, capsys, sitl_bytes):
    p = tmp_path / "cut.ulg"
    p.write_bytes(sitl_bytes[:10])        # the magic is there, the 16-byte header is not
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    assert "a damaged ULog that pyulog cannot read" in _one_error_line(capsys)


@pytest.mark.parametrize("seed, n_flips", [(13, 10), (14, 300), (15, 3000)])
def test_flipped_bytes_are_counted_and_json_stays_clean(tmp_path, capsys, sitl_bytes, seed,
                                                        n_flips):
    rng = random.Random(seed)
    b = bytearray(sitl_bytes)
    for _ in range(n_flips):                     # in the data section (definitions end < 200 kB)
        b[rng.randrange(200_000, len(b))] ^= 1 << rng.randrange(8)
    p = tmp_path / "flipped.ulg"
    p.write_bytes(bytes(b))
    rc = cli.main(["replay", str(p), "--observer", "hgo", "--json"])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    doc = json.loads(cap.out)                    # pyulog's printed warnings did not reach stdout
    assert rc == 0 and doc["exit_code"] == 0
    dmg = doc["logs"][0]["damage"]
    assert dmg["format"] == "ulog"
    # every flip lands somewhere: in a sample's value (dropped by the measurement path when out
    # of range), its timestamp, a quaternion, or a message header pyulog then resyncs after
    found = (dmg["file_corruption"] or sum(dmg["garbage_stamps"].values())
             or sum(dmg["bad_quaternions"].values()) or dmg["telemetry"]["dropped"])
    assert found or n_flips < 100
    if n_flips >= 300:
        assert dmg["file_corruption"] and dmg["pyulog_warnings"]


def test_flipped_bytes_in_the_definitions(tmp_path, capsys, sitl_bytes):
    rng = random.Random(21)
    b = bytearray(sitl_bytes)
    for _ in range(50):
        b[rng.randrange(100, 150_000)] ^= 0xFF
    p = tmp_path / "defs.ulg"
    p.write_bytes(bytes(b))
    rc = cli.main(["replay", str(p), "--observer", "hgo"])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err + cap.out
    # these flips hit the subscriptions of vehicle_status and actuator_outputs: their data is
    # lost, the replay goes on without them (modes unknown, actuator_motors instead) and says so
    assert rc == 0 and "pyulog: file corruption detected" in cap.out
    assert "topic missing: vehicle_status" in cap.out
    assert "topic missing: actuator_outputs: motor outputs from actuator_motors" in cap.out


def test_a_tlog_named_ulg_replays_as_a_tlog_and_says_so(tmp_path, capsys):
    p = tmp_path / "flight.ulg"
    p.write_bytes(SITL_TLOG.read_bytes())
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 0
    out = capsys.readouterr().out
    assert "damage: named .ulg but it is a MAVLink tlog, not a PX4 ULog: read as a tlog" in out


def test_a_ulog_named_tlog_replays_as_a_ulog(tmp_path, capsys):
    p = tmp_path / "flight.tlog"
    p.write_bytes(HW.read_bytes())
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 0
    assert "damage: ULog: " in capsys.readouterr().out


@pytest.mark.parametrize("content, needle", [
    (b"", "empty file, not a ULog"),
    (b"not a log\n" * 500, "not a ULog: it does not start with the ULog header"),
    (bytes(random.Random(5).randrange(256) for _ in range(200_000)), "not a ULog"),
])
def test_not_a_ulog_is_one_line(tmp_path, capsys, content, needle):
    p = tmp_path / "x.ulg"
    p.write_bytes(content)
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    err = _one_error_line(capsys)
    assert needle in err
    if content.startswith(b"not a log"):
        assert "(it is text)" in err


def _without(tmp_path, topics: set[str]) -> Path:
    """The hardware ULog written again by pyulog without ``topics``."""
    from pyulog import ULog
    u = ULog(str(HW))
    u._data_list = [d for d in u.data_list if d.name not in topics]
    out = tmp_path / "without.ulg"
    u.write_ulog(str(out))
    return out


def test_a_ulog_without_attitude_is_one_line_naming_its_topics(tmp_path, capsys):
    p = _without(tmp_path, {"vehicle_attitude", "control_state"})
    assert cli.main(["replay", str(p), "--observer", "hgo"]) == 2
    err = _one_error_line(capsys)
    assert "no vehicle_attitude (nor control_state) data" in err and "vehicle_local_position" in err


def test_a_ulog_without_status_replays_and_says_what_it_lacked(tmp_path):
    p = _without(tmp_path, {"vehicle_status"})
    dmg = UlogDamage(str(p))
    rd = read_ulog(str(p), dmg)
    assert rd.n_messages > 6000
    assert any(m.startswith("vehicle_status: armed state and modes unknown")
               for m in dmg.topics_missing)


def test_a_ulog_without_any_position_replays_attitude_only(tmp_path):
    from mavobs.model.params import load_vehicle
    from mavobs.replay.session import replay_file, summary_lines
    p = _without(tmp_path, {"vehicle_local_position"})
    res = replay_file(p, ["hgo"], load_vehicle("ekbf_smc"), progress=False, all_phases=True)
    assert "vehicle_local_position and vehicle_global_position: no position; attitude only" \
        in res.damage.topics_missing
    assert res.replay.idx.size > 6000 and not res.replay.mask[:6].any()
    assert "no position in the log" in "\n".join(summary_lines(res))


def test_motor_outputs_from_actuator_motors_where_actuator_outputs_is_absent(tmp_path):
    """The SITL ULog written again by pyulog with the topics replay reads but actuator_outputs:
    the motors' normalised commands stand in, mapped to 1000..2000 us, and it is said."""
    from pyulog import ULog

    from mavobs.replay.ulog_topics import TOPICS
    u = ULog(str(SITL), message_name_filter_list=[t for t in TOPICS if t != "actuator_outputs"])
    p = tmp_path / "motors.ulg"
    u.write_ulog(str(p))
    dmg = UlogDamage(str(p))
    rd = read_ulog(str(p), dmg)
    assert dmg.topics_used["motor outputs"].startswith("actuator_motors")
    assert "actuator_outputs: motor outputs from actuator_motors" in dmg.topics_missing
    servo = [m for m in rd.messages() if m.get_type() == "SERVO_OUTPUT_RAW"]
    pwm = np.array([[m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw] for m in servo])
    assert len(servo) > 500 and pwm.min() >= 1000 and 1550 < pwm.max() <= 2000  # 0.65 at most
