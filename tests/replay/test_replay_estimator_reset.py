"""Resets of the autopilot's own estimate (issue 12 defect 5): an EKF reset moves the position
4-5 m in 0.25 s while the reported speed is under 1 m/s (a 0.5 m z step on another log), and
the observers took it as motion (15-20 m/s velocity spikes). The detector
(mavobs.mavlink.estimator_reset) alone, then replay restarting the observers at each reset."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from mavobs import cli
from mavobs.data import SAMPLE_TLOG
from mavobs.mavlink.estimator_reset import Reset, ResetDetector
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.session import replay_file

VEHICLE = load_vehicle("ekbf_smc")


def _meas(t_s, pos, vel, psi=0.0, dpsi=0.0, fresh_pos=True, segment=0, gap=False, phi=0.0):
    v = np.zeros(S.N_STATE)
    v[S.POS], v[S.VEL] = pos, vel
    v[S.PHI], v[S.PSI], v[S.DPSI] = phi, psi, dpsi
    fresh = np.ones(S.N_STATE, dtype=bool)
    fresh[S.POS] = fresh[S.VEL] = fresh_pos
    return SimpleNamespace(t_us=int(round(t_s * 1e6)), values=v, fresh=fresh, segment=segment,
                           gap=gap, position_source="local")


def _hover(det, t0, t1, rate=4.0, pos=(0.0, 0.0, 5.0), rng=None, step_at=None, step=(0, 0, 0)):
    """Feed a hover (seeded noise 2 cm, 0.1 m/s) from t0 to t1; a position step from step_at."""
    out = []
    for k in range(int(round((t1 - t0) * rate))):
        t = t0 + k / rate
        p = np.array(pos, dtype=float)
        if step_at is not None and t >= step_at:
            p = p + step
        vel = np.zeros(3)
        if rng is not None:
            p = p + rng.normal(0, 0.02, 3)
            vel = rng.normal(0, 0.1, 3)
        r = det.update(_meas(t, p, vel))
        if r is not None:
            out.append(r)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("step", [(4.5, 0.0, 0.0), (-3.0, 3.0, 0.0), (0.0, 0.0, 0.5), (0.0, 0.0, -0.5)])
def test_a_position_step_the_velocity_cannot_explain_is_one_reset(seed, step):
    det = ResetDetector()
    got = _hover(det, 0.0, 20.0, rng=np.random.default_rng(seed), step_at=10.0, step=step)
    assert len(got) == 1
    (r,) = got
    assert r.t_us == 10_000_000 and r.cause == "position step"
    np.testing.assert_allclose(r.dpos_m, step, atol=0.15)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_aggressive_motion_is_not_a_reset(seed):
    """4 Hz samples of a fast helix (8 m/s, 6 m/s^2 centripetal, climbing 2 m/s) spinning its yaw
    at up to 3 rad/s with 8 rad/s^2, with seeded noise: the reported velocity explains it."""
    rng = np.random.default_rng(seed)
    det = ResetDetector()
    radius, w = 10.0, 0.8
    resets = []
    for k in range(400):
        t = k * 0.25 + rng.uniform(-0.01, 0.01)
        pos = [radius * math.cos(w * t), radius * math.sin(w * t), 2.0 * t]
        vel = [-radius * w * math.sin(w * t), radius * w * math.cos(w * t), 2.0]
        psi = 3.0 * math.sin(0.9 * t) / 0.9 * 0.9      # yaw rate 2.7 cos(0.9 t): accel 2.4
        dpsi = 2.7 * math.cos(0.9 * t)
        m = _meas(t, np.add(pos, rng.normal(0, 0.05, 3)), np.add(vel, rng.normal(0, 0.1, 3)),
                  psi=psi + rng.normal(0, 0.01), dpsi=dpsi + rng.normal(0, 0.02))
        r = det.update(m)
        if r is not None:
            resets.append(r)
    assert resets == []


def test_a_yaw_step_the_rate_cannot_explain_is_a_reset():
    det = ResetDetector()
    found = []
    for k in range(80):
        t = k * 0.1
        psi = 0.5 * t + (0.6 if t >= 4.0 else 0.0)     # turning at 0.5 rad/s, +0.6 rad at 4 s
        r = det.update(_meas(t, (0, 0, 5), (0, 0, 0), psi=psi, dpsi=0.5))
        if r is not None:
            found.append(r)
    assert len(found) == 1 and found[0].cause == "yaw step"
    assert found[0].t_us == 4_000_000 and found[0].dyaw_rad == pytest.approx(0.6, abs=1e-6)


def test_inverted_or_on_its_side_the_yaw_is_not_checked():
    det = ResetDetector()
    for k in range(40):                               # inverted: Euler yaw rate meaningless
        assert det.update(_meas(k * 0.1, (0, 0, 0), (0, 0, 0), psi=(k % 2) * 1.5,
                                phi=math.pi - 0.1)) is None


def test_a_gap_a_reboot_or_a_source_switch_starts_a_new_baseline():
    det = ResetDetector()
    assert det.update(_meas(0.0, (0, 0, 5), (0, 0, 0))) is None
    assert det.update(_meas(5.0, (40, 0, 5), (0, 0, 0), gap=True)) is None
    assert det.update(_meas(0.1, (0, 9, 5), (0, 0, 0), segment=1)) is None
    m = _meas(0.2, (9, 9, 5), (0, 0, 0), segment=1)
    m.position_source = "global"
    assert det.update(m) is None


@pytest.mark.parametrize("text", ["EKF3 IMU0 MAG0 in-flight yaw alignment complete",
                                  "EKF3 IMU1 emergency yaw reset", "EKF3 lane switch 1",
                                  "EKF3 IMU0 yaw aligned to GPS velocity",
                                  "EKF3 IMU0 MAG1 ground mag anomaly, yaw re-aligned",
                                  "EKF2 IMU0 emergency yaw reset", "EKF primary changed:1"])
def test_the_autopilots_reset_texts_give_one_reset_with_the_step_measured(text):
    det = ResetDetector()
    _hover(det, 0.0, 5.0)
    assert det.on_statustext(text, 5_000_000)
    assert det.on_statustext(text.replace("IMU0", "IMU1"), 5_050_000)   # the other lane
    got = _hover(det, 5.0, 10.0, pos=(0.2, 0.0, 5.0))                   # a 0.2 m step: small
    assert len(got) == 1 and got[0].cause == text and got[0].t_us == 5_000_000
    np.testing.assert_allclose(got[0].dpos_m, (0.2, 0, 0), atol=1e-9)


@pytest.mark.parametrize("text", ["PreArm: Need 3D Fix", "EKF3 IMU0 is using GPS",
                                  "EKF3 IMU0 origin set", "Arming motors", "Crash: Disarming"])
def test_other_texts_are_not_resets(text):
    det = ResetDetector()
    assert not det.on_statustext(text, 1_000_000)


def test_a_reset_counter_that_changes_is_a_reset():
    det = ResetDetector()
    _hover(det, 0.0, 2.0)
    assert not det.on_reset_counter(3, 2_000_000, None)     # first seen
    assert not det.on_reset_counter(3, 2_100_000, 3)
    assert det.on_reset_counter(4, 2_200_000, 3)
    got = _hover(det, 2.25, 4.0)
    assert len(got) == 1 and got[0].cause == "reset counter"
    assert set(Reset.__dataclass_fields__) >= {"t_us", "dpos_m", "dyaw_rad"}


# -- in replay -----------------------------------------------------------------------------

def _shifted(src, dst, t_from_ms, dn_m=0.0, dup_m=0.0, dyaw=0.0):
    """Rewrite a sim log with the autopilot's estimate stepped from t_from_ms: position north
    by dn_m and up by dup_m (LOCAL_POSITION_NED and GLOBAL_POSITION_INT), yaw by dyaw."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    from sim_vehicle.links import TlogWriter

    from mavobs.replay.reader import read_tlog

    w = TlogWriter(str(dst))
    macs = {}
    for m in read_tlog(src):
        key = (m.get_srcSystem(), m.get_srcComponent())
        mav = macs.setdefault(key, mavlink.MAVLink(None, srcSystem=key[0], srcComponent=key[1]))
        t = m.get_type()
        late = getattr(m, "time_boot_ms", -1) >= t_from_ms
        if late and t == "LOCAL_POSITION_NED":
            m.x += dn_m
            m.z -= dup_m
        elif late and t == "GLOBAL_POSITION_INT":
            m.lat += int(round(math.degrees(dn_m / 6378137.0) * 1e7))
            m.alt += int(round(dup_m * 1000))
            m.relative_alt += int(round(dup_m * 1000))
        elif late and t == "ATTITUDE":
            m.yaw = math.atan2(math.sin(m.yaw + dyaw), math.cos(m.yaw + dyaw))
        buf = m.pack(mav) if late and t in ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                                            "ATTITUDE") else m.get_msgbuf()
        w.record(buf, int(m._timestamp * 1e6))
    w.close()


