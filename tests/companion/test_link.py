"""Links by URL over real loopback sockets, and the in-memory link."""

import socket
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.mavlink.link import LinkError, LinkURLError, memory_link, normalize_url, open_link


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("url, words", [
    ("", "empty connection URL"),
    ("/dev/does-not-exist-42", "no such serial device"),
    ("flight.tlog", "log file"),
    ("tcp:127.0.0.1:1", "cannot open tcp:127.0.0.1:1"),
    ("serial:///dev/does-not-exist-42:57600", "/dev/does-not-exist-42: no such serial device"),
    ("/dev/does-not-exist-42,57600", "/dev/does-not-exist-42: no such serial device"),
    ("quic://127.0.0.1:14540", "unknown connection string 'quic://127.0.0.1:14540'"),
    ("udp://14540", "expected udp://HOST:PORT"),
])
def test_bad_urls_are_one_clear_line(url, words):
    with pytest.raises(LinkError) as ei:
        open_link(url)
    msg = str(ei.value)
    assert words in msg and "\n" not in msg


@pytest.mark.parametrize("url, ours, baud", [
    ("udp://:14540", "udpin:0.0.0.0:14540", None),                 # MAVSDK v1: listen
    ("udp://127.0.0.1:14540", "udpin:127.0.0.1:14540", None),
    ("udpin://0.0.0.0:14540", "udpin:0.0.0.0:14540", None),        # MAVSDK v2
    ("udpout://10.0.0.2:14550", "udpout:10.0.0.2:14550", None),
    ("tcp://127.0.0.1:5760", "tcp:127.0.0.1:5760", None),
    ("tcpout://127.0.0.1:5760", "tcp:127.0.0.1:5760", None),
    ("tcpin://:5760", "tcpin:0.0.0.0:5760", None),
    ("serial:///dev/ttyUSB0:57600", "/dev/ttyUSB0", 57600),
    ("serial:///dev/ttyACM0", "/dev/ttyACM0", None),
    ("/dev/ttyUSB0,921600", "/dev/ttyUSB0", 921600),               # MAVProxy --master
    (" udpin:0.0.0.0:14550 ", "udpin:0.0.0.0:14550", None),        # ours, as given
])
def test_mavsdk_and_mavproxy_urls_in_pymavlinks_form(url, ours, baud):
    assert normalize_url(url) == (ours, baud)


def test_a_mavsdk_udp_url_listens():
    port = free_udp_port()
    link = open_link(f"udp://:{port}", heartbeat_hz=0)
    try:
        assert link.url == f"udpin:0.0.0.0:{port}"
        with pytest.raises(LinkURLError, match=f"UDP port {port} is already in use"):
            open_link(f"udpin://127.0.0.1:{port}")
    finally:
        link.close()


def test_no_heartbeat_names_the_url():
    url = f"udpin:127.0.0.1:{free_udp_port()}"
    link = open_link(url)
    try:
        t0 = time.monotonic()
        with pytest.raises(LinkError) as ei:
            link.wait_heartbeat(timeout_s=0.5)
        assert time.monotonic() - t0 < 3.0
        assert url in str(ei.value) and "HEARTBEAT" in str(ei.value)
    finally:
        link.close()


def test_udp_heartbeat_targets_the_autopilot_and_we_send_ours():
    port = free_udp_port()
    link = open_link(f"udpin:127.0.0.1:{port}")
    ap = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=7, source_component=1)
    stop = threading.Event()
    got = []

    def autopilot():
        while not stop.is_set():
            # a GCS heartbeat first: not the vehicle
            ap.mav.srcSystem = 255
            ap.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            ap.mav.srcSystem = 7
            ap.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 4)
            m = ap.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
            if m is not None:
                got.append(m)
    th = threading.Thread(target=autopilot, daemon=True)
    th.start()
    try:
        hb = link.wait_heartbeat(timeout_s=3.0)
        assert (link.target_system, link.target_component) == (7, 1)
        assert hb.type == mavlink2.MAV_TYPE_QUADROTOR
        t_end = time.monotonic() + 1.3
        while time.monotonic() < t_end:
            link.tick()
            link.recv(0.05)
    finally:
        stop.set()
        th.join(2)
        link.close()
        ap.close()
    ours = [m for m in got if m.type == mavlink2.MAV_TYPE_ONBOARD_CONTROLLER]
    assert 1 <= len(ours) <= 3          # 1 Hz over ~1.5 s
    assert ours[0].get_srcComponent() == mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER


def test_memory_link_tlog_records_both_directions(tmp_path):
    link, ap = memory_link()
    path = tmp_path / "s.tlog"
    link.start_tlog(str(path))
    ap.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
    link.wait_heartbeat(timeout_s=1.0)
    link.mav.command_long_send(1, 1, 511, 0, 30, 10000, 0, 0, 0, 0, 0)
    link.close()
    log = mavutil.mavlink_connection(str(path))
    types = []
    while True:
        m = log.recv_match()
        if m is None:
            break
        types.append(m.get_type())
    assert types.count("HEARTBEAT") >= 2 and "COMMAND_LONG" in types
    assert link.stats.tx_by_type["COMMAND_LONG"] == 1 and link.stats.rx_by_type["HEARTBEAT"] == 1
