"""In-process tests of the emulator's compiled kernel and ArduCopter personality (no sockets)."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink import frames
from mavobs.model import mixing
from mavobs.model.disturbances import Gust, Wind, wind_force_n
from mavobs.model.params import load_vehicle
from sim_vehicle import autopilot as AP
from sim_vehicle import kernel as K
from sim_vehicle.simulator import SimConfig, Simulator
from sim_vehicle.telemetry import SERVO_FROM_ROTOR

RATES_IGNORE = AP.RATE_BITS


def make_sim(**kw):
    kw.setdefault("noise", False)
    return Simulator(SimConfig(ekf_warmup_s=0.0, vehicle=load_vehicle(kw.pop("vehicle", "ekbf_smc")), lockstep=True,
                               quiet=True, **kw))


def airborne(sim, alt=5.0, settle_s=8.0):
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.ap.takeoff(alt, 0) == AP.ACCEPTED
    sim.plant.advance_to(int(settle_s * 1e6))
    assert sim.plant.x[2] == pytest.approx(alt, abs=0.05)
    return sim


def att_msg(q=(1.0, 0.0, 0.0, 0.0), thrust=0.5, mask=RATES_IGNORE, rates=(0.0, 0.0, 0.0), tb=0):
    return mavlink.MAVLink_set_attitude_target_message(tb, 1, 1, mask, list(q), *rates, thrust)


def run_for(sim, seconds):
    t = sim.plant.t_us
    end = t + int(seconds * 1e6)
    while sim.plant.t_us < end:
        sim.plant.advance_to(min(end, sim.plant.t_us + 100_000))
        sim.ap.update(sim.plant.t_us)


@pytest.mark.parametrize("seed", range(5))
def test_mixer_realises_the_wrench_of_the_papers_mixing(seed):
    v = load_vehicle("ekbf_smc")
    rng = np.random.default_rng(seed)
    wrench = np.array([v.hover_thrust_n * rng.uniform(0.5, 1.5), *rng.uniform(-0.05, 0.05, 2),
                       rng.uniform(-0.005, 0.005)])
    wc = np.empty(4)
    K.mix(*wrench, v.vector(), v.rotor_speed_min_rad_s, v.rotor_speed_max_rad_s, wc)
    u = mixing.inputs_from_rotor_speeds(wc, v)
    np.testing.assert_allclose(u[:4], wrench, rtol=1e-9, atol=1e-12)


def test_mixer_gives_up_yaw_before_roll_when_saturated():
    v = load_vehicle("ekbf_smc")
    wc = np.empty(4)
    tx = 0.9 * v.hover_thrust_n * v.arm_m / 2
    K.mix(v.hover_thrust_n * 1.8, tx, 0.0, 0.5, v.vector(), 0.0, v.rotor_speed_max_rad_s, wc)
    u = mixing.inputs_from_rotor_speeds(wc, v)
    assert u[1] == pytest.approx(tx, rel=1e-6)            # roll kept
    assert 0 <= u[3] < 0.5                                 # yaw reduced
    assert np.all(wc <= v.rotor_speed_max_rad_s + 1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_kernel_euler_rate_kinematics_equal_the_frames_module(seed):
    rng = np.random.default_rng(seed)
    phi, th = rng.uniform(-1, 1, 2)
    pqr = rng.normal(size=3)
    out = np.empty(3)
    K.euler_rates_from_body_rates(phi, th, *pqr, out)
    np.testing.assert_allclose(out, frames.euler_rates_from_body_rates([phi, th, 0.0], pqr), atol=1e-12)


def test_wind_and_gust_forces_are_the_model_disturbances():
    wind = Wind(speed_m_s=6.0, from_dir_deg=90.0)
    gust = Gust(force_n=(0.0, 0.0, 6.0), start_s=0.0)
    sim = make_sim(wind=wind, gusts=[gust])
    p = sim.plant
    p.x[:] = 0.0
    p.x[2] = 10.0
    p.x[3:6] = (1.0, -2.0, 0.5)
    v0 = p.x[3:6].copy()
    p.advance_to(1000)
    expect = wind_force_n(v0, wind.mean_velocity_nwu(), sim.cfg.vehicle) + np.array(gust.force_n)
    np.testing.assert_allclose(p.disturbance()[:3], expect, rtol=1e-12)


def test_takeoff_climbs_to_5_m_and_holds_position():
    sim = airborne(make_sim())
    np.testing.assert_allclose(sim.plant.x[0:2], 0.0, atol=1e-6)
    assert sim.plant.cst[K.S_LOOPS] == pytest.approx(8.0 * 400, abs=2)   # 400 Hz inner loop


def test_climb_rate_mode_maps_thrust_to_climb_rate_like_arducopter():
    sim = airborne(make_sim())
    sim.ap.set_attitude_target(att_msg(thrust=1.0), sim.plant.t_us)
    run_for(sim, 2.0)
    assert sim.plant.x[5] == pytest.approx(sim.params["WPNAV_SPEED_UP"] / 100, abs=0.05)
    sim.ap.set_attitude_target(att_msg(thrust=0.0), sim.plant.t_us)
    run_for(sim, 3.0)
    assert sim.plant.x[5] == pytest.approx(-sim.params["WPNAV_SPEED_DN"] / 100, abs=0.05)
    sim.ap.set_attitude_target(att_msg(thrust=0.5), sim.plant.t_us)
    run_for(sim, 2.0)
    assert sim.plant.x[5] == pytest.approx(0.0, abs=0.02)


@pytest.mark.parametrize("vehicle", ["ekbf_smc", "smfo2023", "iecon2006", "ireaco2013"])
def test_thrust_as_thrust_hover_throttle_holds_and_maps_to_newtons(vehicle):
    sim = airborne(make_sim(vehicle=vehicle))
    sim.params.set("GUID_OPTIONS", 8)
    hover = sim.params["MOT_THST_HOVER"]
    assert hover == pytest.approx(sim.cfg.vehicle.hover_throttle)
    sim.ap.set_attitude_target(att_msg(thrust=hover), sim.plant.t_us)
    run_for(sim, 0.5)
    # normalised thrust 0..1 is a fraction of the maximum collective thrust 4 b w_max^2
    assert sim.plant.inputs()[0] == pytest.approx(hover * sim.plant.max_thrust_n, rel=1e-3)
    z0, vz0 = sim.plant.x[2], sim.plant.x[5]
    run_for(sim, 1.0)
    assert abs(sim.plant.x[5] - vz0) < 0.05
    sim.ap.set_attitude_target(att_msg(thrust=1.2 * hover), sim.plant.t_us)
    v0 = sim.plant.x[5]
    run_for(sim, 1.0)
    assert sim.plant.x[5] - v0 == pytest.approx(0.2 * 9.81, rel=0.1)


def test_angle_boost_keeps_vertical_thrust_when_tilted_and_can_be_disabled():
    sim = airborne(make_sim())
    sim.params.set("GUID_OPTIONS", 8)
    hover = sim.params["MOT_THST_HOVER"]
    q = frames.quat_from_euler(math.radians(20), 0.0, 0.0)
    sim.ap.set_attitude_target(att_msg(q=q, thrust=hover), sim.plant.t_us)
    run_for(sim, 1.5)
    assert abs(sim.plant.accel_world()[2]) < 0.1
    sim.params.set("ATC_ANGLE_BOOST", 0)
    sim.ap.set_attitude_target(att_msg(q=q, thrust=hover), sim.plant.t_us)
    run_for(sim, 0.5)
    assert sim.plant.accel_world()[2] == pytest.approx(9.81 * (math.cos(math.radians(20)) - 1), abs=0.1)


def test_set_attitude_target_type_mask_rules_are_arducopters():
    sim = airborne(make_sim())
    t = sim.plant.t_us
    with pytest.raises(AP.SetpointRejected, match="THROTTLE_IGNORE"):
        sim.ap.set_attitude_target(att_msg(mask=RATES_IGNORE | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE), t)
    with pytest.raises(AP.SetpointRejected, match="unit"):
        sim.ap.set_attitude_target(att_msg(q=(0.9, 0.0, 0.0, 0.0)), t)
    with pytest.raises(AP.SetpointRejected, match="all set or all clear"):
        sim.ap.set_attitude_target(att_msg(mask=mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE), t)
    with pytest.raises(AP.SetpointRejected, match="NaN"):
        sim.ap.set_attitude_target(att_msg(thrust=float("nan")), t)
    # a rejected setpoint re-initialises GUIDED (position hold), as mode_guided.init(true)
    assert sim.plant.tgt[K.T_MODE] == K.M_POSVEL
    # ATTITUDE_IGNORE: body rates only; a yaw rate of 0.5 rad/s (FRD, clockwise from above)
    sim.ap.set_attitude_target(att_msg(mask=mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE,
                                       rates=(0.0, 0.0, 0.5)), t)
    psi0 = sim.plant.x[8]
    run_for(sim, 1.0)
    yaw_ned = frames.euler_model_to_ned(*sim.plant.x[6:9])[2]
    assert frames.wrap_pi(yaw_ned - (-psi0)) == pytest.approx(0.5, abs=0.06)


def test_set_attitude_target_ignored_outside_guided():
    sim = airborne(make_sim())
    sim.ap.set_mode(AP.LOITER, sim.plant.t_us)
    with pytest.raises(AP.SetpointRejected, match="LOITER"):
        sim.ap.set_attitude_target(att_msg(), sim.plant.t_us)


def test_guid_timeout_levels_and_holds_climb_rate_zero():
    sim = airborne(make_sim())
    sim.params.set("GUID_TIMEOUT", 2.0)
    q = frames.quat_from_euler(0.0, math.radians(-10), 0.0)
    t0 = sim.plant.t_us
    sim.ap.set_attitude_target(att_msg(q=q, thrust=0.7), t0)
    run_for(sim, 1.9)
    assert sim.plant.tgt[K.T_ATT + 1] == pytest.approx(math.radians(10))     # model pitch = -NED
    assert sim.plant.tgt[K.T_CLIMB] > 0
    run_for(sim, 0.2)
    assert sim.ap.angle_timed_out
    assert sim.plant.tgt[K.T_ATT] == 0.0 and sim.plant.tgt[K.T_ATT + 1] == 0.0
    assert sim.plant.tgt[K.T_CLIMB] == 0.0
    run_for(sim, 2.0)
    assert abs(sim.plant.x[7]) < 0.01 and abs(sim.plant.x[5]) < 0.05


def test_servo_outputs_follow_arducopter_plus_order():
    sim = make_sim()
    sim.params.set("MOT_THST_EXPO", 1.0)   # PWM linear in rotor speed: the order is plain to read
    sim.plant.cst[K.S_WCMD:K.S_WCMD + 4] = np.array([0.1, 0.2, 0.3, 0.4]) * sim.plant.lim[1]
    pwm = sim.telem.servo_pwm()
    # motor1 right = papers' rotor 2, motor2 left = rotor 4, motor3 front = rotor 1, motor4 back = rotor 3
    assert pwm == [1200, 1400, 1100, 1300]
    assert SERVO_FROM_ROTOR == (1, 3, 0, 2)


def test_arming_rules_and_force_code():
    sim = make_sim()
    sim.ap.set_mode(AP.LAND, 0)
    assert sim.ap.arm(True, False, 0) == AP.FAILED
    assert sim.ap.arm(True, True, 0) == AP.ACCEPTED
    sim = airborne(make_sim())
    assert sim.ap.arm(False, False, sim.plant.t_us) == AP.FAILED      # flying: needs force
    assert sim.ap.arm(False, True, sim.plant.t_us) == AP.ACCEPTED
    assert not sim.ap.armed


def test_land_descends_and_disarms():
    sim = airborne(make_sim(), alt=3.0, settle_s=6.0)
    sim.ap.set_mode(AP.LAND, sim.plant.t_us)
    run_for(sim, 12.0)
    assert sim.plant.on_ground and not sim.ap.armed


def test_live_vehicle_parameter_change_reaches_the_plant():
    sim = airborne(make_sim())
    m0 = sim.plant.pv[0]
    sim.params.set("SIM_MASS", m0 * 1.2)
    assert sim.plant.pv[0] == pytest.approx(m0 * 1.2)
    run_for(sim, 6.0)            # the climb-rate integrator absorbs the heavier vehicle
    assert sim.plant.x[2] == pytest.approx(5.0, abs=0.1)
    with pytest.raises(ValueError):
        sim.params.set("SIM_WMAX", 10.0)    # cannot hover: refused, old value kept
    assert sim.plant.lim[1] == pytest.approx(sim.cfg.vehicle.rotor_speed_max_rad_s)


def test_live_gust_parameter_pushes_the_vehicle_up():
    sim = airborne(make_sim())
    sim.params.set("SIM_GUST_FD", -6.0)        # paper 1's gust: 6 N along z (up) = -6 N down
    sim.plant.advance_to(sim.plant.t_us + 1000)
    np.testing.assert_allclose(sim.plant.disturbance()[:3], [0.0, 0.0, 6.0], atol=1e-9)
    sim.params.set("SIM_GUST_FD", 0.0)
    sim.params.set("SIM_GUST_FE", 2.0)         # east = -y in NWU
    sim.plant.advance_to(sim.plant.t_us + 1000)
    np.testing.assert_allclose(sim.plant.disturbance()[:3], [0.0, -2.0, 0.0], atol=1e-9)


def test_arming_keeps_an_attitude_target_streamed_before():
    sim = make_sim()
    sim.ap.set_mode(AP.GUIDED_NOGPS, 0)
    sim.ap.set_attitude_target(att_msg(thrust=1.0), 0)       # climb at WPNAV_SPEED_UP once armed
    assert sim.plant.tgt[K.T_MODE] == K.M_OFF
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.plant.tgt[K.T_MODE] == K.M_ANGLE and sim.plant.tgt[K.T_CLIMB] > 0
    run_for(sim, 1.0)
    assert sim.plant.x[2] > 0.5


def test_a_held_setpoint_keeps_turning_by_its_body_rate_until_guid_timeout():
    # AC_AttitudeControl::input_quaternion advances the stored setpoint quaternion by its body
    # rate every loop: a companion that falls silent leaves the vehicle rotating until the
    # autopilot's GUID_TIMEOUT (mavobs bounds the rate it sends for that reason)
    sim = airborne(make_sim())
    sim.params.set("GUID_TIMEOUT", 3.0)
    rate_frd = (0.0, 0.05, 0.0)                   # 0.05 rad/s pitch up (FRD), level target
    t0 = sim.plant.t_us
    sim.ap.set_attitude_target(att_msg(mask=0, rates=rate_frd, thrust=0.5), t0)
    run_for(sim, 2.0)
    # model pitch is -NED pitch: after 2 s the target has turned by -0.1 rad, the vehicle with it
    assert sim.plant.tgt[K.T_ATT + 1] == pytest.approx(-0.1, abs=0.005)
    assert sim.plant.x[7] == pytest.approx(-0.1, abs=0.02)
    run_for(sim, 1.2)                             # past GUID_TIMEOUT: levelled, rate zero
    assert sim.ap.angle_timed_out and sim.plant.tgt[K.T_ATT + 1] == 0.0
    assert sim.plant.tgt[K.T_RATE + 1] == 0.0


def test_home_is_where_the_vehicle_armed():
    sim = make_sim()
    hp = sim.telem.build("HOME_POSITION", 0)
    lat0, lon0, alt0 = sim.home
    assert (hp.latitude, hp.longitude) == (round(lat0 * 1e7), round(lon0 * 1e7))
    assert (hp.x, hp.y, hp.z) == (0.0, 0.0, 0.0)
    sim.plant.x[0:3] = (3.0, 4.0, 0.0)           # model NWU: 3 m north, 4 m west
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    hp = sim.telem.build("HOME_POSITION", 0)
    assert (hp.x, hp.y, hp.z) == pytest.approx((3.0, -4.0, 0.0))
    assert hp.latitude > round(lat0 * 1e7) and hp.longitude < round(lon0 * 1e7)
    assert sim.telem.build("GPS_GLOBAL_ORIGIN", 0).latitude == round(lat0 * 1e7)   # origin stays


def test_land_complete_needs_a_second_on_the_ground():
    sim = airborne(make_sim(), alt=2.0, settle_s=5.0)
    sim.ap.update(sim.plant.t_us)
    assert not sim.ap.land_complete
    assert sim.ap.arm(False, False, sim.plant.t_us) == AP.FAILED
    sim.ap.set_mode(AP.LAND, sim.plant.t_us)
    t = sim.plant.t_us
    while not sim.plant.on_ground:
        t += 10_000
        sim.plant.advance_to(t)
        sim.ap.update(t)
        assert not sim.ap.land_complete and sim.ap.armed
    touch = t
    while sim.ap.armed:
        t += 10_000
        sim.plant.advance_to(t)
        sim.ap.update(t)
    assert t - touch >= AP.LAND_DETECT_US                    # LAND disarmed at land_complete
    assert sim.ap.land_complete


def _fly(sim, seconds, every_s=0.5, setpoint=None, log=None):
    """Run ``seconds`` of simulated time in 10 ms steps (the autopilot updated at each), calling
    ``setpoint(sim, t_us)`` every ``every_s`` s and ``log(sim, t_us)`` every step."""
    t = sim.plant.t_us
    end = t + int(seconds * 1e6)
    next_sp = t
    while t < end:
        if setpoint is not None and t >= next_sp:
            setpoint(sim, t)
            next_sp = t + int(every_s * 1e6)
        t += 10_000
        sim.plant.advance_to(t)
        sim.ap.update(t)
        if log is not None:
            log(sim, t)


def _thrust_setpoint(thrust):
    def sp(sim, t):
        sim.ap.set_attitude_target(att_msg(thrust=thrust), t)
    return sp


def test_guided_thrust_above_the_lower_limit_on_the_ground_is_never_land_complete():
    """land_detector.cpp: the landed criteria need the motors at their lower limit; touching
    the ground at any thrust tripped ours after 1 s (and made an unforced disarm legal)."""
    sim = airborne(make_sim(), alt=2.0, settle_s=5.0)
    sim.params.set("GUID_OPTIONS", 8)
    hover = sim.params["MOT_THST_HOVER"]
    seen = {"touch": None, "lc": False}

    def log(s, t):
        if s.plant.on_ground and seen["touch"] is None:
            seen["touch"] = t
        seen["lc"] |= s.ap.land_complete

    # below hover: it comes down and sits on the ground with the motors at 0.8 hover
    _fly(sim, 6.0 + sim.params["DISARM_DELAY"], setpoint=_thrust_setpoint(0.8 * hover), log=log)
    assert seen["touch"] is not None
    assert sim.plant.t_us - seen["touch"] > 2e6 + sim.params["DISARM_DELAY"] * 1e6
    assert sim.plant.on_ground and sim.ap.armed                   # no auto-disarm either
    assert sim.plant.cst[K.S_OUT_THR] == pytest.approx(0.8 * hover)
    assert not seen["lc"]
    assert sim.ap.arm(False, False, sim.plant.t_us) == AP.FAILED  # flying, as far as it knows
    # LAND brings the throttle to its lower limit on the ground: land_complete, then disarmed
    sim.ap.set_mode(AP.LAND, sim.plant.t_us)
    _fly(sim, 3.0)
    assert not sim.ap.armed and "Disarming motors (landed)" in sim.ap.status_texts
    assert sim.ap.land_complete


def _armed_on_the_ground_in_guided(disarm_delay_s):
    """A fresh sim armed in GUIDED on the ground, thrust meaning thrust (GUID_OPTIONS bit 3);
    returns (sim, MOT_THST_HOVER)."""
    sim = make_sim()
    sim.params.set("GUID_OPTIONS", 8)
    sim.params.set("DISARM_DELAY", disarm_delay_s)
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    return sim, sim.params["MOT_THST_HOVER"]


def test_land_complete_is_cleared_by_throttle_above_half_hover_on_the_ground():
    """land_detector.cpp: once land_complete, only a throttle output above
    get_non_takeoff_throttle() (MOT_THST_HOVER / 2) clears it."""
    for frac, want in ((0.4, True), (0.6, False)):
        sim, hover = _armed_on_the_ground_in_guided(disarm_delay_s=0)
        _fly(sim, 3.0, setpoint=_thrust_setpoint(frac * hover))
        assert sim.plant.on_ground and sim.ap.armed
        assert sim.ap.land_complete is want, frac


def test_disarm_delay_counts_from_land_complete_not_touch_down():
    """motors.cpp auto_disarm_check: the DISARM_DELAY timer runs while ap.land_complete (and
    the pilot's throttle is zero); the land detector trips 1 s after the touch-down."""
    sim = airborne(make_sim(), alt=2.0, settle_s=5.0)
    sim.params.set("DISARM_DELAY", 3)
    seen = {"touch": None, "lc": None, "off": None}

    def log(s, t):
        if s.plant.on_ground and seen["touch"] is None:
            seen["touch"] = t
        if s.ap.land_complete and seen["lc"] is None:
            seen["lc"] = t
        if not s.ap.armed and seen["off"] is None:
            seen["off"] = t

    # GUIDED: a position target 0.5 m below the ground puts it down; motors idle there
    below = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000, 0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0, 0)
    sim.ap.set_position_target_local_ned(below, sim.plant.t_us)
    _fly(sim, 12.0, log=log)
    assert None not in seen.values(), seen
    assert seen["lc"] - seen["touch"] >= AP.LAND_DETECT_US
    assert seen["off"] - seen["lc"] == pytest.approx(3e6, abs=20_000)
    assert "Disarming motors (auto-disarm)" in sim.ap.status_texts


