"""What the replay runs the observers with: the flight configs a live flight uses (unless
--paper-configs), and the rotor layout the log's own frame parameters name."""

from pathlib import Path

import numpy as np
import pytest

from mavobs.cli import main
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.session import replay_file
from mavobs.data import SAMPLE_TLOG, SAMPLE_TRUTH

DATA = Path(__file__).resolve().parents[1] / "data"
VEHICLE = load_vehicle("ekbf_smc")


def _vel_rms_vs_truth(res):
    rep = res.replay
    tr = np.genfromtxt(SAMPLE_TRUTH, delimiter=",", names=True)
    t = rep.track.t_us[rep.idx] / 1e6
    truth = np.column_stack([np.interp(t, tr["t_s"], tr[n]) for n in S.STATE_NAMES])
    run = rep.runs[0]
    ok = run.scored
    return np.sqrt(np.mean((run.x[ok][:, S.VEL] - truth[ok][:, S.VEL]) ** 2, axis=0))


def test_kalman_filters_replay_with_their_flight_config_unless_the_papers_are_asked_for():
    flight = replay_file(SAMPLE_TLOG, ["ekbf"], VEHICLE, progress=False)
    paper = replay_file(SAMPLE_TLOG, ["ekbf"], VEHICLE, progress=False,
                        paper_configs=True)
    assert flight.replay.runs[0].config == "ekbf_flight" and paper.replay.runs[0].config == "ekbf"
    v_flight, v_paper = _vel_rms_vs_truth(flight), _vel_rms_vs_truth(paper)
    # paper 2's velocity process noise explains the unmodelled forces with a false tilt:
    # measured 0.24/0.10/0.13 m/s with ekbf_flight against 1.25/1.43/0.69 with the paper's
    assert np.all(v_flight < 0.4), v_flight
    assert np.all(v_flight < 0.5 * v_paper), (v_flight, v_paper)


def test_the_cli_says_which_config_each_observer_ran_with(capsys):
    assert main(["replay", str(SAMPLE_TLOG), "--observer", "hgo,ekf",
                 "--to", "5"]) == 0
    out = capsys.readouterr().out
    assert "observer hgo (config hgo)" in out and "observer ekf (config ekf_flight)" in out
    assert main(["replay", str(SAMPLE_TLOG), "--observer", "ekf", "--to", "5",
                 "--paper-configs"]) == 0
    assert "observer ekf (config ekf)" in capsys.readouterr().out


def test_the_real_2015_log_is_read_as_the_quad_x_its_frame_parameter_says(real_2015):
    res = replay_file(real_2015, ["hgo"], VEHICLE, progress=False)
    # ArduCopter 3.2's FRAME = 1 (X); the papers' vehicle is a "+"
    assert res.track.frame == "x" and "FRAME_TYPE 1" in res.track.frame_source


def test_a_log_without_frame_parameters_keeps_the_vehicle_files_layout():
    res = replay_file(SAMPLE_TLOG, ["hgo"], VEHICLE, progress=False, t_to=2.0)
    assert res.track.frame == VEHICLE.frame and "no FRAME_TYPE" in res.track.frame_source


@pytest.mark.parametrize("comp_id, mav_type, autopilot", [
    (191, 18, 8),     # mavobs run's own: MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID
    (100, 30, 3),     # a camera component on the vehicle's system id that names ArduPilot
])
def test_a_companions_own_tlog_replays_though_its_heartbeats_share_the_vehicles_sysid(
        tmp_path, comp_id, mav_type, autopilot):
    # mavobs run --tlog records both directions; the companion is system 1 too (component 191,
    # MAV_TYPE_ONBOARD_CONTROLLER): its HEARTBEAT last made replay drop system 1 as a GCS. A
    # component of another non-vehicle type (mavobs.mavlink.vehicle_types) is not the vehicle
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    from sim_vehicle.links import TlogWriter
    src = mavutil.mavlink_connection(str(SAMPLE_TLOG), dialect="ardupilotmega")
    out = TlogWriter(str(tmp_path / "companion.tlog"))
    comp = mavlink.MAVLink(None, srcSystem=1, srcComponent=comp_id)
    while True:
        m = src.recv_match()
        if m is None:
            break
        if m.get_type() == "BAD_DATA":
            continue
        out.record(m.get_msgbuf(), int(src.timestamp * 1e6))
        if m.get_type() == "HEARTBEAT":
            hb = mavlink.MAVLink_heartbeat_message(mav_type, autopilot, 0, 0, 4, 3)
            out.record(hb.pack(comp), int(src.timestamp * 1e6) + 4)
    out.close()
    res = replay_file(tmp_path / "companion.tlog", ["hgo"], VEHICLE, progress=False)
    assert res.track.sysid == 1 and "ArduPilot quadrotor" in res.track.describe()
    assert res.replay.idx.size > 550
