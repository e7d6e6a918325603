"""Parameter protocol, message intervals, REQUEST_DATA_STREAM, REQUEST_MESSAGE, TIMESYNC and
the tlog, end to end over UDP loopback with sim-vehicle in a subprocess."""

import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_flight import param
from sv_helpers import SimProc, command, connect, free_udp_port, set_interval, wait_msg

pytestmark = pytest.mark.e2e


def test_param_list_and_set_round_trip(udp_sim):
    sim, conn = udp_sim()
    conn.mav.param_request_list_send(1, 1)
    got = {}
    count = None
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and (count is None or len(got) < count):
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None:
            got[m.param_index] = (m.param_id, m.param_value, m.param_type)
            count = m.param_count
    assert count is not None and sorted(got) == list(range(count))
    names = {v[0] for v in got.values()}
    for need in ("MOT_THST_HOVER", "GUID_OPTIONS", "GUID_TIMEOUT", "ATC_ANGLE_BOOST", "SIM_WIND_SPD",
                 "SIM_WIND_DIR", "SIM_MASS", "SIM_IXX", "SIM_THR_COEF", "SIM_ACC1_RND", "SIM_GYR1_RND"):
        assert need in names
    mass = next(v[1] for v in got.values() if v[0] == "SIM_MASS")
    assert mass == pytest.approx(0.723, rel=1e-6)            # ekbf_smc, paper 2 Table 1
    # set -> echoed PARAM_VALUE -> read back by name and by index
    assert param(conn, "GUID_TIMEOUT", 1.5) == pytest.approx(1.5)
    assert param(conn, "GUID_TIMEOUT") == pytest.approx(1.5)
    idx = next(i for i, v in got.items() if v[0] == "GUID_TIMEOUT")
    conn.mav.param_request_read_send(1, 1, b"", idx)
    m = wait_msg(conn, "PARAM_VALUE", 10, cond=lambda m: m.param_index == idx)
    assert m.param_id == "GUID_TIMEOUT" and m.param_value == pytest.approx(1.5)
    # out of range: refused, the old value is echoed
    assert param(conn, "GUID_TIMEOUT", 99.0) == pytest.approx(1.5)


def _rate(conn, mtype, window_ms, timeout=20.0):
    """Messages per simulated second, counted over ``window_ms`` of their time_boot_ms."""
    first = wait_msg(conn, mtype, timeout)
    n = 0
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.5)
        if m is None:
            continue
        if m.time_boot_ms - first.time_boot_ms >= window_ms:
            return n * 1000.0 / window_ms
        n += 1
    raise AssertionError(f"{mtype}: window not completed")


def _drain(conn, seconds=0.3):
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        conn.recv_match(blocking=True, timeout=0.05)