def test_auto_disarm_with_land_complete_even_with_the_motors_turning():
    """motors.cpp auto_disarm_check asks land_complete and a zero pilot throttle, not idle
    motors: GUIDED thrust below MOT_THST_HOVER / 2 on the ground keeps land_complete (it never
    lifts off) and disarms after DISARM_DELAY; above it, land_complete clears and it stays armed."""
    for frac, disarms in ((0.4, True), (0.8, False)):
        sim, hover = _armed_on_the_ground_in_guided(disarm_delay_s=2)
        off = []
        _fly(sim, 4.0, setpoint=_thrust_setpoint(frac * hover),
             log=lambda s, t: off.append(t) if not s.ap.armed and not off else None)
        assert sim.plant.on_ground
        if disarms:
            assert off and off[0] == pytest.approx(2e6, abs=20_000), off
        else:
            assert not off and sim.ap.armed


def test_pilot_throttle_above_zero_holds_off_auto_disarm():
    """ap.throttle_zero false (ALT_HOLD, stick centred) -> the DISARM_DELAY timer restarts."""
    for ch3, disarms in ((1000, True), (1500, False)):
        sim = make_sim()
        sim.params.set("DISARM_DELAY", 2)
        sim.ap.set_mode(AP.ALT_HOLD, 0)
        sim.ap.set_rc_override({3: 1000}, 0)
        _fly(sim, 0.5)
        assert sim.ap.arm(True, False, sim.plant.t_us) == AP.ACCEPTED
        sim.ap.set_rc_override({3: ch3}, sim.plant.t_us)
        _fly(sim, 3.0)
        assert sim.plant.on_ground and sim.ap.land_complete
        assert sim.ap.armed is not disarms, ch3


