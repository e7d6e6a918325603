"""Telemetry that stops while the link lives (the autopilot's HEARTBEATs still arrive), end to
end: sim_vehicle in real time as a child, a second client on its other UDP output turning the
streams off with SET_MESSAGE_INTERVAL -1 (as another ground station can, and as a reboot does,
which forgets every interval), `mavobs run` in monitor mode as a subprocess. The companion
says so, asks again and carries on; when asking never brings it back, a monitor gives up with
one line (exit 3) instead of waiting silently."""

import threading
import time

import numpy as np
import pytest
from pymavlink import mavutil

from mavobs.companion.score import read_csv
from mavobs.companion.simproc import SimProcess, free_udp_port

from .mavobs_proc import finish, read_until, spawn
from .relay import UdpRelay

pytestmark = pytest.mark.e2e

OFF = (30, 32, 33)          # ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT


def _streams_off(m):
    for msg_id in OFF:
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                msg_id, -1, 0, 0, 0, 0, 0)


def _run(tmp_path, duration):
    gport = free_udp_port()
    sim = SimProcess(["--seed", "5", "--stream-rate", "0", "--out", f"udpout:127.0.0.1:{gport}"],
                     log_path=str(tmp_path / "sim.log"))
    with sim:
        other = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gport}", source_system=250,
                                           source_component=190)
        p = spawn(["python", "-m", "mavobs", "run", "--connect", sim.url, "--observer", "hgo",
                   "--duration", str(duration), "--log", str(tmp_path / "m.csv")])
        lines = []
        try:
            assert read_until(p, lines, "monitor mode", 90), "".join(lines)
            # udpin learns where to send from the first packet it receives
            assert other.recv_match(type="HEARTBEAT", blocking=True, timeout=30) is not None
            time.sleep(1.0)
            _streams_off(other)
            out, err = finish(p, 60)
        finally:
            other.close()
    return p.returncode, "".join(lines) + out, err


def test_streams_turned_off_by_another_client_are_asked_for_again(tmp_path):
    code, out, err = _run(tmp_path, duration=12)
    assert "Traceback" not in out + err
    assert "its streams stopped" in out and "asked again" in out, out
    assert "telemetry back after" in out, out
    assert code == 0, out + err


class CutTelemetry(UdpRelay):
    """Passes everything until ``cut`` is set, then only what is not telemetry: HEARTBEATs and
    acks go on, so the link lives while the streams are gone for good."""

    TELEMETRY = {"ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"}

    def __init__(self, companion_port):
        super().__init__(companion_port)
        self.cut = threading.Event()

    def keep_from_sim(self, msgs) -> bool:
        return not (self.cut.is_set() and any(m.get_type() in self.TELEMETRY for m in msgs))


def test_a_monitor_whose_streams_never_come_back_gives_up_with_one_line(tmp_path):
    cport = free_udp_port()
    with CutTelemetry(cport) as relay:
        sim = SimProcess(["--seed", "5", "--stream-rate", "0",
                          "--out", f"udpout:127.0.0.1:{relay.port}"],
                         log_path=str(tmp_path / "sim.log"), udp=False)
        with sim:
            p = spawn(["python", "-m", "mavobs", "run", "--connect", f"udpin:127.0.0.1:{cport}",
                       "--observer", "hgo", "--duration", "60", "--link-timeout", "5"])
            lines = []
            assert read_until(p, lines, "monitor mode", 90), "".join(lines)
            time.sleep(1.0)
            relay.cut.set()
            t0 = time.monotonic()
            out, err = finish(p, 60)
            took = time.monotonic() - t0
    text = "".join(lines) + out
    assert "Traceback" not in text + err
    assert "its streams stopped" in text and "asked again" in text, text
    assert "telemetry lost: no ATTITUDE" in text + err, text + err
    assert p.returncode == 3, text + err
    assert took < 20, took                  # the link timeout (5 s), not the 60 s duration


