"""Estimator resets (issue 12, sim-vehicle --ekf-reset): the reported estimate jumps and stays
offset while the truth does not move; the lane-switch STATUSTEXTs; the vehicle, hovering on
its own controllers, does not move (ArduCopter shifts its targets by the reset); a target sent
in the estimate's frame after the reset lands where the estimate means."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model.params import load_vehicle
from sim_vehicle import autopilot as AP
from sim_vehicle.ekf import Reset, parse_reset
from sim_vehicle.simulator import SimConfig, Simulator

RESET = Reset(8_000_000, (4.0, -3.0, 0.5), math.radians(30.0))


def make_sim(**kw):
    return Simulator(SimConfig(ekf_warmup_s=0.0, vehicle=load_vehicle("ekbf_smc"), lockstep=True, quiet=True, noise=False, **kw))


def run_to(sim, t_s):
    end = int(t_s * 1e6)
    while sim.plant.t_us < end:
        sim.plant.advance_to(min(end, (sim.plant.t_us // 100_000 + 1) * 100_000))
        sim.events(sim.plant.t_us)


def hover(sim):
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.ap.takeoff(5.0, 0) == AP.ACCEPTED
    run_to(sim, 7.9)


def test_parse_reset():
    assert parse_reset("20:4,-3,0.5,30") == Reset(20_000_000, (4.0, -3.0, 0.5), pytest.approx(math.radians(30)))
    assert parse_reset("1.5:0,0,-1").dyaw_rad == 0.0
    for bad in ("20", "20:1,2", "a:1,2,3", "-1:1,2,3", "1:1,2,3,4,5", "1:nan,0,0"):
        with pytest.raises(ValueError, match="--ekf-reset"):
            parse_reset(bad)


def test_the_estimate_jumps_and_stays_offset_the_truth_and_the_vehicle_do_not_move():
    sim = make_sim(ekf_resets=[RESET])
    hover(sim)
    before = sim.telem.build("LOCAL_POSITION_NED", sim.plant.t_us)
    att0 = sim.telem.build("ATTITUDE", sim.plant.t_us)
    truth0 = sim.plant.x[0:3].copy()
    sim.ap.status_texts.clear()
    run_to(sim, 8.0)
    assert sim.ap.status_texts[:2] == ["EKF3 lane switch 1", "EKF primary changed:1"]
    run_to(sim, 14.0)
    after = sim.telem.build("LOCAL_POSITION_NED", sim.plant.t_us)
    att1 = sim.telem.build("ATTITUDE", sim.plant.t_us)
    for a, b, d in zip((before.x, before.y, before.z), (after.x, after.y, after.z), RESET.dpos_ned_m):
        assert b - a == pytest.approx(d, abs=0.02)
    assert math.remainder(att1.yaw - att0.yaw - RESET.dyaw_rad, 2 * math.pi) == pytest.approx(0.0, abs=0.01)
    assert sim.plant.x[0:3] == pytest.approx(truth0, abs=0.02)          # the vehicle held still
    assert abs(after.vx) < 0.05 and abs(after.vy) < 0.05                # velocities do not jump
    gp = sim.telem.build("GLOBAL_POSITION_INT", sim.plant.t_us)
    assert gp.relative_alt == pytest.approx(-after.z * 1000, abs=1)
    assert gp.hdg == pytest.approx(math.degrees(att1.yaw) % 360 * 100, abs=2)
    # the raw GPS does not jump; SIMSTATE (the truth) neither
    gps = sim.telem.build("GPS_RAW_INT", sim.plant.t_us)
    assert gps.lat == pytest.approx(round(-35.363261 * 1e7), abs=2)
    assert sim.telem.build("SIMSTATE", sim.plant.t_us).yaw == pytest.approx(0.0, abs=0.01)
    # ATTITUDE_TARGET is reported in the estimate's frame too
    q = sim.telem.build("ATTITUDE_TARGET", sim.plant.t_us).q
    assert 2 * math.atan2(q[3], q[0]) == pytest.approx(RESET.dyaw_rad, abs=0.01)


def test_targets_in_the_estimates_frame_are_taken_back_to_the_truth():
    sim = make_sim(ekf_resets=[RESET])
    hover(sim)
    run_to(sim, 9.0)
    lp = sim.telem.build("LOCAL_POSITION_NED", sim.plant.t_us)
    att = sim.telem.build("ATTITUDE", sim.plant.t_us)
    # hold where the estimate says the vehicle is, at the estimate's heading: no motion
    m = mavlink.MAVLink_set_position_target_local_ned_message(
        sim.plant.t_us // 1000, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b100111111000, lp.x, lp.y, lp.z,
        0, 0, 0, 0, 0, 0, att.yaw, 0)
    truth0 = sim.plant.x[0:9].copy()
    sim.ap.set_position_target_local_ned(m, sim.plant.t_us)
    run_to(sim, 14.0)
    assert sim.plant.x[0:3] == pytest.approx(truth0[0:3], abs=0.03)
    assert sim.plant.x[8] == pytest.approx(truth0[8], abs=0.01)
    # a level attitude target at the estimate's heading: the true heading stays
    q = [math.cos(att.yaw / 2), 0.0, 0.0, math.sin(att.yaw / 2)]
    sim.ap.set_attitude_target(mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, AP.RATE_BITS, q, 0, 0, 0, 0.5), sim.plant.t_us)
    run_to(sim, 16.0)
    assert sim.plant.x[8] == pytest.approx(truth0[8], abs=0.01)


def test_resets_add_up_and_lanes_alternate():
    sim = make_sim(ekf_resets=[Reset(1_000_000, (1.0, 0.0, 0.0), 0.1), Reset(2_000_000, (0.0, 2.0, 0.0), -0.3)])
    run_to(sim, 3.0)
    texts = [s for s in sim.ap.status_texts if "lane" in s or "primary" in s]
    assert texts == ["EKF3 lane switch 1", "EKF primary changed:1", "EKF3 lane switch 0", "EKF primary changed:0"]
    lp = sim.telem.build("LOCAL_POSITION_NED", sim.plant.t_us)
    assert (lp.x, lp.y) == pytest.approx((1.0, 2.0), abs=1e-9)
    assert sim.telem.build("ATTITUDE", sim.plant.t_us).yaw == pytest.approx(-0.2, abs=1e-9)