# --- NAV_TAKEOFF, arming checks, system_status / landed_state (ArduCopter's conditions) ------

def test_takeoff_needs_land_complete_not_ground_contact():
    """takeoff.cpp Mode::do_user_takeoff: armed, ap.land_complete, a mode with a user takeoff,
    an altitude above the current one. GUIDED thrust of 0.6 hover keeps the vehicle on the
    ground but clears land_complete (above MOT_THST_HOVER / 2): ArduCopter refuses the
    takeoff ("can't takeoff again"); ours took off because it was on the ground."""
    sim = make_sim()
    assert sim.ap.takeoff(5.0, 0) == AP.FAILED                    # disarmed
    sim.params.set("GUID_OPTIONS", 8)
    hover = sim.params["MOT_THST_HOVER"]
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.ap.takeoff(0.0, 0) == AP.FAILED                    # not above the current altitude
    assert sim.ap.takeoff(-1.0, 0) == AP.FAILED
    _fly(sim, 2.0, setpoint=_thrust_setpoint(0.6 * hover))
    assert sim.plant.on_ground and sim.ap.armed and not sim.ap.land_complete
    assert sim.ap.takeoff(5.0, sim.plant.t_us) == AP.FAILED
    assert sim.plant.on_ground


def test_takeoff_altitude_is_above_home_and_refused_in_modes_without_user_takeoff():
    sim = make_sim()
    sim.ap.set_mode(AP.STABILIZE, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.ap.takeoff(5.0, 0) == AP.FAILED                    # STABILIZE: no user takeoff
    sim = airborne(make_sim(), alt=5.0)
    assert sim.ap.takeoff(8.0, sim.plant.t_us) == AP.FAILED       # flying: can't take off again
    # home 2 m below where the vehicle stands: the target is 3 m above home, 1 m up
    sim = make_sim()
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    sim.ap.home_nwu[2] = -2.0
    assert sim.ap.takeoff(2.0, 0) == AP.FAILED                    # 2 m above home is downwards
    assert sim.ap.takeoff(3.0, 0) == AP.ACCEPTED
    assert sim.plant.tgt[K.T_POS + 2] == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(3))
