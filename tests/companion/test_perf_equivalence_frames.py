"""The scalar per-frame forms of the frame conversions and of build_setpoint give what the plain
numpy formulas give (bit for bit where the operations are the same, else within 1e-12).

The references below are the formulas as they were written before the per-frame path was made
scalar (numpy on small arrays): matrix products, np.clip, np.linalg.norm."""

import math

import numpy as np
import pytest

from mavobs.controllers.base import Command
from mavobs.mavlink import frames
from mavobs.mavlink.setpoint import (IGNORE_BODY_RATES, SetpointLimits, ThrustModel, build_setpoint,
                                     bound_rate_ff, limit_tilt, tilt_rad)

TOL = 1e-12
_D = np.array([1.0, -1.0, -1.0])


# --- the plain formulas ---------------------------------------------------------------------
def ref_euler_rate_matrix(phi, theta):
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cp, ct * sp], [0.0, -sp, cp * ct]])


def ref_quat_from_euler(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def ref_euler_rates_from_body_rates(phi, theta, pqr_flu):
    sp, cp, ct = math.sin(phi), math.cos(phi), math.cos(theta)
    if abs(ct) < 1e-6:
        ct = math.copysign(1e-6, ct)
    tt = math.sin(theta) / ct
    p, q, r = (float(v) for v in pqr_flu)
    return np.array([p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct])


def ref_bound_rate_ff(rates_frd, tilt_target_rad, limits, prev_rates_frd=None, dt_s=None):
    w = np.clip(np.asarray(rates_frd, dtype=float), -limits.max_rate_ff_rad_s, limits.max_rate_ff_rad_s)
    if limits.rate_ff_tau_s > 0 and prev_rates_frd is not None and dt_s is not None and dt_s > 0:
        prev = np.asarray(prev_rates_frd, dtype=float)
        if np.all(np.isfinite(prev)):
            a = dt_s / (limits.rate_ff_tau_s + dt_s)
            w = prev + a * (w - prev)
    cut = False
    if math.isfinite(limits.hold_s):
        room = max(0.0, min(limits.hold_tilt_rad, limits.max_tilt_rad - tilt_target_rad))
        pq_max = room / limits.hold_s
        pq = math.hypot(w[0], w[1])
        if pq > pq_max:
            w[:2] *= pq_max / pq
            cut = True
        r_max = limits.hold_yaw_rad / limits.hold_s
        if abs(w[2]) > r_max:
            w[2] = math.copysign(r_max, w[2])
            cut = True
    return w, cut


def ref_build_setpoint(cmd, time_boot_ms, thrust, limits=SetpointLimits(), rate_ff=True,
                       prev_rates_frd=None, dt_s=None):
    """build_setpoint as the numpy formulas: returns the Setpoint's fields as a dict."""
    att = np.asarray(cmd.att_target_rad, dtype=float)
    rff = np.asarray(cmd.rate_ff_rad_s, dtype=float)
    if not (np.all(np.isfinite(att)) and math.isfinite(float(cmd.thrust_n))):
        raise ValueError("controller command is not finite")
    phi, theta, tilt_lim = limit_tilt(float(att[0]), float(att[1]), limits.max_tilt_rad)
    psi = frames.wrap_pi(float(att[2]))
    q = ref_quat_from_euler(phi, -theta, frames.wrap_pi(-psi))
    q = q / np.linalg.norm(q)
    rate_lim = False
    if rate_ff and np.all(np.isfinite(rff)):
        rates = (ref_euler_rate_matrix(phi, theta) @ rff) * _D
        rates, rate_lim = ref_bound_rate_ff(rates, tilt_rad(phi, theta), limits, prev_rates_frd, dt_s)
        mask = 0
    else:
        rates = np.zeros(3)
        mask = IGNORE_BODY_RATES
    cos_tilt = math.cos(phi) * math.cos(theta)
    tn = thrust.norm_from_newtons(float(cmd.thrust_n), cos_tilt)
    tn_b = min(limits.thrust_max_norm, max(limits.thrust_min_norm, tn))
    return dict(time_boot_ms=int(time_boot_ms), q_ned_frd=q, body_rates_frd=rates,
                thrust_norm=float(tn_b), type_mask=mask, att_model_rad=np.array([phi, theta, psi]),
                thrust_n=thrust.newtons_from_norm(tn_b, cos_tilt), tilt_limited=tilt_lim,
                thrust_limited=tn_b != tn, rate_limited=rate_lim)


def assert_setpoint_matches(sp, ref):
    for k, v in ref.items():
        got = getattr(sp, k)
        if isinstance(v, np.ndarray):
            assert isinstance(got, np.ndarray) and got.shape == v.shape, k
            np.testing.assert_allclose(got, v, rtol=0, atol=TOL, err_msg=k)
        elif isinstance(v, float):
            assert got == pytest.approx(v, rel=0, abs=TOL), k
        else:
            assert got == v and type(got) is type(v), k


# --- frames -----------------------------------------------------------------------------------
def test_scalar_frame_conversions_equal_the_array_formulas():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        phi, theta, psi = rng.uniform(-3.5, 3.5, 3)
        if rng.random() < 0.05:
            theta = math.copysign(math.pi / 2, theta)      # the cos(theta) floor
        rates = rng.normal(0.0, 2.0, 3)
        got = frames.body_rates_from_euler_rates_xyz(phi, theta, *rates)
        np.testing.assert_allclose(got, ref_euler_rate_matrix(phi, theta) @ rates, rtol=0, atol=TOL)
        got = frames.euler_rates_from_body_rates_xyz(phi, theta, *rates)
        assert np.array_equal(got, ref_euler_rates_from_body_rates(phi, theta, rates))
        assert np.array_equal(frames.euler_rates_from_body_rates((phi, theta, psi), rates),
                              ref_euler_rates_from_body_rates(phi, theta, rates))
        got = frames.body_rates_frd_to_model_euler_rates_xyz(phi, theta, *rates)
        assert np.array_equal(got, ref_euler_rates_from_body_rates(phi, theta, rates * _D))
        assert np.array_equal(frames.quat_from_euler(phi, theta, psi), ref_quat_from_euler(phi, theta, psi))
        assert np.array_equal(frames.quat_ned_frd_from_model_euler_xyz(phi, theta, psi),
                              ref_quat_from_euler(phi, -theta, frames.wrap_pi(-psi)))
        assert np.array_equal(frames.euler_ned_to_model_xyz(phi, theta, psi),
                              np.array([phi, -theta, frames.wrap_pi(-psi)]))
        v = rng.normal(0.0, 100.0, 3)
        assert np.array_equal(frames.vec_ned_to_nwu_xyz(*v), v * _D)


# --- build_setpoint ----------------------------------------------------------------------------
LIMITS = [
    SetpointLimits(),
    SetpointLimits(rate_ff_tau_s=0.0, hold_s=math.inf),
    SetpointLimits(rate_ff_tau_s=0.05, hold_s=1.0, max_rate_ff_rad_s=1.0),
    SetpointLimits(max_tilt_rad=math.radians(15), rate_ff_tau_s=0.02, hold_tilt_rad=0.01),
]


@pytest.mark.parametrize("limits", LIMITS)
def test_build_setpoint_equals_the_numpy_formulas(limits):
    rng = np.random.default_rng(5)
    thrusts = [ThrustModel(0.4, 10.0, False), ThrustModel(0.35, 14.7, True)]
    prev = None
    n_tilt = n_rate = n_thrust = 0
    for k in range(1500):
        att = rng.normal(0.0, 0.5, 3) * (4.0 if k % 7 == 0 else 1.0)       # some beyond max tilt
        rff = rng.normal(0.0, 1.0, 3) * (10.0 if k % 5 == 0 else 1.0)      # some cut by the bounds
        if k % 50 == 0:
            rff[k % 3] = math.nan                                           # no feed-forward
        thrust_n = float(rng.uniform(-5.0, 40.0))
        c = Command(rng.normal(size=4), att, rff, thrust_n)
        tm = thrusts[k % 2]
        rate_ff = k % 11 != 0
        dt = None if k % 13 == 0 else float(rng.uniform(0.002, 0.05))
        sp = build_setpoint(c, 1000 + k, tm, limits, rate_ff, prev_rates_frd=prev, dt_s=dt)
        ref = ref_build_setpoint(c, 1000 + k, tm, limits, rate_ff, prev_rates_frd=prev, dt_s=dt)
        assert_setpoint_matches(sp, ref)
        n_tilt += sp.tilt_limited
        n_rate += sp.rate_limited
        n_thrust += sp.thrust_limited
        prev = sp.body_rates_frd if k % 17 else np.array([math.nan, 0.0, 0.0])
    assert n_tilt > 0 and n_thrust > 0 and (n_rate > 0 or math.isinf(limits.hold_s))


def test_build_setpoint_still_refuses_a_non_finite_command():
    tm = ThrustModel(0.4, 10.0)
    for att, thrust in (((math.nan, 0, 0), 10.0), ((0, 0, math.inf), 10.0), ((0, 0, 0), math.nan)):
        c = Command(np.zeros(4), np.array(att, float), np.zeros(3), thrust)
        with pytest.raises(ValueError):
            build_setpoint(c, 0, tm)
        with pytest.raises(ValueError):
            ref_build_setpoint(c, 0, tm)


def test_bound_rate_ff_equals_the_numpy_formula():
    rng = np.random.default_rng(3)
    for k in range(2000):
        lim = LIMITS[k % len(LIMITS)]
        w = rng.normal(0.0, 2.0, 3)
        prev = None if k % 3 == 0 else rng.normal(0.0, 1.0, 3)
        tilt = float(rng.uniform(0.0, 0.7))
        dt = float(rng.uniform(0.001, 0.05))
        got, cut = bound_rate_ff(w, tilt, lim, prev, dt)
        ref, ref_cut = ref_bound_rate_ff(w, tilt, lim, prev, dt)
        assert np.array_equal(got, ref) and cut == ref_cut