def test_replay_restarts_the_observers_at_a_position_reset_and_reports_it(tmp_path, capsys):
    stepped = tmp_path / "reset.tlog"
    _shifted(SAMPLE_TLOG, stepped, 15_000, dn_m=4.5)
    plain = replay_file(SAMPLE_TLOG, ["hgo"], VEHICLE, progress=False)
    res = replay_file(stepped, ["hgo"], VEHICLE, progress=False)
    (r,) = res.track.autopilot_resets
    assert r.t_us == 15_000_000 and r.dpos_m[0] == pytest.approx(4.5, abs=0.2)
    assert res.replay.runs[0].resets == plain.replay.runs[0].resets + 1
    # no velocity spike: the run after the step is the plain run's within the restart transient
    vx = res.replay.runs[0].x[:, S.VX]
    assert np.nanmax(np.abs(vx - plain.replay.runs[0].x[:, S.VX])) < 1.0
    assert cli.main(["replay", str(stepped), "--json"]) == 0
    cap = capsys.readouterr()
    (log,) = json.loads(cap.out)["logs"]
    (jr,) = log["autopilot_resets"]
    assert jr["t_s"] == pytest.approx(15.0, abs=0.06) and jr["dpos_m"][0] == pytest.approx(4.5, abs=0.2)
    assert "dyaw_rad" in jr and log["position_source_switches"] == 0
    assert "autopilot estimate resets: 1 (observers restart at each)" in cap.err
    assert "reset at 15.0 s" in cap.err and "4.5" in cap.err


