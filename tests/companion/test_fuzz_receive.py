"""The companion's byte-level receive path, fuzzed: random bytes, and valid-CRC telemetry with
hostile fields (NaN/inf angles, huge rates and positions, other systems, stamps that jump back
and forth), interleaved with genuine frames, go through the in-memory link (pymavlink parsing)
into a controlling CompanionLoop. Nothing raises, the bad data is counted, and every setpoint
the loop makes is finite and inside its bounds on the wire."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.loop import CompanionLoop, LoopConfig
from mavobs.companion.mission import MissionRunner, parse_mission
from mavobs.controllers import make_controller
from mavobs.mavlink.link import memory_link
from mavobs.mavlink.measurement import MeasurementBuilder
from mavobs.mavlink.setpoint import ThrustModel, send_setpoint
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer

from .test_hostile_setpoints import assert_on_wire_in_bounds

VEH = load_vehicle("ekbf_smc")
wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                 st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 7.0, 1e6]))
stamp = st.integers(0, 2 ** 32 - 1)
hostile_msg = st.one_of(
    st.builds(lambda t, a, b, c, p: mavlink2.MAVLink_attitude_message(t, a, b, c, p, p, p),
              stamp, wild, wild, wild, wild),
    st.builds(lambda t, x, v: mavlink2.MAVLink_local_position_ned_message(t, x, x, x, v, v, v),
              stamp, wild, wild),
    st.builds(lambda t, s: mavlink2.MAVLink_servo_output_raw_message(t, 0, *([s] * 8)),
              stamp, st.integers(0, 65535)),
)
event = st.one_of(
    st.tuples(st.just("bytes"), st.binary(min_size=1, max_size=300)),
    st.tuples(st.just("msg"), hostile_msg, st.sampled_from([1, 1, 1, 7])),   # 7: another system
    st.tuples(st.just("good"), st.integers(1, 5)),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(events=st.lists(event, min_size=1, max_size=30))
def test_fuzzed_receive_path_never_raises_nor_sends_a_wild_setpoint(events):
    link, ap = memory_link(heartbeat_hz=0)
    link.target_system, link.target_component = 1, 1
    obs = make_observer("hgo", VEH)
    loop = CompanionLoop(obs, VEH, controller=make_controller("backstepping", VEH),
                         mission=MissionRunner(parse_mission("helix@5")),
                         thrust=ThrustModel(VEH.hover_throttle, VEH.hover_thrust_n, True),
                         config=LoopConfig(rate_hz=50, settle_s=0.05, resume_after_s=0.05,
                                           max_faults=10 ** 6, thrust_expo=1.0),
                         builder=MeasurementBuilder(sysid=1, compid=1))
    others = {1: ap.mav, 7: mavlink2.MAVLink(ap, srcSystem=7, srcComponent=1)}
    t = [1000]

    def good(n):
        for _ in range(n):
            t[0] += 10
            ap.mav.local_position_ned_send(t[0], 0.0, 0.0, -2.0, 0, 0, 0)
            ap.mav.attitude_send(t[0], 0.01, -0.01, 0.3, 0, 0, 0)

    def pump():
        while True:
            m = link.recv(0.0)
            if m is None:
                return
            sp = loop.feed(m)
            if sp is not None:
                send_setpoint(link, sp)

    good(3)
    pump()
    loop.start_control()
    for ev in events:
        if ev[0] == "bytes":
            ap.write(ev[1])
        elif ev[0] == "msg":
            others[ev[2]].send(ev[1])
        else:
            good(ev[1])
        pump()
    good(10)
    pump()
    sent = []
    while True:
        m = ap.recv_msg()
        if m is None:
            break
        if m.get_type() != "BAD_DATA":
            sent.append(m)
    assert_on_wire_in_bounds(sent, VEH.hover_throttle)
    assert len(sent) == loop.stats.setpoints
    assert np.all(np.isfinite(loop.last_meas.values[loop.mask]))