def test_an_autopilot_reboot_is_seen_and_the_telemetry_asked_for_again(tmp_path):
    """The emulator killed and another started on the same port (a reboot: time_boot_ms starts
    again, the message intervals are forgotten and it streams at its default rate): the monitor
    asks again and counts --duration over both boots."""
    cport = free_udp_port()
    # each boot ready at once (--ekf-warmup 0): 3 s of the first boot are monitored
    a = SimProcess(["--seed", "5", "--stream-rate", "0", "--ekf-warmup", "0"], port=cport,
                   log_path=str(tmp_path / "sim_a.log"))
    b = SimProcess(["--seed", "6", "--ekf-warmup", "0"], port=cport,
                   log_path=str(tmp_path / "sim_b.log"))
    with a:
        p = spawn(["python", "-m", "mavobs", "run", "--connect", f"udpin:127.0.0.1:{cport}",
                   "--observer", "hgo", "--duration", "10", "--log", str(tmp_path / "m.csv"),
                   # the second emulator's start (seconds on a loaded box) is silence
                   "--link-timeout", "60"])
        lines = []
        assert read_until(p, lines, "monitor mode", 90), "".join(lines)
        time.sleep(3.0)
    with b:                                   # a stopped, b up: the "reboot"
        out, err = finish(p, 90)
    text = "".join(lines) + out
    assert "Traceback" not in text + err
    assert "autopilot rebooted (its time_boot_ms went back): telemetry asked for again" in text, text
    assert p.returncode == 0, text + err
    assert "resets 1" in text, text             # the builder saw one time_boot_ms reset
    log = read_csv(str(tmp_path / "m.csv"))
    t, seg = log["t_s"], log["segment"]
    spans = [t[seg == k].max() - t[seg == k].min() for k in np.unique(seg)]
    assert len(spans) == 2 and spans[0] > 1.0, spans
    # 10 s of telemetry over both boots (from the first boot's clock alone the second would
    # have had to run to its t = 13 s)
    assert 9.0 < sum(spans) < 11.0, spans


class Dropout(UdpRelay):
    """After ``start()``: nothing passes for ``dark_s`` (a radio dropout), then for ``tail_s``
    only what is not telemetry (the HEARTBEATs and status a link brings back first), then
    everything again."""

    def __init__(self, companion_port, dark_s=3.0, tail_s=1.0):
        super().__init__(companion_port)
        self.dark_s, self.tail_s = dark_s, tail_s
        self.t0 = None

    def start(self):
        self.t0 = time.monotonic()

    def keep_from_sim(self, msgs) -> bool:
        if self.t0 is None:
            return True
        dt = time.monotonic() - self.t0
        if dt < self.dark_s:
            return False
        if dt < self.dark_s + self.tail_s:
            return not any(m.get_type() in CutTelemetry.TELEMETRY for m in msgs)
        return True


def test_a_link_dropout_is_not_taken_for_stopped_streams(tmp_path):
    """Everything lost for 3 s (a radio at the edge of range), then HEARTBEATs and status
    first, the telemetry 1 s later: no sign the streams stopped (the first check of this said
    "its streams stopped" here, as soon as the HEARTBEAT came)."""
    cport = free_udp_port()
    with Dropout(cport) as relay:
        sim = SimProcess(["--seed", "5", "--out", f"udpout:127.0.0.1:{relay.port}"],
                         log_path=str(tmp_path / "sim.log"), udp=False)
        with sim:
            p = spawn(["python", "-m", "mavobs", "run", "--connect", f"udpin:127.0.0.1:{cport}",
                       "--observer", "hgo", "--telemetry-rate", "4", "--duration", "12",
                       "--log", str(tmp_path / "m.csv")])
            lines = []
            assert read_until(p, lines, "monitor mode", 90), "".join(lines)
            time.sleep(2.0)
            relay.start()
            out, err = finish(p, 120)
    text = "".join(lines) + out
    assert "Traceback" not in text + err
    t = read_csv(str(tmp_path / "m.csv"))["t_s"]
    assert np.max(np.diff(t)) > 3.0, np.max(np.diff(t))      # the dropout was monitored
    assert "streams stopped" not in text, text
    assert p.returncode == 0, text + err
