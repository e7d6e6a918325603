"""The companion under link faults injected by sim_vehicle itself (``--loss --jitter
--blackout``, seeded, in simulated time under lock-step): it keeps estimating on time_boot_ms,
recognises reordered packets, bounds its setpoints, stops sending while telemetry is away and
picks the vehicle up again. Scored against the emulator's truth."""

import math
import re

import numpy as np
import pytest
from pymavlink import mavutil

from mavobs.companion.score import read_csv
from mavobs.mavlink.setpoint import SetpointLimits
from mavobs.model import state as S

from .flight import tilt_deg

pytestmark = pytest.mark.e2e

# stated bounds under 20 % loss + 50 ms jitter (hgo + backstepping, hold 3 s then helix 5 s):
# tracking RMS of the true position per phase and axis, estimate RMS, worst true tilt while
# the companion flies (the setpoint tilt limit is 35 degrees; the autopilot's attitude loop
# overshoots it by a few degrees when the jitter-noisy rate estimates keep the controller on its
# bound), worst distance from the reference. The seed is fixed but runs differ: the set-up is
# wall-paced, so the flight starts at a different simulated time and meets other noise and
# faults. Measured 2026-12-18 with tests/companion/measure_lossy.py after sim_vehicle's lossy
# lock-step period estimate and keyed fault draws (34c37a0, dcb84cf), 32 runs at load 0.5-5
# plus 16 by the helper who made the fix (load 5-8): hold RMS <= 0.050, helix <= 0.127 (all
# but one <= 0.104), estimate <= 0.014 m, worst distance <= 0.43 m, tilt <= 31 deg. The bounds
# are about twice the worst. (Before the fix, answers were applied at wall-clock-dependent
# times and load doubled the tail: helix up to 0.158 m at load 4-6, 0.177 in a CI run.)
LOSSY_TRACK_M = {"hold": 0.10, "helix": 0.25}
LOSSY_EST_POS_M = 0.03
LOSSY_MAX_TILT_DEG = 50.0
LOSSY_MAX_DEV_M = 0.9


def test_20_percent_loss_and_50_ms_jitter_vehicle_stays_within_bounds(fly, tmp_path):
    f = fly("hgo", "backstepping", mission="hold@3+helix@5", telemetry_hz=50.0,
            sim_args=("--loss", "0.2", "--jitter", "50"))
    assert f.result.exit_code == 0 and "landed and disarmed" in f.events, f.events
    b = f.session.loop.builder.stats
    st = f.session.loop.stats
    assert b.out_of_order > 20                       # the jitter reordered ATTITUDEs: recognised
    # 8 s of mission at 50 Hz is 400 frames; with 20 % of the telemetry lost, and the rate
    # request itself sometimes lost (then re-asked, flying level meanwhile), at least half of
    # them must still be answered (the count depends on which packets the loss hits, and that
    # on wall-clock timing during set-up: 225 was seen in a full run, 330 alone)
    assert st.setpoints > 0.5 * 50 * 8 and st.control_faults == 0, f.events
    # the mission is flown whole, however late it began (a lost rate request delays its start
    # while the telemetry is too sparse to fly on; that once cut the helix to 1.7 s)
    ev = " | ".join(f.events)
    t_helix = float(re.search(r"mission phase helix \(helix\) at t=([\d.]+) s", ev).group(1))
    t_done = float(re.search(r"mission done at t=([\d.]+) s", ev).group(1))
    # (both times are those of the first sample heard in the new phase: under 20 % loss and
    # 50 ms jitter either can be a few samples late)
    assert 4.8 < t_done - t_helix < 5.3, ev
    tr = f.score.phase_track
    for phase, bound in LOSSY_TRACK_M.items():
        assert np.all(tr[phase] < bound), (phase, tr[phase], f.sim_log_text())
    assert np.max(f.score.est_rms[S.POS]) < LOSSY_EST_POS_M, f.score.est_rms
    sel = f.score.controlled
    tx = f.score.truth[sel]
    assert np.max(tilt_deg(tx[:, S.PHI], tx[:, S.THETA])) < LOSSY_MAX_TILT_DEG
    dev = np.linalg.norm(tx[:, S.POS] - f.score.ref[sel], axis=1)
    assert np.nanmax(dev) < LOSSY_MAX_DEV_M, np.nanmax(dev)
    log = read_csv(str(tmp_path / "log_hgo_backstepping.csv"))
    assert np.all(np.isfinite(log["x_vx"]))          # kept estimating throughout


