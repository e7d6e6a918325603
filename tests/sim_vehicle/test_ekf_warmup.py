"""In-process: the EKF warm-up and pre-arm checks as ArduCopter 4.x shows them (issue 12,
sim_vehicle.ekf), against the timeline measured on a real ArduCopter 4.7.0-dev SITL (quad,
copter.parm, --speedup 1): stages, flags, texts, the mode-dependent arming refusals, the 30 s
PreArm display, SYS_STATUS's pre-arm bit, which messages exist before the origin / the position,
a position mode refused while armed without a position; the scaling by --ekf-warmup / --ekf-align.
Deterministic (noise off, 100 ms steps), bounded (at most 66 simulated s per test)."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model.params import load_vehicle
from sim_vehicle import autopilot as AP
from sim_vehicle import ekf as E
from sim_vehicle.simulator import SimConfig, Simulator

PREARM = mavlink.MAV_SYS_STATUS_PREARM_CHECK


def make_sim(**kw):
    """The measured timeline (--ekf-warmup 42, the default too) unless kw say otherwise."""
    kw.setdefault("ekf_warmup_s", 42.0)
    return Simulator(SimConfig(vehicle=load_vehicle("ekbf_smc"), lockstep=True, quiet=True, noise=False,
                               seed=1, **kw))


def run_to(sim, t_s, texts=None):
    """Advance to t_s in 100 ms events, collecting (t_s, text) of the STATUSTEXTs."""
    end = int(round(t_s * 1e6))
    while sim.plant.t_us < end:
        t = min(end, (sim.plant.t_us // 100_000 + 1) * 100_000)
        sim.plant.advance_to(t)
        sim.events(sim.plant.t_us)
        if texts is not None:
            texts += [(round(sim.plant.t_us / 1e6, 3), s) for s in sim.ap.status_texts]
        sim.ap.status_texts.clear()
    return texts


def prearm_bit(sim):
    m = sim.telem.build("SYS_STATUS", sim.plant.t_us)
    assert m.onboard_control_sensors_present & PREARM and m.onboard_control_sensors_enabled & PREARM
    return bool(m.onboard_control_sensors_health & PREARM)


def arm_texts(sim, force=False):
    """Try to arm now: (result, the "Arm: ..." texts it gave)."""
    sim.ap.status_texts.clear()
    res = sim.ap.arm(True, force, sim.plant.t_us)
    said = [s for s in sim.ap.status_texts if s.startswith("Arm: ")]
    sim.ap.status_texts.clear()
    return res, said


def test_default_is_arducopters_warm_up():
    """The default emulator is not ready at boot, as ArduCopter 4.x: 42 s of warm-up."""
    from sim_vehicle import defaults
    assert defaults.DEFAULT_EKF_WARMUP_S == defaults.ARDUCOPTER_EKF_WARMUP_S == 42.0
    sim = Simulator(SimConfig(vehicle=load_vehicle("ekbf_smc"), lockstep=True, quiet=True, noise=False))
    sim.ap.set_mode(AP.GUIDED, 0)
    run_to(sim, 10.0)
    assert sim.ekf.flags(sim.plant.t_us) != E.FLAGS_READY
    assert not sim.telem.available("LOCAL_POSITION_NED", sim.plant.t_us)
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.FAILED
    run_to(sim, 43.0)
    assert sim.ekf.flags(sim.plant.t_us) == E.FLAGS_READY == 0x33f and prearm_bit(sim)
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED


def test_warm_up_0_is_ready_from_boot_without_texts():
    sim = make_sim(ekf_warmup_s=0.0)
    texts = run_to(sim, 1.0, [])
    assert sim.ekf.flags(0) == E.FLAGS_READY == 0x33f and prearm_bit(sim)
    for name in ("LOCAL_POSITION_NED", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "EKF_STATUS_REPORT"):
        assert sim.telem.available(name, 0), name
    assert not [s for _, s in texts if s.startswith(("EKF3", "GPS", "Field", "PreArm"))], texts
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED


def test_guided_follows_the_measured_4_7_sitl_timeline():
    sim = make_sim()
    assert sim.ap.set_mode(AP.GUIDED, 0) == AP.ACCEPTED      # disarmed: accepted without a position
    texts, seen = [], {}
    refusals = {}
    for step in range(1, 431):                               # to 43.0 s
        t = step / 10
        run_to(sim, t, texts)
        t_us = sim.plant.t_us
        seen[t] = (sim.ekf.flags(t_us), prearm_bit(sim), sim.telem.available("EKF_STATUS_REPORT", t_us),
                   sim.telem.available("HOME_POSITION", t_us), sim.telem.available("LOCAL_POSITION_NED", t_us))
        if t in (2.6, 8.0, 15.0, 21.0, 30.0, 39.0):
            refusals[t] = arm_texts(sim)
    said = [(t, s) for t, s in texts if not s.startswith("Mode")]
    assert said == [
        (4.0, "EKF3 IMU0 initialised"), (4.0, "EKF3 IMU1 initialised"),
        (5.6, "EKF3 IMU0 tilt alignment complete"), (5.6, "EKF3 IMU1 tilt alignment complete"),
        (9.6, "GPS 1: detected u-blox"),
        (19.6, "EKF3 IMU0 origin set"), (19.6, "EKF3 IMU1 origin set"), (19.6, "Field Elevation Set: 584m"),
        (30.1, "PreArm: Need Position Estimate"),              # AP_Arming::update's 30 s display
        (41.6, "EKF3 IMU0 is using GPS"), (41.6, "EKF3 IMU1 is using GPS"),
    ]
    assert not any("still initialising" in s for _, s in texts)
    # EKF_STATUS_REPORT: none before EKF3 starts, 0x400, 0x0 at the tilt alignment, 0xa7, 0x33f
    assert {seen[t][:1] + seen[t][2:3] for t in (0.1, 2.0, 3.5)} == {(None, False)}
    assert seen[3.6][0] == seen[5.5][0] == 0x400 and seen[3.6][2]
    assert seen[5.6][0] == seen[5.9][0] == 0x0
    assert {seen[t][0] for t in (6.0, 10.0, 19.6, 30.0, 41.7)} == {0xa7}
    assert seen[41.8][0] == seen[43.0][0] == 0x33f
    # home / origin from the origin (19.6 s); LOCAL_POSITION_NED only with the position (41.8 s)
    assert not seen[19.5][3] and seen[19.6][3] and seen[30.0][3]
    assert not seen[41.7][4] and seen[41.8][4]
    # the pre-arm bit for GUIDED: clear until the 1 Hz check after 0x33f
    assert not any(seen[t][1] for t in seen if t < 42.1) and seen[42.1][1] and seen[43.0][1]
    # every failing check says "Arm: ..." (up to 4), in AP_Arming_Copter's order
    assert refusals[2.6] == (AP.FAILED, ["Arm: Need Alt Estimate", "Arm: Accels inconsistent",
                                         "Arm: EKF attitude is bad", "Arm: AHRS: waiting for home"])
    assert refusals[8.0] == (AP.FAILED, ["Arm: Accels inconsistent", "Arm: AHRS: waiting for home"])
    assert refusals[15.0] == (AP.FAILED, ["Arm: Gyros inconsistent", "Arm: AHRS: waiting for home"])
    assert refusals[21.0] == (AP.FAILED, ["Arm: Gyros inconsistent", "Arm: Need Position Estimate"])
    assert refusals[30.0] == refusals[39.0] == (AP.FAILED, ["Arm: Need Position Estimate"])
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED


def test_global_position_and_gps_before_the_origin():
    sim = make_sim()
    run_to(sim, 9.5)
    gp = sim.telem.build("GLOBAL_POSITION_INT", sim.plant.t_us)
    assert (gp.lat, gp.lon, gp.alt, gp.relative_alt) == (0, 0, 0, 0)
    assert sim.telem.build("GPS_RAW_INT", sim.plant.t_us).fix_type == mavlink.GPS_FIX_TYPE_NO_GPS
    assert not sim.telem.build("SYS_STATUS", sim.plant.t_us).onboard_control_sensors_health \
        & mavlink.MAV_SYS_STATUS_SENSOR_GPS
    run_to(sim, 9.7)
    assert sim.telem.build("GPS_RAW_INT", sim.plant.t_us).fix_type == mavlink.GPS_FIX_TYPE_NO_FIX
    run_to(sim, 10.0)
    gp = sim.telem.build("GLOBAL_POSITION_INT", sim.plant.t_us)
    assert gp.lat == round(-35.363261 * 1e7) and gp.relative_alt == 0        # the raw GPS fix
    assert sim.telem.build("GPS_RAW_INT", sim.plant.t_us).fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
    assert sim.telem.build("SYS_STATUS", sim.plant.t_us).onboard_control_sensors_health \
        & mavlink.MAV_SYS_STATUS_SENSOR_GPS


def test_stabilize_passes_at_23_s_and_guided_needs_the_position_while_armed():
    sim = make_sim()
    texts = run_to(sim, 2.6, [])
    assert arm_texts(sim) == (AP.FAILED, ["Arm: Accels inconsistent", "Arm: EKF attitude is bad",
                                          "Arm: AHRS: not using configured AHRS type"])
    # forced: only the mandatory checks (the AHRS; STABILIZE needs no altitude)
    assert arm_texts(sim, force=True) == (AP.FAILED, ["Arm: AHRS: not using configured AHRS type"])
    run_to(sim, 10.0, texts)
    assert arm_texts(sim) == (AP.FAILED, ["Arm: Accels inconsistent"])
    run_to(sim, 15.0, texts)
    assert arm_texts(sim) == (AP.FAILED, ["Arm: Gyros inconsistent"])
    assert not prearm_bit(sim)
    run_to(sim, 23.0, texts)
    assert not prearm_bit(sim)                         # the 1 Hz check has not run yet
    run_to(sim, 23.1, texts)
    assert prearm_bit(sim)
    run_to(sim, 25.0, texts)
    assert not [s for _, s in texts if s.startswith("PreArm")]     # passed before the 30 s display
    sim.ap.params.set("DISARM_DELAY", 0)             # stay armed on the ground (no auto-disarm)
    assert arm_texts(sim) == (AP.ACCEPTED, [])
    # armed: a position mode needs Copter::position_ok (the position at 41.8 s), not the origin
    assert sim.ap.set_mode(AP.GUIDED, sim.plant.t_us) == AP.FAILED
    assert sim.ap.status_texts[-1] == "Mode change to GUIDED failed: requires position"
    assert sim.ap.mode == AP.STABILIZE
    run_to(sim, 41.7)
    assert sim.ap.armed
    assert sim.ap.set_mode(AP.GUIDED, sim.plant.t_us) == AP.FAILED
    assert sim.ap.set_mode(AP.GUIDED_NOGPS, sim.plant.t_us) == AP.ACCEPTED
    run_to(sim, 41.8)
    assert sim.ap.set_mode(AP.GUIDED, sim.plant.t_us) == AP.ACCEPTED


def test_forced_arm_in_guided_runs_the_mandatory_checks_only():
    sim = make_sim()
    sim.ap.set_mode(AP.GUIDED, 0)
    run_to(sim, 3.0)
    assert arm_texts(sim, force=True) == (AP.FAILED, ["Arm: Need Alt Estimate", "Arm: AHRS: waiting for home"])
    run_to(sim, 10.0)
    assert arm_texts(sim, force=True) == (AP.FAILED, ["Arm: AHRS: waiting for home"])
    run_to(sim, 25.0)
    assert arm_texts(sim, force=True) == (AP.FAILED, ["Arm: Need Position Estimate"])
    sim.ap.set_mode(AP.GUIDED_NOGPS, sim.plant.t_us)          # no position needed: goes
    assert arm_texts(sim) == (AP.ACCEPTED, [])


@pytest.mark.parametrize("warmup, align", [(21.0, None), (42.0, 2.0), (84.0, 30.0)])
def test_the_timeline_scales_with_the_warm_up_and_the_alignment(warmup, align):
    e = E.Estimator(warmup, align)
    a = warmup * 5.6 / 42 if align is None else align
    us = e.stage_us
    assert us["tilt aligned"] == round(a * 1e6)
    assert us["initialised"] == round(4.0 / 5.6 * a * 1e6)
    post = (warmup - a) / (42 - 5.6)
    assert us["origin"] == round((a + (19.6 - 5.6) * post) * 1e6)
    assert us["position"] == round((a + (41.8 - 5.6) * post) * 1e6)
    assert list(us.values()) == sorted(us.values())           # the stages keep their order
    assert e.flags(us["position"] - 1) == 0xa7 and e.flags(us["position"]) == 0x33f
    if align is None:                                          # pure scaling by S / 42
        k = warmup / 42
        assert all(abs(us[name] - t * k * 1e6) <= 1 for t, name, _ in E.TIMELINE)


def test_the_alignment_must_be_within_the_warm_up():
    with pytest.raises(ValueError):
        E.Estimator(10.0, 11.0)
    with pytest.raises(ValueError):
        E.Estimator(-1.0)


def test_prearm_fail_never_clears_is_shown_every_30_s_and_a_forced_arm_skips_it():
    sim = make_sim(prearm_fail=["Hardware safety switch"])
    texts = run_to(sim, 65.0, [])
    assert not prearm_bit(sim)
    # AP_Arming::update at x.1 s: the first display past 30 s of boot, then more than 30 s later
    assert [t for t, s in texts if s == "PreArm: Hardware safety switch"] == [30.1, 61.1]
    assert sim.ap.arm(True, False, sim.plant.t_us) == AP.FAILED
    assert sim.ap.status_texts[-1] == "Arm: Hardware safety switch"
    assert sim.ap.arm(True, True, sim.plant.t_us) == AP.ACCEPTED
    run_to(sim, 66.0)
    assert prearm_bit(sim)                           # healthy while armed (GCS.cpp)


def test_checks_that_start_failing_are_shown_within_4_s():
    sim = make_sim()
    run_to(sim, 40.0)
    assert prearm_bit(sim)                           # STABILIZE: passing since 23 s
    sim.ap.failsafe = True                           # a pre-arm check that passed now fails
    texts = run_to(sim, 46.0, [])
    assert [(t, s) for t, s in texts if s.startswith("PreArm:")] == [(40.1, "PreArm: GCS failsafe on")]
