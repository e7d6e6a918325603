"""The link faults are counter-based: a packet's fate is a function of (seed, message id, send
time, copy index at that time), so set-up traffic, command retries and re-sent frames before a
flight do not shift the loss / jitter pattern its telemetry meets (a sequential stream did)."""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim_vehicle.fault_path import FaultPath
from sim_vehicle.link_faults import FaultInjector, FaultSpec, packet_msgid

SPEC = FaultSpec(loss=0.2, jitter_ms=50, duplicate=0.05, reorder=0.05, corrupt=0.02)
MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def frame(t_ms):
    """One telemetry frame at t_ms: ATTITUDE and LOCAL_POSITION_NED, as packed bytes."""
    return [mavlink.MAVLink_attitude_message(t_ms, 0.01 * t_ms, 0, 0, 0, 0, 0).pack(MAV),
            mavlink.MAVLink_local_position_ned_message(t_ms, 0, 0, -0.001 * t_ms, 0, 0, 0).pack(MAV)]


def fly(inj, setup_packets):
    """Send set-up traffic at t = 0..setup_packets ms, then frames every 20 ms from 1 s; returns
    the delivered (delivery time, packet) of the flight's frames."""
    got = []
    for k in range(setup_packets):
        t = k * 1000
        inj.send(t, mavlink.MAVLink_command_ack_message(511, 0).pack(MAV))
        inj.due(t)
    for t_ms in range(1000, 5000, 20):
        t = t_ms * 1000
        for pkt in frame(t_ms):
            inj.send(t, pkt)
        got += [(t, p) for p in inj.due(t)]
    got += [(None, p) for p in inj.flush(10**12)]
    acks = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
    return [(t, p) for t, p in got if packet_msgid(p) != acks]


def test_flight_pattern_does_not_depend_on_the_setup_traffic_before_it():
    a = fly(FaultInjector(SPEC, seed=[3, 0, 0, 0]), setup_packets=5)
    b = fly(FaultInjector(SPEC, seed=[3, 0, 0, 0]), setup_packets=37)
    assert a == b
    c = fly(FaultInjector(SPEC, seed=[4, 0, 0, 0]), setup_packets=5)
    assert a != c                                  # the seed still decides


def test_copies_at_one_time_draw_apart_and_leave_the_first_alone():
    # the same message offered twice at one time (a command retried inside a hold): the second
    # has its own fate, and the first's does not depend on whether a second came
    spec = FaultSpec(loss=0.5)
    pkt = mavlink.MAVLink_command_ack_message(400, 0).pack(MAV)
    once, twice = FaultInjector(spec, seed=1), FaultInjector(spec, seed=1)
    for t in range(2000):
        once.send(t * 1000, pkt)
        twice.send(t * 1000, pkt)
        twice.send(t * 1000, pkt)
    fates = np.array([[FaultInjector(spec, seed=1).draws(mavlink.MAVLINK_MSG_ID_COMMAND_ACK, t, c)[0]
                       for c in (0, 1)] for t in range(0, 2000 * 1000, 1000)])
    assert once.counters.lost == int((fates[:, 0] < 0.5).sum())
    assert twice.counters.lost == int((fates < 0.5).sum())
    # the two copies are independent draws: both lost about a quarter of the time
    both = ((fates[:, 0] < 0.5) & (fates[:, 1] < 0.5)).mean()
    assert abs(both - 0.25) < 0.04, both


def test_draws_are_uniform_and_distinct_per_message_and_time():
    inj = FaultInjector(SPEC, seed=9)
    u = np.array([inj.draws(30, t, 0) for t in range(5000)])
    assert u.shape == (5000, 8) and (u >= 0).all() and (u < 1).all()
    assert np.abs(u.mean(axis=0) - 0.5).max() < 0.02
    assert abs(np.corrcoef(u[:, 0], u[:, 6])[0, 1]) < 0.05
    assert inj.draws(30, 7, 0) != inj.draws(32, 7, 0) != inj.draws(30, 8, 0)


def test_destinations_and_links_have_their_own_patterns():
    pkts = [(t * 20_000, frame(t * 20)[0]) for t in range(500)]

    def lost(path, dest):
        for t, p in pkts:
            path.send(t, p, dest)
        return path.counters()["lost"], [p for _, p in path.due(10**12)]

    la = lost(FaultPath(FaultSpec(loss=0.3), 3, 0, 0), "x")
    lb = lost(FaultPath(FaultSpec(loss=0.3), 3, 1, 0), "x")
    assert la[1] != lb[1]
    assert la == lost(FaultPath(FaultSpec(loss=0.3), 3, 0, 0), "x")


def test_packet_msgid_reads_v2_and_v1_headers():
    v2 = mavlink.MAVLink_attitude_message(1, 0, 0, 0, 0, 0, 0).pack(MAV)
    v1 = bytes([0xFE, 9, 0, 1, 1, mavlink.MAVLINK_MSG_ID_SYS_STATUS & 0xFF]) + bytes(11)   # a v1 header
    assert v2[0] == 0xFD
    assert packet_msgid(v2) == mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert packet_msgid(v1) == mavlink.MAVLINK_MSG_ID_SYS_STATUS
    assert packet_msgid(b"\x00garbage") == -1
