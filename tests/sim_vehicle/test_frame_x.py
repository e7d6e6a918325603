"""sim_vehicle flying ArduPilot's QUAD X (and "+"): the kernel mixes with mavobs.model.mixing's
matrices, the papers' "+" keeps its written-out expressions bit for bit, FRAME_CLASS /
FRAME_TYPE report the layout (read-only), ``--frame`` selects it. In-process, no sockets."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import frames
from mavobs.model import mixing
from mavobs.model.params import load_vehicle
from sim_vehicle import autopilot as AP
from sim_vehicle import cli
from sim_vehicle import kernel as K
from sim_vehicle.params import ParamError, check_simulable, default_table
from sim_vehicle.simulator import SimConfig, Simulator

FRAMES = ("plus", "x", "plus_ardupilot")


def make_sim(frame, vehicle="ekbf_smc"):
    v = load_vehicle(vehicle).replace(frame=frame)
    return Simulator(SimConfig(ekf_warmup_s=0.0, vehicle=v, lockstep=True, quiet=True, noise=False))


def fly(sim, seconds):
    end = sim.plant.t_us + int(seconds * 1e6)
    while sim.plant.t_us < end:
        sim.plant.advance_to(min(end, sim.plant.t_us + 20_000))
        sim.ap.update(sim.plant.t_us)


def airborne(sim, alt=5.0):
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.ap.takeoff(alt, 0) == AP.ACCEPTED
    fly(sim, 8.0)
    assert sim.plant.x[2] == pytest.approx(alt, abs=0.05)
    return sim


def att_target(sim, roll_ned=0.0, pitch_ned=0.0, yaw_ned=0.0):
    q = [float(c) for c in frames.quat_from_euler(roll_ned, pitch_ned, yaw_ned)]
    msg = mavlink.MAVLink_set_attitude_target_message(int(sim.plant.t_us // 1000), 1, 1, AP.RATE_BITS,
                                                      q, 0.0, 0.0, 0.0, 0.5)
    sim.ap.set_attitude_target(msg, sim.plant.t_us)


@pytest.mark.parametrize("frame", ["x", "plus_ardupilot"])
@pytest.mark.parametrize("seed", range(4))
def test_kernel_mixer_realises_the_wrench_of_the_layout(frame, seed):
    v = load_vehicle("ekbf_smc").replace(frame=frame)
    rng = np.random.default_rng(seed)
    wrench = np.array([v.hover_thrust_n * rng.uniform(0.5, 1.5), *rng.uniform(-0.05, 0.05, 2),
                       rng.uniform(-0.005, 0.005)])
    wc = np.empty(4)
    K.mix(*wrench, v.vector(), v.rotor_speed_min_rad_s, v.rotor_speed_max_rad_s, wc, mixing.kernel_mixer(v))
    np.testing.assert_allclose(mixing.inputs_from_rotor_speeds(wc, v)[:4], wrench, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(wc, mixing.rotor_speeds_from_inputs(wrench, v), rtol=1e-9)


def test_x_mixer_gives_up_yaw_before_roll_when_saturated():
    v = load_vehicle("ekbf_smc").replace(frame="x")
    wc = np.empty(4)
    tx = 0.9 * v.hover_thrust_n * v.arm_m * math.sqrt(0.5) / 2
    K.mix(v.hover_thrust_n * 1.8, tx, 0.0, 0.5, v.vector(), 0.0, v.rotor_speed_max_rad_s, wc,
          mixing.kernel_mixer(v))
    u = mixing.inputs_from_rotor_speeds(wc, v)
    assert u[1] == pytest.approx(tx, rel=1e-6)
    assert 0 <= u[3] < 0.5
    assert np.all(wc <= v.rotor_speed_max_rad_s + 1e-9)


@pytest.mark.parametrize("frame", FRAMES)
def test_x_and_plus_fly_the_same_attitude_and_the_truth_is_the_layouts_mixing(frame):
    sim = airborne(make_sim(frame))
    att_target(sim, roll_ned=0.2, pitch_ned=-0.15, yaw_ned=0.6)
    fly(sim, 0.4)                                       # mid-manoeuvre: real torques
    p = sim.plant
    u, w = p.inputs(), p.w.copy()
    assert np.abs(u[1:4]).max() > 1e-3
    np.testing.assert_allclose(mixing.inputs_from_rotor_speeds(w, sim.cfg.vehicle), u, rtol=1e-10, atol=1e-14)
    fly(sim, 2.0)                                       # (within GUID_TIMEOUT)
    rpy = frames.euler_model_to_ned(*p.x[6:9])
    np.testing.assert_allclose(rpy, (0.2, -0.15, 0.6), atol=0.01)


def test_papers_plus_truth_is_the_written_out_paper_expressions_bit_for_bit():
    sim = airborne(make_sim("plus"))
    att_target(sim, roll_ned=0.3, pitch_ned=0.2, yaw_ned=-0.8)
    fly(sim, 0.3)
    p = sim.plant
    # advance one physics step by hand so w and u belong to the same step
    p.advance_to(p.t_us + p.dt_us)
    w = p.w
    v = sim.cfg.vehicle
    b, d, l = v.thrust_coeff_n_s2, v.drag_coeff_n_m_s2, v.arm_m
    w1s, w2s, w3s, w4s = (float(x) * float(x) for x in w)
    expect = [b * (w1s + w2s + w3s + w4s), l * b * (w4s - w2s), l * b * (w3s - w1s),
              d * (w2s + w4s - w1s - w3s), w[1] + w[3] - w[0] - w[2]]
    assert list(p.inputs()) == expect


def test_servo_outputs_of_an_x_are_ardupilots_motor_order():
    """Rolling right (FRD), an X raises its left motors 2 (back left) and 3 (front left)."""
    sim = airborne(make_sim("x"))
    att_target(sim, roll_ned=0.4)
    sim.plant.advance_to(sim.plant.t_us + 30_000)       # the rate loop pushes hardest now
    pwm = sim.telem.servo_pwm()
    assert min(pwm[1], pwm[2]) > max(pwm[0], pwm[3]), pwm
    # the companion's path turns them back into the rotor commands
    w = mixing.rotor_speeds_from_servo_pwm(np.array(pwm, float), sim.cfg.vehicle, sim.params["MOT_THST_EXPO"])
    np.testing.assert_allclose(w, sim.plant.rotor_commands(), rtol=5e-3)


@pytest.mark.parametrize("frame, ftype", [("plus", 6), ("x", 1), ("plus_ardupilot", 0)])
def test_frame_class_and_type_report_the_layout_read_only(frame, ftype):
    t = default_table(load_vehicle("ekbf_smc").replace(frame=frame))
    assert t["FRAME_CLASS"] == 1 and t["FRAME_TYPE"] == ftype
    assert t.param("FRAME_TYPE").ptype == mavlink.MAV_PARAM_TYPE_INT8
    with pytest.raises(ParamError, match="FRAME_TYPE"):
        t.set("FRAME_TYPE", 3)
    with pytest.raises(ParamError, match="FRAME_CLASS"):
        t.set("FRAME_CLASS", 2)


def test_a_vehicle_without_a_layout_is_refused():
    with pytest.raises(ValueError, match="frame 'none' has no rotor layout"):
        check_simulable(load_vehicle("ekbf_smc").replace(frame="none"), 1e-3)


def test_cli_frame_flag_selects_the_layout():
    sim = cli.build(cli.build_parser().parse_args(["--frame", "x", "--lockstep", "--no-out", "--quiet"]))
    assert sim.cfg.vehicle.frame == "x" and sim.params["FRAME_TYPE"] == 1
    assert sim.plant.mx[0] == 1.0
    np.testing.assert_array_equal(sim.plant.mx, mixing.kernel_mixer(sim.cfg.vehicle))
    sim = cli.build(cli.build_parser().parse_args(["--lockstep", "--no-out", "--quiet"]))
    assert sim.cfg.vehicle.frame == "plus" and sim.params["FRAME_TYPE"] == 6


def test_live_vehicle_change_keeps_the_layout():
    sim = make_sim("x")
    sim.params.set("SIM_MASS", 0.8)
    assert sim.plant.vehicle.frame == "x" and sim.plant.mx[0] == 1.0
    np.testing.assert_array_equal(sim.plant.mx, mixing.kernel_mixer(sim.plant.vehicle))