def test_message_interval_and_data_stream_set_the_measured_rate(udp_sim):
    sim, conn = udp_sim("--speedup", "4", lockstep=False)
    assert set_interval(conn, "ATTITUDE", 200) == mavlink.MAV_RESULT_ACCEPTED
    _drain(conn)
    assert _rate(conn, "ATTITUDE", 1000) == pytest.approx(200, abs=3)
    assert set_interval(conn, "ATTITUDE", 10) == mavlink.MAV_RESULT_ACCEPTED
    _drain(conn)
    assert _rate(conn, "ATTITUDE", 2000) == pytest.approx(10, abs=1)
    # GET_MESSAGE_INTERVAL answers MESSAGE_INTERVAL
    command(conn, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE)
    mi = wait_msg(conn, "MESSAGE_INTERVAL", 10, cond=lambda m: m.message_id == mavlink.MAVLINK_MSG_ID_ATTITUDE)
    assert mi.interval_us == 100_000
    # REQUEST_DATA_STREAM overrides the earlier interval of every message in its group
    conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 25, 1)
    _drain(conn)
    assert _rate(conn, "ATTITUDE", 2000) == pytest.approx(25, abs=1)
    assert _rate(conn, "ATTITUDE_QUATERNION", 2000) == pytest.approx(25, abs=1)
    # off
    assert set_interval(conn, "ATTITUDE", 0) == mavlink.MAV_RESULT_ACCEPTED
    _drain(conn)
    assert conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0) is None
    # REQUEST_MESSAGE, TIMESYNC, and an unknown command
    assert command(conn, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    av = wait_msg(conn, "AUTOPILOT_VERSION", 10)
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    conn.mav.timesync_send(0, 123456789)
    ts = wait_msg(conn, "TIMESYNC", 10, cond=lambda m: m.ts1 == 123456789)
    assert ts.tc1 > 0
    assert command(conn, 31337) == mavlink.MAV_RESULT_UNSUPPORTED


def test_default_streams_are_about_4_hz_and_zero_means_heartbeat_only(udp_sim):
    sim, conn = udp_sim("--stream-rate", "4", "--speedup", "5", lockstep=False)
    assert _rate(conn, "ATTITUDE", 5000) == pytest.approx(4, abs=0.3)
    assert _rate(conn, "GLOBAL_POSITION_INT", 5000) == pytest.approx(4, abs=0.3)
    sim2, conn2 = udp_sim("--speedup", "5", lockstep=False)      # --stream-rate 0
    t_end = time.monotonic() + 1.5
    types = []
    while time.monotonic() < t_end:
        m = conn2.recv_match(blocking=True, timeout=0.1)
        if m is not None:
            types.append(m.get_type())
    assert set(types) == {"HEARTBEAT"} and len(types) >= 3


def test_tlog_is_read_back_by_pymavlink_with_the_same_counts(tmp_path):
    port = free_udp_port()
    conn = connect(f"udpin:127.0.0.1:{port}")
    tlog = tmp_path / "sim.tlog"
    # real time, 8 s: the GCS's messages below must reach a running emulator, and one that ran
    # its 6 s at --speedup 5 (1.2 s of wall time) was gone before a loaded GCS had sent them
    sim = SimProc(["--out", f"127.0.0.1:{port}", "--speedup", "1", "--duration", "8", "--stream-rate", "10",
                   "--tlog", str(tlog)])
    seen: dict = {}
    sent: dict = {}
    try:
        # everything counts from the first packet: in ArduCopter 4.x's order the stream
        # messages of an instant come before its HEARTBEAT
        t_hb = time.monotonic() + 60
        while time.monotonic() < t_hb:
            m = conn.recv_match(blocking=True, timeout=0.5)
            if m is not None:
                seen[m.get_type()] = seen.get(m.get_type(), 0) + 1
                if m.get_type() == "HEARTBEAT":
                    break
        assert seen.get("HEARTBEAT") == 1, seen
        for i in range(5):
            conn.mav.param_request_read_send(1, 1, b"MOT_THST_HOVER", -1)
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            sent["PARAM_REQUEST_READ"] = sent.get("PARAM_REQUEST_READ", 0) + 1
            sent["HEARTBEAT"] = sent.get("HEARTBEAT", 0) + 1
        t_end = time.monotonic() + 30
        quiet_since = time.monotonic()
        while time.monotonic() < t_end:
            m = conn.recv_match(blocking=True, timeout=0.1)
            if m is None:
                if sim.proc.poll() is not None and time.monotonic() - quiet_since > 0.5:
                    break
                continue
            quiet_since = time.monotonic()
            seen[m.get_type()] = seen.get(m.get_type(), 0) + 1
        assert sim.wait(20) == 0
    finally:
        sim.stop()
        conn.close()
    log = mavutil.mavlink_connection(str(tlog))
    from_sim: dict = {}
    to_sim: dict = {}
    while True:
        m = log.recv_match()
        if m is None:
            break
        assert m.get_type() != "BAD_DATA"
        d = from_sim if m.get_srcSystem() == 1 else to_sim
        d[m.get_type()] = d.get(m.get_type(), 0) + 1
    assert from_sim == seen
    assert to_sim == sent
    assert from_sim["ATTITUDE"] == pytest.approx(80, abs=2)   # 10 Hz for 8 s
