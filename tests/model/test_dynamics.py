"""The plant against the papers: hover equilibrium, free fall, gyroscopic coupling sign,
drag opposing velocity, rotor mixing, analytic Jacobians, compiled kernels."""

import numpy as np
import pytest

from mavobs import config
from mavobs.model import dynamics, kernels, mixing, state as S
from mavobs.model.integrators import rk4_step
from mavobs.model.params import load_vehicle

VEHICLES = config.available("vehicles")


def test_all_four_papers_ship_a_vehicle():
    assert {"ireaco2013", "ekbf_smc", "iecon2006", "smfo2023"} <= set(VEHICLES)


@pytest.mark.parametrize("name", VEHICLES)
def test_hover_is_an_equilibrium(name):
    p = load_vehicle(name)
    x = S.hover_state((1.0, -2.0, 5.0), yaw_rad=0.7)
    xd = dynamics.f(0.0, x, dynamics.hover_input(p), p)
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", VEHICLES)
def test_free_fall_accelerates_at_g_downwards(name):
    p = load_vehicle(name)
    vacuum = p.replace(drag_area_m2=0.0, trans_drag_n_s_m=(0.0, 0.0, 0.0))
    u = np.zeros(S.N_INPUT)
    x = xv = S.hover_state((0, 0, 100.0))
    for _ in range(100):
        x = rk4_step(dynamics.f, 0.0, x, 0.01, u, p)
        xv = rk4_step(dynamics.f, 0.0, xv, 0.01, u, vacuum)
    assert xv[S.Z] == pytest.approx(100.0 - 0.5 * p.g_m_s2, abs=1e-9)
    assert xv[S.VZ] == pytest.approx(-p.g_m_s2, abs=1e-9)
    # drag only slows the fall
    assert xv[S.Z] <= x[S.Z] < 100.0


def test_gyroscopic_coupling_sign_follows_paper_1():
    # paper 1 eq. 13: ddphi has +Jr/Ix dtheta Om, ddtheta has -Jr/Iy dphi Om
    p = load_vehicle("ireaco2013")
    x = S.zero_state()
    x[S.DTHETA] = 1.0
    x[S.DPHI] = 1.0
    u = np.zeros(S.N_INPUT)
    u[S.U_OMEGA_R] = 100.0
    xd_with = dynamics.f(0, x, u, p)
    u[S.U_OMEGA_R] = 0.0
    xd_without = dynamics.f(0, x, u, p)
    d_phi = xd_with[S.DPHI] - xd_without[S.DPHI]
    d_theta = xd_with[S.DTHETA] - xd_without[S.DTHETA]
    assert d_phi == pytest.approx(p.rotor_inertia_kg_m2 * 100.0 / p.ixx)
    assert d_theta == pytest.approx(-p.rotor_inertia_kg_m2 * 100.0 / p.iyy)


@pytest.mark.parametrize("name", ["ireaco2013", "ekbf_smc"])
def test_drag_opposes_velocity(name):
    p = load_vehicle(name)
    u = dynamics.hover_input(p)
    for axis in (S.VX, S.VY, S.VZ):
        for sign in (-1.0, 1.0):
            x = S.zero_state()
            x[axis] = 3.0 * sign
            acc = dynamics.f(0, x, u, p)[axis]
            assert acc * sign < 0, (axis, sign, acc)


def test_rotor_mixing_matches_paper_2():
    p = load_vehicle("ekbf_smc")
    b, d, l = p.thrust_coeff_n_s2, p.drag_coeff_n_m_s2, p.arm_m
    w = np.array([180.0, 190.0, 200.0, 170.0])
    u = mixing.inputs_from_rotor_speeds(w, p)
    w1, w2, w3, w4 = w**2
    assert u[0] == pytest.approx(b * (w1 + w2 + w3 + w4))
    assert u[1] == pytest.approx(l * b * (w4 - w2))
    assert u[2] == pytest.approx(l * b * (w3 - w1))
    assert u[3] == pytest.approx(d * (w2 - w1 + w4 - w3))
    assert u[4] == pytest.approx(190 + 170 - 180 - 200)
    np.testing.assert_allclose(mixing.rotor_speeds_from_inputs(u, p), w, rtol=1e-12)


@pytest.mark.parametrize("name", VEHICLES)
def test_rotor_mixing_roundtrip_and_saturation(name):
    p = load_vehicle(name)
    w = mixing.rotor_speeds_from_inputs(dynamics.hover_input(p), p)
    np.testing.assert_allclose(w, p.hover_rotor_speed_rad_s)
    big = mixing.rotor_speeds_from_inputs(np.array([1e6, 0, 0, 0]), p)
    np.testing.assert_allclose(big, p.rotor_speed_max_rad_s)


