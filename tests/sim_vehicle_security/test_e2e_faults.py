"""Link faults end to end: sim-vehicle as a subprocess with faults on what it sends, a
pymavlink client over UDP loopback that resends unacknowledged commands (as a GCS does)."""

from __future__ import annotations

import csv
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_helpers import GUIDED, LockstepDriver, level_quat, send_att, wait_msg
from sv_security import command_retry, fault_counts, stats_of

pytestmark = pytest.mark.e2e
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
MSG = mavlink


def lossy_takeoff(conn, alt):
    """Streams, GUIDED, arm, take off; each command resent until acknowledged. A resent
    takeoff whose first ACK was lost may be answered 'not landed': the climb decides."""
    for name, hz in (("ATTITUDE", 50), ("LOCAL_POSITION_NED", 50)):
        msgid = getattr(MSG, f"MAVLINK_MSG_ID_{name}")
        assert command_retry(conn, MSG.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz)[0] == ACCEPTED
    assert command_retry(conn, MSG.MAV_CMD_DO_SET_MODE, MSG.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)[0] == ACCEPTED
    assert command_retry(conn, MSG.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ACCEPTED
    res, k = command_retry(conn, MSG.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt)
    assert res == ACCEPTED or k > 1
    return wait_msg(conn, "LOCAL_POSITION_NED", 30, cond=lambda m: m.z < -(alt - 0.1) and abs(m.vz) < 0.05)


def test_takeoff_and_hold_through_20_percent_loss_and_50_ms_jitter(sim_client):
    sim, conn = sim_client("--loss", "0.2", "--jitter", "50", "--seed", "3", lockstep=True)
    top = lossy_takeoff(conn, 5.0)
    rec = {"dev": 0.0, "n": 0}

    def sp(st, tb):
        send_att(conn, tb, level_quat(), 0.5)           # level, climb rate zero

    def until(st):
        lp = st.get("LOCAL_POSITION_NED")
        if lp is not None:
            rec.setdefault("ref", (lp.x, lp.y, lp.z))
            rec["dev"] = max(rec["dev"], math.dist((lp.x, lp.y, lp.z), rec["ref"]))
            rec["n"] += 1
        return False

    drv = LockstepDriver(conn, period_ms=20)
    drv.sync(sp)
    drv.run(sp, until, 10.0)
    out, err = sim.stop()
    assert "Traceback" not in err
    f = fault_counts(out)
    st = stats_of(out)
    assert f["lost"] / f["sent"] == pytest.approx(0.2, abs=0.03), f
    assert f["sent"] - 100 < f["delivered"] + f["lost"] <= f["sent"], f     # the rest in flight at exit
    # the hold: within 0.2 m of where it started, altitude within 0.2 m of the takeoff target
    assert rec["dev"] < 0.2, rec
    assert abs(rec["ref"][2] - top.z) < 0.3 and abs(rec["ref"][2] + 5.0) < 0.3, (rec, top)
    # lock-step kept pace: the client's setpoints paced the simulation (few wait timeouts)
    assert drv.sent >= 0.5 * 10.0 * 50, drv.sent
    assert "dropped, free-running" not in out, out
    print(f"hold deviation {rec['dev']:.3f} m, setpoints {drv.sent}, faults {f}, stats {st}")


def stream_setpoints(conn, seconds, pitch_ned, log):
    """Real time: a setpoint every 50 ms of wall time whatever arrives (the worst client),
    logging (wall, time_boot_ms of the newest ATTITUDE, pitch) of what is received."""
    t_end = time.monotonic() + seconds
    next_sp = 0.0
    while (now := time.monotonic()) < t_end:
        if now >= next_sp:
            send_att(conn, 0, level_quat(pitch_ned=pitch_ned), 0.5)
            next_sp = now + 0.05
        m = conn.recv_match(type="ATTITUDE", blocking=True, timeout=0.01)
        if m is not None:
            log.append((time.monotonic(), m.time_boot_ms, m.pitch))


def test_real_time_loss_and_jitter_both_ways(sim_client):
    """Wall-clock faults on both directions (commands and setpoints lost and delayed too)."""
    sim, conn = sim_client("--speedup", "4", "--loss", "0.2", "--jitter", "50", "--faults", "both", "--seed", "5")
    top = lossy_takeoff(conn, 3.0)
    log: list = []
    stream_setpoints(conn, 2.5, 0.0, log)               # 10 s simulated hold
    out, err = sim.stop()
    assert "Traceback" not in err
    fo, fi = fault_counts(out, "out"), fault_counts(out, "in")
    assert fo["lost"] / fo["sent"] == pytest.approx(0.2, abs=0.04), fo
    assert fi["lost"] > 0 and fi["sent"] >= 40, fi
    gaps = np.diff([tb for _, tb, _ in log])
    assert (gaps < 0).any(), "50 ms of jitter must reorder 50 Hz ATTITUDE frames"
    assert max(abs(p) for _, _, p in log) < math.radians(1.0)
    assert abs(top.z + 3.0) < 0.2
    print(f"real time: {len(log)} ATTITUDE received, {(gaps < 0).sum()} out of order, max |pitch| "
          f"{math.degrees(max(abs(p) for _, _, p in log)):.3f} deg, out {fo}, in {fi}")


def test_blackout_levels_the_vehicle_after_guid_timeout_and_it_recovers(sim_client, tmp_path):
    """A 3 s wall blackout both ways (12 s simulated at speedup 4) while the client streams a
    5 degree pitch: the vehicle levels GUID_TIMEOUT (3 s) after the last setpoint it got, and
    tilts again when the link returns."""
    truth = tmp_path / "truth.csv"
    sim, conn = sim_client("--speedup", "4", "--blackout", "5:3", "--faults", "both", "--truth", str(truth))
    t0 = time.monotonic()
    lossy_takeoff(conn, 3.0)
    log: list = []
    pitch = math.radians(5.0)
    stream_setpoints(conn, max(0.5, 9.5 - (time.monotonic() - t0)), pitch, log)
    out, err = sim.stop()
    assert "Traceback" not in err
    fo, fi = fault_counts(out, "out"), fault_counts(out, "in")
    assert fo["blacked_out"] > 0 and fi["blacked_out"] > 0, (fo, fi)
    walls = np.array([w for w, _, _ in log])
    gap = int(np.argmax(np.diff(walls)))
    # the blackout is 3 s of wall time since the sim's start; the first frame after it can
    # come late when a loaded machine holds the sim back (3.76 s seen at load 10)
    assert 2.5 < walls[gap + 1] - walls[gap] < 5.0, "the client saw a 3 s gap"
    last_tb_ms, first_back_ms = log[gap][1], log[gap + 1][1]
    assert abs(log[gap][2] - pitch) < math.radians(0.5), "tilted before the blackout"
    rows = list(csv.DictReader(truth.open()))
    t = np.array([float(r["t_s"]) for r in rows])
    theta = np.array([float(r["theta"]) for r in rows])     # model frame FLU: pitch down is theta > 0
    guid_timeout = 3.0
    level = (t > last_tb_ms / 1000 + guid_timeout + 1.0) & (t < first_back_ms / 1000 - 0.5)
    assert level.sum() > 100, (last_tb_ms, first_back_ms)
    assert np.abs(theta[level]).max() < math.radians(0.5), np.degrees(np.abs(theta[level]).max())
    tilted = (t > last_tb_ms / 1000 - 2.0) & (t < last_tb_ms / 1000 - 0.2)
    assert np.abs(np.abs(theta[tilted]) - pitch).max() < math.radians(0.5)
    assert abs(log[-1][2] - pitch) < math.radians(0.5), "recovered: tilting again after the blackout"
    print(f"blackout: gap {walls[gap + 1] - walls[gap]:.2f} s wall, last tb {last_tb_ms} ms, back {first_back_ms} ms, "
          f"max |pitch| while levelled {np.degrees(np.abs(theta[level]).max()):.3f} deg, out {fo}, in {fi}")
