"""A crash (issue 12, sim-vehicle --crash T): motor 1 fails, the vehicle flips and falls, and
ArduCopter's crash check (crash_check.cpp) disarms it once it lies still with a large attitude
error: "Crash: Disarming: AngErr=..>30, Accel=..<3.0". It then lies tilted or inverted, still
sending telemetry. The check is on by default, as in ArduCopter (FS_CRASH_CHECK 1); --no-crash-check
turns it off."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.model.params import load_vehicle
from sim_vehicle import autopilot as AP
from sim_vehicle import kernel as K
from sim_vehicle.simulator import SimConfig, Simulator
from sv_flight import hover_free_running


def make_sim(**kw):
    return Simulator(SimConfig(ekf_warmup_s=0.0, vehicle=load_vehicle("ekbf_smc"), lockstep=True, quiet=True, noise=False, **kw))


def fly(sim, until_s, alt=10.0):
    sim.ap.set_mode(AP.GUIDED, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    assert sim.ap.takeoff(alt, 0) == AP.ACCEPTED
    run_to(sim, until_s)


def run_to(sim, t_s):
    end = int(t_s * 1e6)
    while sim.plant.t_us < end:
        sim.plant.advance_to(min(end, (sim.plant.t_us // 100_000 + 1) * 100_000))
        sim.events(sim.plant.t_us)


def tilt_deg(sim):
    phi, theta = sim.plant.x[6:8]
    return math.degrees(math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta)))))


def test_motor_failure_falls_crash_check_disarms_and_it_lies_there():
    sim = make_sim(crash_s=10.0)
    fly(sim, 10.0)
    assert sim.plant.x[2] == pytest.approx(10.0, abs=0.1) and sim.ap.armed
    run_to(sim, 11.0)
    assert sim.ap.armed and not sim.plant.on_ground and tilt_deg(sim) > 30     # flipping, falling
    t_hit = None
    while sim.ap.armed and sim.plant.t_us < 30_000_000:
        run_to(sim, sim.plant.t_us / 1e6 + 0.1)
        if t_hit is None and sim.plant.on_ground:
            t_hit = sim.plant.t_us / 1e6
    assert not sim.ap.armed and t_hit is not None
    crash = [s for s in sim.ap.status_texts if s.startswith("Crash: Disarming: ")]
    assert len(crash) == 1 and ">30, Accel=" in crash[0] and crash[0].endswith("<3.0")
    # not while falling: 2 s after it lay still (and its 1 Hz filtered acceleration settled)
    assert 2.0 <= sim.plant.t_us / 1e6 - t_hit <= 4.0
    lying = sim.plant.x[0:9].copy()
    run_to(sim, sim.plant.t_us / 1e6 + 10.0)
    assert sim.plant.on_ground and tilt_deg(sim) > 30 and not sim.ap.armed
    assert sim.plant.x[0:8] == pytest.approx(lying[0:8], abs=1e-3)    # as it fell (rotors spin down)
    hb = sim.telem.build("HEARTBEAT", sim.plant.t_us)
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    att = sim.telem.build("ATTITUDE", sim.plant.t_us)
    assert math.degrees(math.acos(math.cos(att.roll) * math.cos(att.pitch))) > 30


def test_the_crash_check_is_on_by_default_can_be_off_and_is_never_on_a_landed_vehicle():
    sim = make_sim()                                     # ArduCopter's default: FS_CRASH_CHECK 1
    fly(sim, 10.0)
    sim.plant.cfg[K.C_FAIL_ROTOR] = 1
    run_to(sim, 25.0)
    assert sim.plant.on_ground and not sim.ap.armed
    assert any(s.startswith("Crash: Disarming") for s in sim.ap.status_texts)
    sim = make_sim(crash_check=False)
    fly(sim, 10.0)
    sim.plant.cfg[K.C_FAIL_ROTOR] = 1                    # the same failure, no crash check
    run_to(sim, 25.0)
    assert sim.plant.on_ground and tilt_deg(sim) > 30 and sim.ap.armed
    assert not any(s.startswith("Crash") for s in sim.ap.status_texts)
    # landed (land_complete): not a crash, however tilted the target
    sim = make_sim(crash_check=True)
    sim.ap.set_mode(AP.GUIDED_NOGPS, 0)
    assert sim.ap.arm(True, False, 0) == AP.ACCEPTED
    q = [math.cos(0.4), math.sin(0.4), 0.0, 0.0]          # 46 deg of roll, thrust 0: stays down
    sim.ap.set_attitude_target(mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, AP.RATE_BITS, q, 0, 0, 0, 0.0), 0)
    run_to(sim, 5.0)
    assert sim.ap.land_complete and not any(s.startswith("Crash") for s in sim.ap.status_texts)


@pytest.mark.e2e
def test_e2e_crash_disarms_and_telemetry_goes_on(udp_sim):
    # set up at t = 0 (held there until the position target, which goes unanswered: then
    # free-running), so the motor fails in a hover at 10 m whatever the load
    sim, conn = udp_sim("--crash", "8", "--lockstep-start-wait", "20")
    hover_free_running(conn, 10.0)
    texts, att, hbs, t_ms = [], None, [], 0
    while t_ms < 25_000:
        m = conn.recv_match(type=["ATTITUDE", "STATUSTEXT", "HEARTBEAT", "LOCAL_POSITION_NED"],
                            blocking=True, timeout=10)
        assert m is not None
        if m.get_type() == "STATUSTEXT":
            texts.append((t_ms, m))
        elif m.get_type() == "HEARTBEAT":
            hbs.append((t_ms, bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))
        else:
            t_ms = m.time_boot_ms
            if m.get_type() == "ATTITUDE":
                att = m
            elif t_ms < 8000 and t_ms > 7000:
                assert m.z == pytest.approx(-10.0, abs=0.3)           # hovering before the failure
    crash = [(t, m) for t, m in texts if m.text.startswith("Crash: Disarming")]
    assert len(crash) == 1 and crash[0][1].severity == mavlink.MAV_SEVERITY_EMERGENCY
    t_crash = crash[0][0]
    assert 8000 < t_crash < 20_000
    assert any(a for t, a in hbs if t < 8000) and not any(a for t, a in hbs if t > t_crash + 1000)
    assert math.degrees(math.acos(math.cos(att.roll) * math.cos(att.pitch))) > 30
    sim.stop()