BLACKOUT = (20.0, 5.0)     # sim_vehicle --blackout START:LEN, telemetry time
GUID_TIMEOUT_S = 1.0       # the companion's --guid-timeout default, set while flying
# drift while the link is dark (5 s). The companion bounds the body-rate feed-forward so that
# ArduCopter's input_quaternion, turning the held target by the last rate until GUID_TIMEOUT
# (sim_vehicle does the same), adds at most SetpointLimits.hold_tilt_rad (5 deg) of tilt:
# checked on the wire below, exactly; and it sets GUID_TIMEOUT to 1 s, so the last attitude and
# thrust are held 1 s, not ArduCopter's 3 s. Measured over seeds 3-8: horizontal drift 2.6-3.5 m,
# whole hold 3-D 3.3-4.5 m, never below 1 m of the 2 m hold (with GUID_TIMEOUT 3 s: 0.8-7.1 m,
# 2.1-13.1 m, on the ground 2 runs in 6). The bounds are twice the worst measured.
BLACKOUT_XY_DRIFT_M = 7.0
BLACKOUT_DRIFT_M = 9.0


def _setpoints(path):
    """(time_boot_ms s, |(p, q)| rad/s, type_mask) of every SET_ATTITUDE_TARGET in a tlog."""
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    out = []
    while True:
        m = log.recv_match(type="SET_ATTITUDE_TARGET")
        if m is None:
            return np.array(out).reshape(-1, 3)
        out.append((m.time_boot_ms * 1e-3, math.hypot(m.body_roll_rate, m.body_pitch_rate), m.type_mask))


def test_5_s_blackout_levels_the_vehicle_and_the_companion_recovers(fly, tmp_path):
    b0, blen = BLACKOUT
    b1 = b0 + blen
    tlog = tmp_path / "sim.tlog"
    f = fly("hgo", "backstepping", mission="hold@30", telemetry_hz=50.0,
            sim_args=("--blackout", f"{b0:g}:{blen:g}", "--tlog", str(tlog)))
    assert f.result.exit_code == 0 and "landed and disarmed" in f.events, f.events
    t0 = f.result.control_t0_s
    assert t0 is not None and t0 + 2.0 < b0 < b1 + 4.0 < t0 + 30.0, (t0, "blackout not inside the hold")
    ev = " | ".join(f.events)
    # (no "telemetry stale" required: in lock-step the emulator free-runs through a blackout,
    # 5 s of telemetry time in less wall time than the stale timeout; the stale report this test
    # used to see was the 1 s lock-step stall on the unanswered frame that ended the gap)
    assert "telemetry gap" in ev and "control resumed" in ev, ev
    sps = _setpoints(tlog)
    sp = sps[:, 0]
    assert not np.any((sp > b0 + 0.05) & (sp < b1)), "setpoints sent without telemetry"
    # no setpoint on the wire could tilt the autopilot's target by more than the hold margin
    # if it were the last one (input_quaternion integrating it for GUID_TIMEOUT)
    hold_tilt = SetpointLimits().hold_tilt_rad
    assert np.any(sps[:, 2] == 0), "no body-rate feed-forward sent at all"
    assert np.max(sps[:, 1]) * GUID_TIMEOUT_S <= hold_tilt + 1e-5, np.max(sps[:, 1])
    assert np.sum((sp > b1 + 1.5) & (sp < t0 + 30.0)) > 100, "companion did not take the vehicle back"
    truth = read_csv(str(tmp_path / "truth_hgo_backstepping.csv"))
    t = truth["t_s"]
    lev = (t > b0 + GUID_TIMEOUT_S + 0.5) & (t < b1)
    assert lev.sum() > 50
    assert np.max(tilt_deg(truth["phi"][lev], truth["theta"][lev])) < 3.0   # levelled
    hold = np.nanmedian(f.score.ref[f.score.controlled], axis=0)
    dark = (t >= b0) & (t <= b1)
    xy = np.c_[truth["x"][dark], truth["y"][dark]]
    assert np.max(np.linalg.norm(xy - hold[:2], axis=1)) < BLACKOUT_XY_DRIFT_M
    # recovered: the companion flies the vehicle back and holds it on the hold point
    end = f.score.controlled & (f.score.t > t0 + 30.0 - 1.0)
    assert end.sum() > 25
    err = np.linalg.norm(f.score.truth[end][:, S.POS] - f.score.ref[end], axis=1)
    assert np.nanmax(err) < 0.15, np.nanmax(err)
    whole = (t > t0) & (t < t0 + 30.0)
    pos = np.c_[truth["x"][whole], truth["y"][whole], truth["z"][whole]]
    assert np.max(np.linalg.norm(pos - hold, axis=1)) < BLACKOUT_DRIFT_M
    assert math.isfinite(f.score.track_rms[2])