def test_a_forced_arm_skips_exactly_the_pre_arm_and_arm_checks(seed):
    """AP_Arming::arm with do_arming_checks false (param2 2989 / 21196) skips pre_arm_checks
    (gcs_failsafe_check) and arm_checks (mode, lean angle, throttle); each of those refuses
    an unforced arm, and a forced one arms past it."""
    rng = np.random.default_rng(seed)
    amax = math.radians(3000 / 100.0)
    lean = amax + rng.uniform(0.02, 0.3)
    phi = lean * rng.uniform(0.1, 0.9)
    theta = math.acos(math.cos(lean) / math.cos(phi))      # tilt acos(cos phi cos theta) = lean
    cases = {
        "Leaning": lambda s: s.plant.x.__setitem__(slice(6, 8), (phi, theta)),
        "Throttle too high": lambda s: (s.ap.set_mode(AP.ALT_HOLD, 0),
                                        s.ap.set_rc_override({3: int(rng.integers(1560, 2001))}, 0)),
        "STABILIZE throttle": lambda s: (s.ap.set_mode(AP.STABILIZE, 0),
                                         s.ap.set_rc_override({3: int(rng.integers(1031, 1550))}, 0)),
        "GCS failsafe on": lambda s: setattr(s.ap, "failsafe", True),
        "LAND mode not armable": lambda s: s.ap.set_mode(AP.LAND, 0),
    }
    for name, setup in cases.items():
        sim = make_sim()
        sim.ap.set_mode(AP.LOITER, 0)
        setup(sim)
        assert sim.ap.arm(True, False, 0) == AP.FAILED, name
        assert not sim.ap.armed
        assert sim.ap.status_texts[-1].startswith("Arm: "), name
        assert sim.ap.arm(True, True, 0) == AP.ACCEPTED, name
        assert sim.ap.armed
    # a lean within ANGLE_MAX, the throttle in the dead band / at its floor arm unforced
    for mode, ch3 in ((AP.ALT_HOLD, int(rng.integers(1450, 1551))), (AP.STABILIZE, 1000 + AP.THR_DZ_US)):
        sim = make_sim()
        sim.plant.x[6] = amax * rng.uniform(0.1, 0.9)
        sim.ap.set_mode(mode, 0)
        sim.ap.set_rc_override({3: ch3}, 0)
        assert sim.ap.arm(True, False, 0) == AP.ACCEPTED, (mode, ch3)
    # GUIDED from a GCS: the throttle check is skipped (allows_GCS_or_SCR_arming_with_throttle_high)
    sim = make_sim()
    sim.ap.set_mode(AP.GUIDED, 0)
    sim.ap.set_rc_override({3: 2000}, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED


def test_system_status_and_landed_state_follow_land_complete_and_the_mode():
    """GCS_MAVLINK_Copter::vehicle_system_status (failsafe CRITICAL, land_complete STANDBY, else
    ACTIVE) and ::landed_state (land_complete ON_GROUND, is_landing LANDING, is_taking_off
    TAKEOFF, else IN_AIR) through a flight; ours said ACTIVE whenever armed and took
    landed_state from ground contact (IN_AIR for the whole take-off and landing)."""
    M = mavlink
    sim = make_sim()
    ap = sim.ap
    states = lambda: (ap.system_status(), ap.landed_state())   # noqa: E731
    assert states() == (M.MAV_STATE_STANDBY, M.MAV_LANDED_STATE_ON_GROUND)
    ap.set_mode(AP.GUIDED, 0)
    assert ap.arm(True, False, 0) == AP.ACCEPTED
    _fly(sim, 0.5)
    assert states() == (M.MAV_STATE_STANDBY, M.MAV_LANDED_STATE_ON_GROUND)   # armed, landed
    assert ap.takeoff(5.0, sim.plant.t_us) == AP.ACCEPTED
    seen = []
    _fly(sim, 10.0, log=lambda s, t: seen.append((states(), s.plant.x[2])))
    assert seen[0][0] == (M.MAV_STATE_ACTIVE, M.MAV_LANDED_STATE_TAKEOFF)
    to = [z for st, z in seen if st[1] == M.MAV_LANDED_STATE_TAKEOFF]
    assert max(to) > 4.0 and seen[-1][0] == (M.MAV_STATE_ACTIVE, M.MAV_LANDED_STATE_IN_AIR)
    ap.set_mode(AP.LAND, sim.plant.t_us)
    seen = []
    _fly(sim, 15.0, log=lambda s, t: seen.append((states(), s.ap.armed, s.plant.on_ground)))
    landing = [g for st, a, g in seen if st == (M.MAV_STATE_ACTIVE, M.MAV_LANDED_STATE_LANDING)]
    assert landing and not landing[0] and landing[-1]   # descending, then on the ground (1 s)
    assert not ap.armed and states() == (M.MAV_STATE_STANDBY, M.MAV_LANDED_STATE_ON_GROUND)
    ap.failsafe = True
    assert ap.system_status() == M.MAV_STATE_CRITICAL


def test_request_autopilot_capabilities_needs_param1_1():
    """GCS_Common.cpp handle_command_request_autopilot_capabilities: param1 != 1 -> FAILED and
    no AUTOPILOT_VERSION; ours answered any param1."""
    sim = make_sim()
    C = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
    for p1, want in ((0.0, AP.FAILED), (2.0, AP.FAILED), (0.999, AP.FAILED), (1.0, AP.ACCEPTED)):
        sim._after_ack = []
        assert sim.command(C, [p1, 0, 0, 0, 0, 0, 0], None, 0) == want, p1
        assert [m.get_type() for m in sim._after_ack] == (["AUTOPILOT_VERSION"] if want == AP.ACCEPTED else [])
