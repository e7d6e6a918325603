"""The per-frame path made scalar (builder conversions, the loop's divergence check, scoring
and rotor mixing, the controllers' allocation) gives what the plain numpy code gave: the
references here are that code (numpy on small arrays, np.linalg.solve per frame), run beside
the new one on the same inputs; equal bit for bit where the operations are the same, else
within 1e-12."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

import mavobs.companion.loop as loop_mod
from mavobs.companion.loop import CompanionLoop, LoopConfig
from mavobs.companion.mission import MissionRunner, parse_mission
from mavobs.controllers import make_controller
from mavobs.controllers.common import Allocator
from mavobs.controllers.smc import SmcConfig
from mavobs.mavlink import frames
from mavobs.mavlink.measurement import MeasurementBuilder
from mavobs.mavlink.setpoint import Setpoint, ThrustModel
from mavobs.model import mixing
from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.observers import make_observer
from mavobs.trajectories import make_trajectory

from .test_perf_equivalence_frames import ref_build_setpoint, ref_euler_rates_from_body_rates

TOL = 1e-12
_D = np.array([1.0, -1.0, -1.0])
MAV = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(msg):
    return mavlink2.MAVLink(None).decode(bytearray(msg.pack(MAV)))


def frame(t_ms, pos_ned, vel_ned, att, rates):
    return [wire(mavlink2.MAVLink_local_position_ned_message(t_ms, *pos_ned, *vel_ned)),
            wire(mavlink2.MAVLink_attitude_message(t_ms, *att, *rates))]


def stream(seed, n=700, rate_hz=250):
    """Telemetry of a vehicle swaying about a hover point, with a 2 s gap and an attitude jump
    the observer cannot follow (a fault), as (time_boot_ms, messages)."""
    rng = np.random.default_rng(seed)
    out = []
    t = 1000.0
    for k in range(n):
        s = math.sin(0.02 * k)
        pos = (0.3 * s + rng.normal(0, 0.01), -0.2 * s, -2.0 + 0.1 * s)
        vel = (0.1 * math.cos(0.02 * k), rng.normal(0, 0.05), 0.02)
        roll = 0.05 * s + (2.5 if k == 500 else 0.0)
        att = (roll, -0.04 * s, 3.1 + 0.2 * s)        # yaw crosses +-pi
        rates = tuple(rng.normal(0, 0.2, 3))
        if k == 300:
            t += 2000.0                                 # a telemetry gap
        out.append((int(t), frame(int(t), pos, vel, att, rates)))
        t += 1000.0 / rate_hz
    return out


# --- the builder --------------------------------------------------------------------------
@pytest.mark.parametrize("unwrap", [False, True])
def test_builder_values_are_the_frame_formulas(unwrap):
    b = MeasurementBuilder(sysid=1, unwrap_yaw=unwrap)
    psi_last = None
    n = 0
    for _, msgs in stream(2, n=400):
        lp, at = msgs
        assert b.feed(lp) is None
        m = b.feed(at)
        pv = np.concatenate([np.array([lp.x, lp.y, lp.z]) * _D, np.array([lp.vx, lp.vy, lp.vz]) * _D])
        att = np.array([at.roll, -at.pitch, frames.wrap_pi(-at.yaw)])
        if unwrap:
            if psi_last is not None:
                att[2] = psi_last + frames.wrap_pi(att[2] - psi_last)
            psi_last = float(att[2])
        rates = ref_euler_rates_from_body_rates(att[0], att[1], np.array([at.rollspeed, at.pitchspeed,
                                                                          at.yawspeed]) * _D)
        if m is None:
            continue
        n += 1
        assert m.values.dtype == float and m.values.shape == (S.N_STATE,)
        assert np.array_equal(m.values, np.concatenate([pv, att, rates]))
        assert m.fresh.all() and m.have.all() and m.position_source == "local"
    assert n > 300


def test_builder_keeps_nan_for_what_never_came():
    b = MeasurementBuilder(sysid=1)
    _, (lp, at) = stream(1, n=1)[0]
    m = b.feed(at)
    assert np.isnan(m.values[S.POS]).all() and np.isnan(m.values[S.VEL]).all()
    assert not m.have[S.POS].any() and m.have[S.ATT].all()


# --- the loop's per-frame checks ----------------------------------------------------------
def ref_diverged(c, mask, x, y):
    if not np.all(np.isfinite(x)):
        return "estimate is NaN or inf"
    mp = mask[S.POS]
    if mp.any() and np.max(np.abs(x[S.POS][mp] - y[S.POS][mp])) > c.divergence_pos_m:
        return f"diverged: position off the measurement by more than {c.divergence_pos_m:g} m"
    ma = mask[S.ATT]
    if ma.any():
        d = np.abs((x[S.ATT] - y[S.ATT] + math.pi) % (2 * math.pi) - math.pi)
        d[~ma] = 0.0
        if np.max(d) > c.divergence_att_rad:
            k = int(np.argmax(d))
            return (f"diverged: {S.STATE_NAMES[S.PHI + k]} {d[k]:.2f} rad off the measurement "
                    f"(limit {c.divergence_att_rad:g})")
    if np.max(np.abs(x[S.VEL])) > c.divergence_vel_m_s:
        return f"diverged: velocity estimate beyond {c.divergence_vel_m_s:g} m/s"
    if np.max(np.abs(x[S.RATE])) > c.divergence_rate_rad_s:
        return f"diverged: rate estimate beyond {c.divergence_rate_rad_s:g} rad/s"
    return None


def ref_score(stats, x, y):
    ok = np.isfinite(y)
    d = x - y
    with np.errstate(invalid="ignore"):      # an inf in y (not scored) warned here
        d[S.ATT] = (d[S.ATT] + math.pi) % (2 * math.pi) - math.pi
    stats.est_sq[ok] += d[ok] ** 2
    stats.est_n[ok] += 1


class RefLoop(CompanionLoop):
    """The loop with the numpy divergence check and scoring and the per-frame solve of the
    rotor speeds (mixing.rotor_speeds_from_inputs)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._mixer = None

    def _diverged(self, x, y):
        return ref_diverged(self.config, self.mask, x, y)

    def _score(self, x, y):
        ref_score(self.stats, x, y)


