"""Waypoint mission values out of range are refused by the real CLI (``mavobs run --arm
--mission waypoints:FILE``) in one line naming the file and the key, exit 2, before any link
is opened (max_speed_m_s = 1e9 and hold_s = 1e12 were accepted while @SECONDS stops at a
day)."""

from __future__ import annotations

import re

import pytest

from mavobs import cli
from mavobs.config import CONFIG_DIR


@pytest.mark.parametrize("key,value,rng", [
    ("max_speed_m_s", "1e9", "at most 50 m/s"),
    ("max_speed_m_s", "0.0", "at most 50 m/s"),
    ("hold_s", "1e12", "0..86400 s"),
    ("hold_s", "-1.0", "0..86400 s"),
    ("duration_s", "1e12", "0..86400 s"),
])
def test_out_of_range_mission_value_is_one_line_exit_2(tmp_path, capsys, key, value, rng):
    text = (CONFIG_DIR / "missions" / "square.toml").read_text()
    if re.search(rf"(?m)^{key} = ", text):
        text = re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", text, count=1)
    else:       # a per-waypoint key the file does not set: on the first waypoint
        text = text.replace("pos_m = [0.0, 0.0, 2.0]\n", f"pos_m = [0.0, 0.0, 2.0]\n{key} = {value}\n", 1)
    path = tmp_path / "bad_mission.toml"
    path.write_text(text)
    rc = cli.main(["run", "--connect", "udpin:127.0.0.1:0", "--arm", "--mission",
                   f"waypoints:{path}", "--heartbeat-timeout", "0.2", "--quiet"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("mavobs: ") and "Traceback" not in err, err
    assert str(path) in lines[0] and key in lines[0] and rng in lines[0], lines[0]


def test_shipped_missions_load():
    from mavobs.trajectories.waypoints import load_mission

    for p in (CONFIG_DIR / "missions").glob("*.toml"):
        load_mission(p)