def test_motor_lag_is_first_order():
    w = mixing.motor_lag_step(np.zeros(4), np.full(4, 100.0), 0.02, 0.02)
    np.testing.assert_allclose(w, 100.0 * (1 - np.exp(-1)))


def test_positive_roll_accelerates_west_negative_y_and_positive_pitch_forward():
    p = load_vehicle("ekbf_smc")
    u = dynamics.hover_input(p)
    x = S.zero_state()
    x[S.PHI] = 0.1
    assert dynamics.f(0, x, u, p)[S.VY] < 0
    x = S.zero_state()
    x[S.THETA] = 0.1
    assert dynamics.f(0, x, u, p)[S.VX] > 0


@pytest.mark.parametrize("seed", range(5))
def test_jacobians_match_finite_differences(seed):
    rng = np.random.default_rng(seed)
    p = load_vehicle("ekbf_smc")
    x = rng.normal(size=12)
    u = np.array([7.0, 0.1, -0.2, 0.01, 30.0]) + rng.normal(size=5) * 0.1
    eps = 1e-6
    jx = np.array([(dynamics.f(0, x + eps * e, u, p) - dynamics.f(0, x - eps * e, u, p)) / (2 * eps)
                   for e in np.eye(12)]).T
    ju = np.array([(dynamics.f(0, x, u + eps * e, p) - dynamics.f(0, x, u - eps * e, p)) / (2 * eps)
                   for e in np.eye(5)]).T
    np.testing.assert_allclose(dynamics.jacobian_x(0, x, u, p), jx, atol=1e-6)
    np.testing.assert_allclose(dynamics.jacobian_u(0, x, u, p), ju, atol=1e-6)


def test_compiled_kernels_equal_reference():
    rng = np.random.default_rng(1)
    p = load_vehicle("ireaco2013")
    pv = p.vector()
    x = rng.normal(size=12)
    u = rng.normal(size=5)
    dist = rng.normal(size=6)
    out = np.empty(12)
    kernels.deriv_into(x, u, pv, dist, out)
    np.testing.assert_array_equal(out, dynamics.f(0, x, u, p, dist))
    k = [np.empty(12) for _ in range(5)]
    got = kernels.rk4_into(x, u, pv, dist, 0.002, *k, np.empty(12))
    want = rk4_step(lambda t, xx: dynamics.f(t, xx, u, p, dist), 0.0, x, 0.002)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)


def test_state_layout_paper_orders_roundtrip():
    x = np.arange(12.0)
    for paper in S.PAPER_ORDERS:
        np.testing.assert_array_equal(S.from_paper(S.to_paper(x, paper), paper), x)
    # paper 1's first two entries are phi, dphi
    assert list(S.to_paper(x, "ireaco2013")[:2]) == [S.PHI, S.DPHI]
    assert list(S.to_paper(x, "ekbf_smc")[:2]) == [S.X, S.VX]


def test_unknown_vehicle_is_one_clear_error():
    with pytest.raises(config.ConfigError, match="unknown vehicle 'nope': choose one of .*ekbf_smc"):
        load_vehicle("nope")


def test_vehicle_file_with_unknown_key_is_rejected(tmp_path):
    src = (config.CONFIG_DIR / "vehicles" / "ekbf_smc.toml").read_text()
    f = tmp_path / "v.toml"
    f.write_text(src + "\nmass_lb = 3\n")
    with pytest.raises(config.ConfigError, match="unknown key 'mass_lb'"):
        load_vehicle(f)
    f.write_text(src.replace("mass_kg = 0.723", "mass_kg = -1"))
    with pytest.raises(config.ConfigError, match="mass_kg must be > 0"):
        load_vehicle(f)


@pytest.mark.parametrize("expo", [0.0, 0.65, 1.0])
def test_servo_pwm_roundtrip_through_the_thrust_curve(expo):
    p = load_vehicle("ekbf_smc")
    w = np.array([100.0, 180.0, 250.0, 320.0])
    pwm = mixing.servo_pwm_from_rotor_speeds(w, p, expo)
    np.testing.assert_allclose(mixing.rotor_speeds_from_servo_pwm(pwm, p, expo), w, rtol=1e-12)
    # servo1 is ArduCopter's motor 1 (right) = the papers' rotor 2
    assert pwm[0] == pytest.approx(mixing.servo_pwm_from_rotor_speeds(np.full(4, 180.0), p, expo)[0])


def test_thrust_curve_extremes():
    a = np.linspace(0, 1, 11)
    np.testing.assert_allclose(mixing.thrust_fraction_from_actuator(a, 0.0), a)
    np.testing.assert_allclose(mixing.thrust_fraction_from_actuator(a, 1.0), a * a)
    np.testing.assert_allclose(mixing.actuator_from_thrust_fraction(mixing.thrust_fraction_from_actuator(a, 0.65), 0.65), a, atol=1e-12)