def _loops(observer):
    veh = load_vehicle("ekbf_smc")
    obs = make_observer(observer, veh, mask=S.MASK_FULL if observer == "ekf" else None)
    return obs, veh


@pytest.mark.parametrize("mask", ["pose", "full", "att_only", "pos_only"])
def test_divergence_check_and_score_equal_the_numpy_code(mask):
    rng = np.random.default_rng(7)
    m = {"pose": S.MASK_POSE, "full": S.MASK_FULL}.get(mask)
    if m is None:
        m = np.zeros(S.N_STATE, dtype=bool)
        m[S.ATT if mask == "att_only" else S.POS] = True
    veh = load_vehicle("ekbf_smc")
    loop = CompanionLoop(make_observer("hgo", veh, mask=m), veh)
    ref = RefLoop(make_observer("hgo", veh, mask=m), veh)
    seen = set()
    for k in range(4000):
        y = rng.normal(0.0, 2.0, S.N_STATE)
        x = y + rng.normal(0.0, 1.0, S.N_STATE) * rng.choice([0.1, 1.0, 3.0, 40.0], S.N_STATE)
        if k % 9 == 0:
            y[rng.integers(0, S.N_STATE, 2)] = np.nan          # unmeasured or missing entries
        if k % 23 == 0:
            x[rng.integers(0, S.N_STATE)] = rng.choice([np.nan, np.inf])
        why = loop._diverged(x, y)
        assert why == ref_diverged(loop.config, loop.mask, x, y)
        seen.add(why.split(" ")[0] + (why.split(" ")[1] if why.startswith("div") else "") if why else None)
        loop._score(x.copy(), y.copy())
        ref._score(x.copy(), y.copy())
    assert np.array_equal(loop.stats.est_sq, ref.stats.est_sq, equal_nan=True)
    assert np.array_equal(loop.stats.est_n, ref.stats.est_n)
    assert None in seen and len(seen) >= 3


@pytest.mark.parametrize("frame_name", ["plus", "x", "plus_ardupilot"])
def test_rotor_residual_equals_the_per_frame_solve(frame_name):
    # bit for bit: at a rotor's minimum speed sqrt turns a rounding difference of its squared
    # speed into ~1e-6 rad/s (a rearranged solve differed by that much)
    veh = load_vehicle("ekbf_smc").replace(frame=frame_name)
    mixer = loop_mod._RotorMixer(veh)
    rng = np.random.default_rng(4)
    hover = veh.hover_thrust_n
    for k in range(3000):
        wrench = np.array([rng.uniform(0.0, 3.0) * hover, *rng.normal(0.0, 0.3 if k % 2 else 3.0, 3)])
        w = mixing.rotor_speeds_from_inputs(wrench, veh)
        assert mixer.residual(wrench) == mixing.rotor_residual(w, veh)


# --- the controllers ----------------------------------------------------------------------
def ref_allocate(a: Allocator, thrust_n, tx, ty, tz):
    """Allocator.allocate as it was written with index loops."""
    def scale(base, delta):
        s = 1.0
        for i in range(4):
            d = delta[i]
            if d > 0.0:
                s = min(s, (a.w2max - base[i]) / d)
            elif d < 0.0:
                s = min(s, (a.w2min - base[i]) / d)
        return max(0.0, s)
    u1 = min(max(thrust_n, a.thrust_min_n), a.thrust_max_n)
    c = [[float(a.minv[i, j]) for j in range(4)] for i in range(4)]
    base = [c[i][0] * u1 for i in range(4)]
    drp = [c[i][1] * tx + c[i][2] * ty for i in range(4)]
    s = scale(base, drp)
    base = [base[i] + s * drp[i] for i in range(4)]
    dy = [c[i][3] * tz for i in range(4)]
    sy = scale(base, dy)
    lo, hi = a.w2min, a.w2max
    w1, w2, w3, w4 = (min(max(base[i] + sy * dy[i], lo), hi) for i in range(4))
    wrench = np.array([a.b * (w1 + w2 + w3 + w4), a._lb * (w4 - w2),
                       a._lb * (w3 - w1), a._d * (w2 + w4 - w1 - w3)])
    return wrench, math.sqrt(w2) + math.sqrt(w4) - math.sqrt(w1) - math.sqrt(w3)


