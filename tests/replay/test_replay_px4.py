"""A PX4-style log: the 20 Hz sim_vehicle log rewritten as PX4 streams it in its default
("normal") MAVLink mode (PX4 mavlink_main.cpp: LOCAL_POSITION_NED at 1 Hz, GLOBAL_POSITION_INT
faster, SERVO_OUTPUT_RAW_0), with PX4's HEARTBEAT (MAV_AUTOPILOT_PX4, custom mode main_mode << 16)
and none of ArduCopter's MOT_* parameters. No real PX4 log is at hand; the true state is known
here, so the replay is checked against it."""

from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.collect import PX4_THR_MDL_FAC
from mavobs.replay.session import replay_file
from sim_vehicle.links import TlogWriter
from mavobs.data import SAMPLE_TLOG, SAMPLE_TRUTH

DATA = Path(__file__).resolve().parents[1] / "data"
VEHICLE = load_vehicle("ekbf_smc")
PX4_OFFBOARD = 6 << 16        # px4_custom_mode: main_mode in bits 16-23


def px4_log(dst: Path, thr_mdl_fac: float | None = None) -> Path:
    src = mavutil.mavlink_connection(str(SAMPLE_TLOG), dialect="ardupilotmega")
    out = TlogWriter(str(dst))
    enc: dict = {}
    last_local_ms = None
    n_hb = 0
    while True:
        m = src.recv_match()
        if m is None:
            break
        t = m.get_type()
        if t == "BAD_DATA":
            continue
        key = (m.get_srcSystem(), m.get_srcComponent())
        if t == "PARAM_VALUE" and m.param_id.startswith("MOT_"):
            continue                                     # PX4 has no MOT_* parameters
        if t == "LOCAL_POSITION_NED":
            if last_local_ms is not None and m.time_boot_ms - last_local_ms < 1000:
                continue                                 # PX4 normal mode: 1 Hz
            last_local_ms = m.time_boot_ms
        if t == "HEARTBEAT" and m.get_srcComponent() == 1:
            m = mavlink.MAVLink_heartbeat_message(m.type, mavlink.MAV_AUTOPILOT_PX4, m.base_mode,
                                                  PX4_OFFBOARD, m.system_status, 3)
            n_hb += 1
            if thr_mdl_fac is not None and n_hb == 2:
                p = mavlink.MAVLink_param_value_message(b"THR_MDL_FAC", thr_mdl_fac,
                                                        mavlink.MAV_PARAM_TYPE_REAL32, 900, 1)
                e = enc.setdefault(key, mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
                out.record(p.pack(e), int(src.timestamp * 1e6))
        e = enc.setdefault(key, mavlink.MAVLink(None, srcSystem=key[0], srcComponent=key[1]))
        out.record(m.pack(e), int(src.timestamp * 1e6))
    out.close()
    return dst


def _truth_at(t_s):
    tr = np.genfromtxt(SAMPLE_TRUTH, delimiter=",", names=True)
    return np.column_stack([np.interp(t_s, tr["t_s"], tr[n]) for n in S.STATE_NAMES])


def test_a_px4_style_log_replays_from_its_global_position_with_px4_thrust_model(tmp_path):
    res = replay_file(px4_log(tmp_path / "px4.tlog"), ["hgo"], VEHICLE, progress=False)
    tr = res.track
    assert "PX4" in tr.describe()
    # no MOT_THST_EXPO: PX4's linear default, said so, not ArduCopter's 0.65
    assert tr.thrust_expo == PX4_THR_MDL_FAC and "PX4" in tr.thrust_expo_source
    rep = res.replay
    # LOCAL_POSITION_NED at 1 Hz is sparse: positions come from GLOBAL_POSITION_INT
    assert (tr.pos_src[rep.idx] == 2).sum() > 0.5 * rep.idx.size
    run = rep.runs[0]
    ok = run.scored
    assert ok.sum() > 300 and run.errors == 0 and run.diverged == 0
    truth = _truth_at(rep.track.t_us[rep.idx] / 1e6)
    vel = np.sqrt(np.mean((run.x[ok][:, S.VEL] - truth[ok][:, S.VEL]) ** 2, axis=0))
    # the ArduCopter-rate log gives 0.07-0.15 m/s (test_replay_truth); GLOBAL_POSITION_INT's
    # 1 cm / 1 mm quantisation and a lower rate cost a little
    assert np.all(vel < 0.35), vel


def test_thr_mdl_fac_in_a_px4_log_is_used_for_the_servo_inputs(tmp_path):
    res = replay_file(px4_log(tmp_path / "px4.tlog", thr_mdl_fac=0.3), ["hgo"], VEHICLE, progress=False)
    assert res.track.thrust_expo == pytest.approx(0.3)
    assert "THR_MDL_FAC" in res.track.thrust_expo_source