@pytest.mark.parametrize("kw", [{"dup_m": 0.5}, {"dyaw": 0.8}])
def test_a_z_step_or_a_yaw_step_in_a_log_is_found(tmp_path, kw):
    stepped = tmp_path / "reset.tlog"
    _shifted(SAMPLE_TLOG, stepped, 20_000, **kw)
    res = replay_file(stepped, ["hgo"], VEHICLE, progress=False)
    (r,) = res.track.autopilot_resets
    assert r.t_us == 20_000_000
    if "dup_m" in kw:
        assert r.dpos_m[2] == pytest.approx(0.5, abs=0.1)
    else:                                   # model yaw is minus the wire's
        assert r.dyaw_rad == pytest.approx(-0.8, abs=0.05)


def test_no_false_reset_on_the_test_logs(real_2015, sitl_corrupt):
    """The real 2015 flight (3.5 Hz, aggressive, reboots) and the sim logs: no reset while
    airborne. The 2015 log's one step is at touchdown: the altitude jumps 0.6 m up while the
    vehicle reports descending at 0.3 m/s (time_boot_ms 338077; disarmed 0.3 s later)."""
    from mavobs.replay import phases
    from mavobs.replay.session import t_of
    from pathlib import Path
    data = Path(__file__).resolve().parents[1] / "data"
    for log in (SAMPLE_TLOG, data / "companion-hover-100hz.tlog", data / "sim-guided-4hz-sysid7.tlog",
                sitl_corrupt):
        assert replay_file(log, ["hgo"], VEHICLE, progress=False).track.autopilot_resets == []
    res = replay_file(real_2015, ["hgo"], VEHICLE, progress=False)
    for r in res.track.autopilot_resets:
        k = np.searchsorted(res.replay.t_s, t_of(res.track, r.t_us))
        assert res.replay.phase[min(k, res.replay.t_s.size - 1)] != phases.AIRBORNE
        assert abs(r.dpos_m[2]) > 0.5 and math.hypot(r.dpos_m[0], r.dpos_m[1]) < 0.1
    assert len(res.track.autopilot_resets) <= 1
