"""PX4 ULog replay on the real logs of tests/data (README there): the PX4 1.16 SITL offboard
flight and the older AUAV-X2.1 hardware log replay through hgo, smo and ekbf, with PX4's own
resets (its reset counters), the flight phases and the flight modes from vehicle_status; the
PX4 tlog of the same flight names the same PX4 modes."""

from pathlib import Path

import numpy as np
import pytest

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay import output
from mavobs.replay.session import flight_modes, phase_spans, replay_file, summary_lines
from mavobs.replay.ulog import read_ulog

DATA = Path(__file__).resolve().parents[1] / "data"
SITL_ULG = DATA / "px4-1.16-sih-offboard.ulg"
SITL_TLOG = DATA / "px4-1.16-sih-offboard.tlog"
HW_ULG = DATA / "px4-auav-x21-hardware.ulg"
VEHICLE = load_vehicle("ekbf_smc")
OBSERVERS = ["hgo", "smo", "ekbf"]


@pytest.fixture(scope="module")
def sitl():
    return replay_file(SITL_ULG, OBSERVERS, VEHICLE, progress=False)


@pytest.fixture(scope="module")
def hardware():
    return replay_file(HW_ULG, OBSERVERS, VEHICLE, progress=False, all_phases=True)


def test_sitl_ulog_replays_through_three_observers(sitl):
    res = sitl
    text = "\n".join(summary_lines(res))
    assert res.track.describe().startswith("sysid 1: ") and "PX4 quadrotor" in res.track.describe()
    assert "ULog PX4 v1.16.0" in text and "topic missing" not in text
    # 51 s flight: most of it scored; every observer ran and scored the airborne samples
    assert res.replay.idx.size > 5000
    for r in res.replay.runs:
        assert r.errors == 0 and r.diverged == 0
    for s in res.scores:
        assert s.n > 4000
        rms = np.asarray(s.rms)
        assert np.all(np.isfinite(rms[:3])) and np.all(rms[:3] < 0.5)     # vx, vy, vz m/s
    # the vehicle flew: takeoff to 5 m, the attitude setpoint climbed it to about 9.4 m
    z = res.track.values[:, S.Z]
    assert 8.0 < np.nanmax(z) < 11.0


def test_sitl_ulog_reports_px4_resets_phases_and_modes(sitl):
    res = sitl
    rs = res.track.autopilot_resets
    # PX4's counters: xy/z/vxy resets at start-up (EKF origin and GPS), heading resets at 2.5 s
    # and in flight at 16.6 s (time_boot_ms), said with PX4's own deltas
    assert len(rs) >= 2
    causes = " | ".join(r.cause for r in rs)
    assert "PX4 reset counter" in causes and "heading 1->2" in causes and "z 1->3" in causes
    inflight = [r for r in rs if "heading 1->2" in r.cause]
    assert len(inflight) == 1 and 16_000_000 <= inflight[0].t_us <= 17_500_000
    # each counter change is told with its own reset: xy 3->4 is at 3.4 s, not in flight
    assert "xy 3->4" not in inflight[0].cause
    assert any("xy 3->4" in r.cause and r.t_us < 5_000_000 for r in rs)
    sp = phase_spans(res)
    kinds = [s["phase"] for s in sp]
    assert kinds[0] == "disarmed" and "airborne" in kinds and kinds[-1] == "disarmed"
    air = sum(s["duration_s"] for s in sp if s["phase"] == "airborne")
    assert 30.0 < air < 42.0              # vehicle_land_detected: in air 12.2 .. 48.9 s of boot
    modes = [m["mode"] for m in flight_modes(res)]
    assert modes[:4] == ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LOITER", "OFFBOARD"]
    assert "AUTO.LAND" in modes
    entry = output.log_entry(res, "sitl")
    assert entry["modes"][3]["mode"] == "OFFBOARD" and entry["damage"]["format"] == "ulog"
    assert entry["autopilot_resets"] and entry["phases"]


def test_hardware_ulog_of_an_older_px4_says_what_it_lacks(hardware):
    res = hardware
    dmg = res.damage
    text = "\n".join(summary_lines(res))
    # PX4 of 2016: no vehicle_angular_velocity (rates from vehicle_attitude.rollspeed...), no
    # land detector, no heading reset counter; the logger's dropouts counted
    assert dmg.topics_used["body rates"] == "vehicle_attitude.rollspeed/pitchspeed/yawspeed"
    missing = " ".join(dmg.topics_missing)
    assert "vehicle_angular_velocity" in missing and "vehicle_land_detected" in missing
    assert "heading_reset_counter" in missing
    assert dmg.dropouts == 4 and "logger dropouts: 4" in text
    # never armed (arming_state INIT), no horizontal fix: attitude only, every phase scored
    assert "xy_valid or v_xy_valid never set" in text
    assert "modes: MANUAL at 0.0 s" in text and "autopilot estimate resets: none found" in text
    assert [s["phase"] for s in phase_spans(res)] == ["disarmed"]
    assert res.replay.idx.size > 6000
    for r in res.replay.runs:
        assert r.errors == 0 and r.diverged == 0
    ekbf = [s for s in res.scores if s.name == "ekbf"][0]
    assert ekbf.n > 6000 and np.all(np.isfinite(np.asarray(ekbf.rms)[3:6]))   # body-rate channels


def test_hardware_ulog_default_phases_exclude_the_disarmed_bench_time():
    res = replay_file(HW_ULG, ["hgo"], VEHICLE, progress=False)
    text = "\n".join(summary_lines(res))
    assert "phases: scored 0.0 s airborne; excluded 68.9 s disarmed" in text
    assert res.scores[0].n == 0


def test_px4_tlog_names_px4_modes_as_the_ulog_does():
    res = replay_file(SITL_TLOG, ["hgo"], VEHICLE, progress=False)
    tl = [(m["time_boot_ms"], m["mode"]) for m in flight_modes(res)]
    ul = [(t // 1000, m) for t, m in read_mode_changes()]
    assert [m for _, m in tl] == ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LOITER", "OFFBOARD",
                                  "AUTO.LAND", "AUTO.LOITER"]
    # every tlog mode change is one of the ULog's, within the HEARTBEAT's 1 s period (the
    # ULog's brief AUTO.LOITER between OFFBOARD and AUTO.LAND, 12 ms, fell between heartbeats)
    for t, m in tl[1:]:
        near = [tu for tu, mu in ul if mu == m and 0 <= t - tu <= 1100]
        assert near, (t, m, ul)


def read_mode_changes():
    """(t_us, mode) of the SITL ULog's nav_state changes: its HEARTBEAT stream (order 0, one
    message per vehicle_status sample) at the vehicle_status timestamps."""
    rd = read_ulog(str(SITL_ULG))
    st = [s for s in rd.streams if s.order == 0 and s.t_us.size > 1][0]
    names = [st.make(k).mode_name for k in range(st.t_us.size)]
    return [(int(st.t_us[k]), names[k]) for k in range(len(names))
            if k == 0 or names[k] != names[k - 1]]
