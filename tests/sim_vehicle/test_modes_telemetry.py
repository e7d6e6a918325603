"""In-process: GUIDED position/velocity targets, RTL, GCS failsafe, STABILIZE from RC override,
and what telemetry reports (frames, home, servo outputs, truth)."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import frames
from mavobs.model import mixing
from sim_vehicle import autopilot as AP
from sim_vehicle.telemetry import SERVO_FROM_ROTOR, EARTH_R

from test_kernel_autopilot import airborne, make_sim, run_for


def pos_msg(x, y, z, frame=mavlink.MAV_FRAME_LOCAL_NED, mask=0b110111111000, vx=0.0, vy=0.0, vz=0.0, yaw=0.0):
    return mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, x, y, z, vx, vy, vz,
                                                                 0, 0, 0, yaw, 0)


def test_position_target_local_ned_flies_there():
    sim = airborne(make_sim())
    sim.ap.set_position_target_local_ned(pos_msg(4.0, -3.0, -6.0), sim.plant.t_us)
    run_for(sim, 12.0)
    np.testing.assert_allclose(frames.vec_nwu_to_ned(sim.plant.x[0:3]), [4.0, -3.0, -6.0], atol=0.05)


def test_body_offset_and_velocity_targets():
    sim = airborne(make_sim())
    # yaw to 90 deg (east) first, then 2 m forward in BODY_OFFSET_NED = 2 m east
    sim.ap.set_position_target_local_ned(pos_msg(0.0, 0.0, -5.0, mask=0b100111111000, yaw=math.pi / 2), sim.plant.t_us)
    run_for(sim, 6.0)
    assert frames.euler_model_to_ned(*sim.plant.x[6:9])[2] == pytest.approx(math.pi / 2, abs=0.02)
    sim.ap.set_position_target_local_ned(pos_msg(2.0, 0.0, 0.0, frame=mavlink.MAV_FRAME_BODY_OFFSET_NED,
                                                 mask=0b110111111000), sim.plant.t_us)
    run_for(sim, 8.0)
    ned = frames.vec_nwu_to_ned(sim.plant.x[0:3])
    np.testing.assert_allclose(ned, [0.0, 2.0, -5.0], atol=0.05)
    # velocity 1 m/s north, then GUID_TIMEOUT stops it
    sim.ap.set_position_target_local_ned(pos_msg(0, 0, 0, mask=0b110111000111, vx=1.0), sim.plant.t_us)
    run_for(sim, 2.5)
    assert sim.plant.x[3] == pytest.approx(1.0, abs=0.15)
    run_for(sim, 3.0)
    assert abs(sim.plant.x[3]) < 0.2         # stopped (PI settling), not still at 1 m/s


def test_rtl_returns_home_lands_and_disarms():
    sim = airborne(make_sim())
    sim.ap.set_position_target_local_ned(pos_msg(10.0, 5.0, -5.0), sim.plant.t_us)
    run_for(sim, 10.0)
    sim.ap.set_mode(AP.RTL, sim.plant.t_us)
    peak = 0.0
    for _ in range(80):
        run_for(sim, 0.5)
        peak = max(peak, sim.plant.x[2])
    assert peak == pytest.approx(sim.params["RTL_ALT"] / 100, abs=0.3)
    np.testing.assert_allclose(sim.plant.x[0:2], 0.0, atol=0.5)
    assert sim.plant.on_ground and not sim.ap.armed


def test_gcs_failsafe_lands_when_the_gcs_goes_silent():
    sim = airborne(make_sim())
    sim.params.set("FS_GCS_ENABLE", 2)
    sim.ap.last_gcs_hb_us = sim.plant.t_us
    run_for(sim, 4.0)
    assert sim.ap.mode == AP.GUIDED
    run_for(sim, 1.5)
    assert sim.ap.mode == AP.LAND and sim.ap.failsafe


def test_stabilize_flies_from_rc_override():
    sim = make_sim()
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED        # STABILIZE, throttle low
    sim.ap.set_rc_override({3: 1000 + int(1000 * sim.params["MOT_THST_HOVER"] * 1.3)}, 0)
    run_for(sim, 2.0)
    assert sim.plant.x[2] > 1.0 and sim.plant.x[5] > 0.5
    sim.ap.set_rc_override({2: 1600}, sim.plant.t_us)       # pitch stick forward-ish
    run_for(sim, 1.0)
    pitch_ned = frames.euler_model_to_ned(*sim.plant.x[6:9])[1]
    assert pitch_ned == pytest.approx(0.2 * math.radians(30), abs=0.01)


def test_attitude_messages_agree_with_the_truth_in_ned():
    sim = make_sim()
    p = sim.plant
    p.x[:] = 0.0
    p.x[2] = 3.0
    p.x[6:9] = frames.euler_ned_to_model(0.1, 0.2, 1.0)
    p.x[9:12] = (0.3, -0.2, 0.1)
    t = 1_000_000
    att = sim.telem.build("ATTITUDE", t)
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((0.1, 0.2, 1.0), abs=1e-6)
    np.testing.assert_allclose([att.rollspeed, att.pitchspeed, att.yawspeed],
                               frames.model_euler_rates_to_body_rates_frd(p.x[6:9], p.x[9:12]), atol=1e-6)
    q = sim.telem.build("ATTITUDE_QUATERNION", t)
    np.testing.assert_allclose([q.q1, q.q2, q.q3, q.q4], frames.quat_from_euler(0.1, 0.2, 1.0), atol=1e-6)
    lp = sim.telem.build("LOCAL_POSITION_NED", t)
    assert lp.z == pytest.approx(-3.0) and lp.time_boot_ms == 1000
    ss = sim.telem.build("SIMSTATE", t)
    assert (ss.roll, ss.pitch, ss.yaw) == pytest.approx((0.1, 0.2, 1.0), abs=1e-6)


def test_global_position_is_about_home():
    sim = make_sim(home=(10.0, 20.0, 100.0))
    sim.plant.x[0:3] = frames.vec_ned_to_nwu([111.0, -50.0, -7.0])
    g = sim.telem.build("GLOBAL_POSITION_INT", 0)
    assert g.lat == pytest.approx((10.0 + math.degrees(111.0 / EARTH_R)) * 1e7, abs=1)
    assert g.lon == pytest.approx((20.0 + math.degrees(-50.0 / (EARTH_R * math.cos(math.radians(10))))) * 1e7, abs=1)
    assert g.relative_alt == 7000 and g.alt == 107000


def test_servo_outputs_rebuild_the_thrust_of_the_plant():
    """A companion rebuilds U1 from SERVO_OUTPUT_RAW through mixing's law and MOT_THST_EXPO."""
    sim = airborne(make_sim())
    sim.ap.set_attitude_target(mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, AP.RATE_BITS, list(frames.quat_from_euler(0.1, 0.0, 0.0)), 0, 0, 0, 0.5), sim.plant.t_us)
    run_for(sim, 1.0)
    so = sim.telem.build("SERVO_OUTPUT_RAW", sim.plant.t_us)
    pwm = [so.servo1_raw, so.servo2_raw, so.servo3_raw, so.servo4_raw]
    w = mixing.rotor_speeds_from_servo_pwm(pwm, sim.cfg.vehicle, sim.params["MOT_THST_EXPO"])
    u = mixing.inputs_from_rotor_speeds(w, sim.cfg.vehicle)
    assert u[0] == pytest.approx(sim.plant.inputs()[0], rel=0.02)
    assert frames.euler_model_to_ned(*sim.plant.x[6:9])[0] == pytest.approx(0.1, abs=0.01)
