"""In-process: the EKF warm-up and pre-arm checks as ArduCopter 4.x shows them (issue 12,
sim_vehicle.ekf): stages, flags, arming refusals, the 30 s PreArm display, SYS_STATUS's pre-arm
bit, GLOBAL_POSITION_INT before the origin, a position mode refused while armed without one."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model.params import load_vehicle
from sim_vehicle import autopilot as AP
from sim_vehicle import ekf as E
from sim_vehicle.simulator import SimConfig, Simulator

PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


def make_sim(**kw):
    return Simulator(SimConfig(vehicle=load_vehicle("ekbf_smc"), lockstep=True, quiet=True, noise=False, **kw))


def run_to(sim, t_s, texts=None):
    """Advance to t_s in 100 ms events, collecting (t_s, text) of the STATUSTEXTs."""
    end = int(t_s * 1e6)
    while sim.plant.t_us < end:
        t = min(end, (sim.plant.t_us // 100_000 + 1) * 100_000)
        sim.plant.advance_to(t)
        sim.events(sim.plant.t_us)
        if texts is not None:
            texts += [(sim.plant.t_us / 1e6, s) for s in sim.ap.status_texts]
        sim.ap.status_texts.clear()
    return texts


def prearm_bit(sim):
    m = sim.telem.build("SYS_STATUS", sim.plant.t_us)
    assert m.onboard_control_sensors_present & PREARM and m.onboard_control_sensors_enabled & PREARM
    return bool(m.onboard_control_sensors_health & PREARM)


def test_default_is_ready_from_boot_as_before():
    sim = make_sim()
    run_to(sim, 1.0)
    assert sim.ekf.flags(0) == E.FLAGS_READY == 0x33f and prearm_bit(sim)
    assert sim.telem.available("LOCAL_POSITION_NED", 0)
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED


def test_stages_flags_texts_and_arming_in_guided():
    sim = make_sim(ekf_warmup_s=40.0, ekf_align_s=10.0)
    assert sim.ap.set_mode(AP.GUIDED, 0) == AP.ACCEPTED      # disarmed: any mode (Copter::set_mode)
    texts = []
    run_to(sim, 2.0, texts)
    assert sim.ekf.flags(sim.plant.t_us) == mavlink.EKF_UNINITIALIZED and not prearm_bit(sim)
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.FAILED
    assert sim.ap.status_texts[-1] == "Arm: AHRS: EKF3 still initialising"
    # even forced: mandatory checks
    assert sim.ap.arm(True, True, sim.plant.t_us) == AP.FAILED
    gp = sim.telem.build("GLOBAL_POSITION_INT", sim.plant.t_us)
    assert (gp.lat, gp.lon, gp.alt, gp.relative_alt) == (0, 0, 0, 0)
    assert sim.telem.build("GPS_RAW_INT", sim.plant.t_us).fix_type == mavlink.GPS_FIX_TYPE_NO_FIX
    run_to(sim, 20.0, texts)
    assert sim.ekf.flags(sim.plant.t_us) == 0xa7 and not prearm_bit(sim)
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.FAILED
    assert sim.ap.status_texts[-1] == "Arm: AHRS: waiting for home"
    gp = sim.telem.build("GLOBAL_POSITION_INT", sim.plant.t_us)
    assert gp.lat == round(-35.363261 * 1e7) and gp.relative_alt == 0        # the raw GPS fix
    assert not sim.telem.available("LOCAL_POSITION_NED", sim.plant.t_us)
    assert not sim.telem.available("HOME_POSITION", sim.plant.t_us)
    run_to(sim, 41.0, texts)
    assert sim.ekf.flags(sim.plant.t_us) == 0x33f and prearm_bit(sim)
    assert sim.telem.available("LOCAL_POSITION_NED", sim.plant.t_us)
    said = [(t, s) for t, s in texts if s.startswith(("EKF3", "PreArm"))]
    assert said[:2] == [(5.0, "EKF3 IMU0 initialised"), (5.0, "EKF3 IMU1 initialised")]
    assert (10.0, "EKF3 IMU0 tilt alignment complete") in said
    assert (10.0, "EKF3 IMU1 MAG0 initial yaw alignment complete") in said
    # AP_Arming::update: the first display at the first 1 Hz update past 30 s of boot
    assert [t for t, s in said if s.startswith("PreArm:")] == [31.0]
    assert (31.0, "PreArm: AHRS: waiting for home") in said
    assert (40.0, "EKF3 IMU0 origin set") in said and (40.0, "EKF3 IMU1 is using GPS") in said
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED


def test_a_mode_without_position_arms_after_alignment_but_guided_is_refused_while_armed():
    sim = make_sim(ekf_warmup_s=40.0, ekf_align_s=5.0)
    run_to(sim, 6.0)
    assert prearm_bit(sim)                           # STABILIZE needs no position
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED
    assert sim.ap.set_mode(AP.GUIDED, sim.plant.t_us) == AP.FAILED
    assert sim.ap.status_texts[-1] == "Mode change to GUIDED failed: requires position"
    assert sim.ap.mode == AP.STABILIZE
    assert sim.ap.set_mode(AP.GUIDED_NOGPS, sim.plant.t_us) == AP.ACCEPTED
    run_to(sim, 40.5)
    assert sim.ap.set_mode(AP.GUIDED, sim.plant.t_us) == AP.ACCEPTED


def test_prearm_fail_never_clears_is_shown_every_30_s_and_a_forced_arm_skips_it():
    sim = make_sim(prearm_fail=["Hardware safety switch"])
    texts = run_to(sim, 65.0, [])
    assert not prearm_bit(sim)
    assert [t for t, s in texts if s == "PreArm: Hardware safety switch"] == [31.0, 62.0]
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.FAILED
    assert sim.ap.status_texts[-1] == "Arm: Hardware safety switch"
    assert sim.ap.arm(True, True, sim.plant.t_us) == AP.ACCEPTED
    run_to(sim, 66.0)
    assert prearm_bit(sim)                           # healthy while armed (GCS.cpp)


def test_checks_that_start_failing_are_shown_within_4_s():
    sim = make_sim()
    run_to(sim, 40.0)
    sim.ap.failsafe = True                           # a pre-arm check that passed now fails
    texts = run_to(sim, 46.0, [])
    assert [t for t, s in texts if s.startswith("PreArm:")] == [41.0]
