"""The PX4 personality against the real thing: the shared fixture px4-1.16-sih-offboard.tlog is a
real PX4 1.16 SITL (SIH) flight recorded on its ground-station link (arm in Hold, takeoff to 5 m,
OFFBOARD, land, disarm by the land detector; MAVSDK flew it over the API link). The same steps
flown against ``sim-vehicle --autopilot px4`` must show, on its ground-station link, the same
HEARTBEAT mode sequence (custom_mode, base_mode, system_status), the same EXTENDED_SYS_STATE
landed_state sequence and the same STATUSTEXTs in the same order."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from px4_helpers import HOLD, LAND, OFFBOARD, TAKEOFF, Px4

FIXTURE = Path(__file__).resolve().parents[1] / "data" / "px4-1.16-sih-offboard.tlog"


def _dedup(seq):
    out = []
    for s in seq:
        if not out or out[-1] != s:
            out.append(s)
    return out


def fixture_sequences():
    log = mavutil.mavlink_connection(str(FIXTURE), dialect="common")
    modes, landed, texts = [], [], []
    while True:
        m = log.recv_match()
        if m is None:
            break
        if m.get_srcSystem() != 1 or m.get_srcComponent() != 1:
            continue
        t = m.get_type()
        if t == "HEARTBEAT":
            modes.append((m.custom_mode, m.base_mode, m.system_status))
        elif t == "EXTENDED_SYS_STATE":
            landed.append(m.landed_state)
        elif t == "STATUSTEXT":
            texts.append(m.text)
    return _dedup(modes), _dedup(landed), texts


@pytest.mark.skipif(not FIXTURE.exists(), reason="tests/data/px4-1.16-sih-offboard.tlog missing")
def test_the_fixtures_flight_looks_the_same_on_the_ground_station_link():
    want_modes, want_landed, want_texts = fixture_sequences()
    v = Px4(gcs=True)
    try:
        gcs = v.gcs
        got_modes, got_landed, got_texts = [], [], []

        last_hb = [0.0]

        def read_gcs():
            # a ground station's HEARTBEAT, as the fixture's recorder sent one (1 Hz there; 0.3 s
            # here): PX4 sends STATUSTEXT only to a link that heard one in the last 2.5 s
            if time.monotonic() - last_hb[0] >= 0.3:
                last_hb[0] = time.monotonic()
                gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            while True:
                m = gcs.recv_match(blocking=False)
                if m is None:
                    return
                t = m.get_type()
                if t == "HEARTBEAT" and m.get_srcComponent() == 1:
                    got_modes.append((m.custom_mode, m.base_mode, m.system_status))
                elif t == "EXTENDED_SYS_STATE":
                    got_landed.append(m.landed_state)
                elif t == "STATUSTEXT":
                    got_texts.append(m.text)

        v.also = read_gcs

        def step(seconds):
            t_end = time.monotonic() + seconds
            while time.monotonic() < t_end:
                v.pump(0.05)
                read_gcs()

        # the fixture's flight: takeoff altitude 5 m (MAVSDK's set_takeoff_altitude), arm in Hold
        raw = struct.unpack("<f", struct.pack("<f", 5.0))[0]
        v.conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", raw, M.MAV_PARAM_TYPE_REAL32)
        v.wait("PARAM_VALUE", cond=lambda m: m.param_id == "MIS_TAKEOFF_ALT")
        step(2.0)
        # arm and take off back to back, as the fixture's (50 ms apart: no HEARTBEAT in between)
        nan = float("nan")
        v.conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        v.conn.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, nan, nan, nan, nan, nan, nan, nan)
        v.until(lambda s: {a.command for a in s.acks if a.result == M.MAV_RESULT_ACCEPTED}
                >= {M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF}, 10, "arm and takeoff accepted")
        v.wait_mode(TAKEOFF, 10)
        v.wait_mode(HOLD, 60)
        step(1.5)
        v.stream(lambda s: s.send_position(0.0, 0.0, -5.0, 0.0), hz=20)
        step(1.0)
        assert v.set_mode(OFFBOARD) == M.MAV_RESULT_ACCEPTED
        v.wait_mode(OFFBOARD, 5)
        step(3.0)
        v.stream(None)
        # MAVSDK's offboard.stop() asks Hold, then action.land(): the fixture's ULog has Hold
        # 12 ms before Land (no HEARTBEAT between), and Hold is what it comes back to disarmed
        v.conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                     4, 3, 0, 0, 0, 0)
        assert v.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
        v.wait_mode(LAND, 5)
        v.until(lambda s: not s.armed, 60, "disarmed")
        v.wait_mode(HOLD, 5)
        step(2.5)
    finally:
        v.close()
    assert _dedup(got_modes) == want_modes
    assert _dedup(got_landed) == want_landed
    assert got_texts == want_texts
