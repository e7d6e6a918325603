"""Hostile estimates and commands never reach the wire as a wild setpoint: whatever the observer
returns (NaN, inf, 1e308, plausible-but-wrong) and whatever the controller makes of it, every
SET_ATTITUDE_TARGET the companion sends, decoded by pymavlink on the autopilot's side, is finite,
a unit quaternion, within the tilt bound, with thrust and body rates inside their bounds."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.loop import CompanionLoop, LoopConfig
from mavobs.companion.mission import MissionRunner, parse_mission
from mavobs.controllers import make_controller
from mavobs.controllers.base import Command
from mavobs.mavlink.link import memory_link
from mavobs.mavlink.measurement import MeasurementBuilder
from mavobs.mavlink.setpoint import SetpointLimits, ThrustModel, build_setpoint, send_setpoint
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.observers.base import Estimate

VEH = load_vehicle("ekbf_smc")
LIMITS = SetpointLimits()
MAV = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

hostile_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e6, -1e6, 29.9, -29.9, 3.0, -3.0]),
    st.floats(-5.0, 5.0),
)

def _in_gate(lo, hi):
    """Wrong but inside the loop's divergence gate, so it reaches the controller."""
    return st.one_of(st.floats(lo, hi), st.sampled_from([lo, hi, 0.0]))


# the measurement fed below is at (0, 0, 2) m, level, heading 0.3 rad
in_gate_x = st.tuples(
    _in_gate(-2.99, 2.99), _in_gate(-2.99, 2.99), _in_gate(-0.99, 4.99),
    _in_gate(-29.9, 29.9), _in_gate(-29.9, 29.9), _in_gate(-29.9, 29.9),
    _in_gate(-0.79, 0.79), _in_gate(-0.79, 0.79), _in_gate(-0.49, 1.09),
    _in_gate(-29.9, 29.9), _in_gate(-29.9, 29.9), _in_gate(-29.9, 29.9)).map(list)
hostile_x = st.one_of(in_gate_x, in_gate_x,
                      st.lists(hostile_float, min_size=S.N_STATE, max_size=S.N_STATE))


class HostileObserver:
    """Observer contract surface, returning whatever estimate the test hands it."""

    def __init__(self, mask, xs):
        self.mask = mask
        self.xs = list(xs)
        self.k = 0

    def reset(self, x0):
        pass

    def step(self, y, u, dt):
        x = np.array(self.xs[self.k % len(self.xs)], dtype=float)
        self.k += 1
        return Estimate(x=x, P=None, innovation=np.zeros(S.N_STATE))


def wire(msg):
    return mavlink2.MAVLink(None).decode(bytearray(msg.pack(MAV)))


def frame(t_ms):
    return [wire(mavlink2.MAVLink_local_position_ned_message(t_ms, 0.0, 0.0, -2.0, 0, 0, 0)),
            wire(mavlink2.MAVLink_attitude_message(t_ms, 0.0, 0.0, 0.3, 0, 0, 0))]


def assert_on_wire_in_bounds(msgs, hover_norm):
    for m in msgs:
        assert m.get_type() == "SET_ATTITUDE_TARGET"
        q = np.array(m.q, dtype=float)
        vals = [*q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust]
        assert all(math.isfinite(v) for v in vals), vals
        assert abs(np.linalg.norm(q) - 1.0) < 1e-5
        # tilt of the body z axis from the vertical: 1 - 2 (x^2 + y^2) = cos(tilt)
        cos_tilt = 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)
        assert cos_tilt >= math.cos(LIMITS.max_tilt_rad) - 1e-5, math.degrees(math.acos(min(1, cos_tilt)))
        assert LIMITS.thrust_min_norm - 1e-6 <= m.thrust <= LIMITS.thrust_max_norm + 1e-6
        rates = np.array([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate])
        assert np.all(np.abs(rates) <= LIMITS.max_rate_ff_rad_s + 1e-5)


@pytest.mark.parametrize("controller", ["backstepping", "smc"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(xs=st.lists(hostile_x, min_size=1, max_size=6))
def test_hostile_estimates_never_make_a_wild_setpoint_on_the_wire(controller, xs):
    link, ap = memory_link(heartbeat_hz=0)
    link.target_system, link.target_component = 1, 1
    events = []
    obs = HostileObserver(S.MASK_POSE.copy(), xs)
    loop = CompanionLoop(obs, VEH, controller=make_controller(controller, VEH),
                         mission=MissionRunner(parse_mission("helix@5")),
                         thrust=ThrustModel(VEH.hover_throttle, VEH.hover_thrust_n, True),
                         config=LoopConfig(rate_hz=50, settle_s=0.05, resume_after_s=0.05, max_faults=10 ** 6),
                         builder=MeasurementBuilder(sysid=1), on_event=events.append)
    t = 1000
    for m in frame(t):
        loop.feed(m)
    loop.start_control()
    for _ in range(60):
        t += 10
        for m in frame(t):
            sp = loop.feed(m)
            if sp is not None:
                send_setpoint(link, sp)
    got = []
    while True:
        m = ap.recv_msg()
        if m is None:
            break
        got.append(m)
    assert_on_wire_in_bounds(got, VEH.hover_throttle)
    # a non-finite estimate never reaches the controller: it is an observer fault, counted
    n_bad = sum(1 for x in xs if not all(math.isfinite(v) for v in x))
    if n_bad:
        assert loop.stats.observer_faults > 0
    assert len(got) == loop.stats.setpoints     # every setpoint made was checked on the wire


@settings(max_examples=300, deadline=None)
@given(att=st.lists(hostile_float, min_size=3, max_size=3),
       rff=st.lists(hostile_float, min_size=3, max_size=3),
       thrust=hostile_float, hover=st.floats(0.01, 0.99), boost=st.booleans())
def test_hostile_commands_are_refused_or_bounded(att, rff, thrust, hover, boost):
    cmd = Command(np.array([thrust, 0.0, 0.0, 0.0]), np.array(att), np.array(rff), thrust)
    tm = ThrustModel(hover, VEH.hover_thrust_n, boost)
    finite = all(math.isfinite(v) for v in (*att, thrust))
    try:
        sp = build_setpoint(cmd, 1234, tm, LIMITS)
    except ValueError:
        assert not finite
        return
    assert finite
    link, ap = memory_link(heartbeat_hz=0)
    send_setpoint(link, sp)
    assert_on_wire_in_bounds([ap.recv_msg()], hover)