class _RefAllocator(Allocator):
    def allocate(self, thrust_n, tx, ty, tz):
        return ref_allocate(self, thrust_n, tx, ty, tz)


@pytest.mark.parametrize("name,config", [("backstepping", None), ("smc", None),
                                         ("smc", SmcConfig(switching="sat"))])
def test_controllers_equal_the_numpy_parameter_vector_and_index_loops(name, config):
    veh = load_vehicle("ekbf_smc")
    new = make_controller(name, veh, config)
    ref = make_controller(name, veh, config)
    ref._pv = veh.vector()                          # numpy scalars, as before
    ref.alloc.__class__ = _RefAllocator
    rng = np.random.default_rng(9)
    traj = make_trajectory("helix", start_m=(0.0, 0.0, 1.0))
    for k in range(1500):
        if k % 300 == 0:
            new.reset()
            ref.reset()
        t = 0.004 * k
        x = S.hover_state((0.0, 0.0, 1.0)) + rng.normal(0.0, 0.3 if k % 4 else 2.0, S.N_STATE)
        r = traj.sample(t)
        a, b = new.update(t, x, r, 0.004), ref.update(t, x, r, 0.004)
        for f in ("wrench", "att_target_rad", "rate_ff_rad_s"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
        assert a.thrust_n == b.thrust_n and new._om == ref._om
        if name == "smc":
            assert np.array_equal(new.surfaces, ref.surfaces)


# --- the whole loop -----------------------------------------------------------------------
def _ref_build(*args, **kw):
    return Setpoint(**ref_build_setpoint(*args, **kw))


def _run(loop_cls, observer, controller, seed):
    veh = load_vehicle("ekbf_smc")
    events = []
    obs = make_observer(observer, veh)
    loop = loop_cls(obs, veh, controller=make_controller(controller, veh),
                    mission=MissionRunner(parse_mission("hold@3+helix@10")),
                    thrust=ThrustModel(veh.hover_throttle, veh.hover_thrust_n, True),
                    config=LoopConfig(rate_hz=125, inputs="command", settle_s=0.2),
                    builder=MeasurementBuilder(sysid=1), on_event=events.append)
    out = []
    for k, (t_ms, msgs) in enumerate(stream(seed)):
        for m in msgs:
            sp = loop.feed(m)
            if sp is not None:
                out.append(("sp", sp))
        if k == 20:
            loop.start_control()
        if loop.est is not None:
            out.append(("x", loop.est.x.copy()))
        if loop.u_cmd is not None:
            out.append(("u", loop.u_cmd.copy()))
    return out, loop, events


@pytest.mark.parametrize("observer,controller", [("hgo", "backstepping"), ("smo", "smc"),
                                                 ("ekf", "backstepping")])
def test_loop_outputs_equal_the_numpy_code_frame_by_frame(monkeypatch, observer, controller):
    new, loop, events = _run(CompanionLoop, observer, controller, seed=3)
    monkeypatch.setattr(loop_mod, "build_setpoint", _ref_build)
    ref, ref_loop, ref_events = _run(RefLoop, observer, controller, seed=3)
    assert events == ref_events
    assert any("telemetry gap" in e for e in events) and any("diverged" in e for e in events)
    assert [k for k, _ in new] == [k for k, _ in ref]
    n_sp = 0
    for (kind, a), (_, b) in zip(new, ref):
        if kind == "sp":
            n_sp += 1
            for f in ("time_boot_ms", "type_mask", "tilt_limited", "thrust_limited", "rate_limited"):
                assert getattr(a, f) == getattr(b, f), f
            for f in ("q_ned_frd", "body_rates_frd", "att_model_rad"):
                np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=TOL)
            assert a.thrust_norm == pytest.approx(b.thrust_norm, rel=0, abs=TOL)
            assert a.thrust_n == pytest.approx(b.thrust_n, rel=0, abs=TOL)
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=TOL)
    assert n_sp > 200
    for f in ("est_sq", "est_n", "track_sq"):
        np.testing.assert_allclose(getattr(loop.stats, f), getattr(ref_loop.stats, f), rtol=1e-10)
    assert loop.stats.setpoints == ref_loop.stats.setpoints
    assert loop.stats.observer_faults == ref_loop.stats.observer_faults >= 1
