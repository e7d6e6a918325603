"""Rotor layouts: ArduPilot's QUAD X / "+" tables (AP_MotorsMatrix::setup_quad_matrix), their
torques in the model's FLU frame, the papers' "+" unchanged, round trips, frame selection."""

import math

import numpy as np
import pytest

from mavobs import config
from mavobs.mavlink import frames
from mavobs.mavlink.measurement import inputs_from_servo, servo_vehicle
from mavobs.model import mixing
from mavobs.model.params import FRAMES, load_vehicle

CW, CCW = -1.0, 1.0
#: AP_MotorsMatrix.cpp setup_quad_matrix: motor k -> (arm angle deg, yaw factor), as ArduPilot
#: writes it (FRAME_TYPE 0 PLUS, 1 X, 6 PLUSREV)
ARDUPILOT = {
    "plus_ardupilot": {1: (90, CCW), 2: (-90, CCW), 3: (0, CW), 4: (180, CW)},
    "x": {1: (45, CCW), 2: (-135, CCW), 3: (-45, CW), 4: (135, CW)},
    "plus": {1: (90, CW), 2: (-90, CW), 3: (0, CCW), 4: (180, CCW)},
}
FRAME_TYPE = {"plus_ardupilot": 0, "x": 1, "plus": 6}
LAYOUTS = sorted(ARDUPILOT)


def vehicle(frame, name="ekbf_smc"):
    return load_vehicle(name).replace(frame=frame)


def servo_rotor(k):
    """Model rotor index of ArduPilot motor k (1-based)."""
    return mixing.SERVO_TO_ROTOR[k - 1]


@pytest.mark.parametrize("frame", LAYOUTS)
def test_layout_factors_are_ardupilots_add_motor(frame):
    lay = mixing.LAYOUTS[frame]
    assert lay.frame_type == FRAME_TYPE[frame]
    f = lay.factors()
    for k, (ang, yaw) in ARDUPILOT[frame].items():
        r = servo_rotor(k)
        assert f[0, r] == pytest.approx(math.cos(math.radians(ang + 90)), abs=1e-12)   # roll
        assert f[1, r] == pytest.approx(math.cos(math.radians(ang)), abs=1e-12)        # pitch
        assert f[2, r] == yaw


def test_quad_x_factors_are_plus_minus_0707():
    f = mixing.LAYOUTS["x"].factors()
    np.testing.assert_allclose(np.abs(f[:2]), math.sqrt(0.5), rtol=1e-15)
    # motor 1 front right: roll -0.707 (thrust there rolls left), pitch +0.707, CCW
    r1 = servo_rotor(1)
    assert f[0, r1] < 0 < f[1, r1] and f[2, r1] == CCW
    # motor 2 back left: roll +0.707, pitch -0.707, CCW; 3 front left CW; 4 back right CW
    assert f[0, servo_rotor(2)] > 0 > f[1, servo_rotor(2)] and f[2, servo_rotor(2)] == CCW
    assert f[0, servo_rotor(3)] > 0 and f[1, servo_rotor(3)] > 0 and f[2, servo_rotor(3)] == CW
    assert f[0, servo_rotor(4)] < 0 and f[1, servo_rotor(4)] < 0 and f[2, servo_rotor(4)] == CW


@pytest.mark.parametrize("frame", LAYOUTS)
def test_mixer_is_the_rigid_body_torque_of_each_arm(frame):
    """From first principles in FRD (ArduPilot's frame): rotor at l (cos a, sin a, 0), thrust
    b w^2 along -z (up), the propeller's drag reaction d w^2 along +z (nose right) for a CCW
    propeller (spinning about -z), then into FLU by mavobs.mavlink.frames."""
    p = vehicle(frame)
    b, d, l = p.thrust_coeff_n_s2, p.drag_coeff_n_m_s2, p.arm_m
    m = mixing.mixer_matrix(p)
    for k, (ang, yaw) in ARDUPILOT[frame].items():
        a = math.radians(ang)
        r_frd = l * np.array([math.cos(a), math.sin(a), 0.0])
        f_frd = np.array([0.0, 0.0, -b])                       # per unit w^2, upwards = -z FRD
        # a CCW propeller (seen from above) drags the body clockwise seen from above = +yaw FRD
        tau_frd = np.cross(r_frd, f_frd) + np.array([0.0, 0.0, yaw * d])
        tau_flu = frames.vec_frd_to_flu(tau_frd)
        col = m[:, servo_rotor(k)]
        assert col[0] == pytest.approx(b)
        np.testing.assert_allclose(col[1:], tau_flu, atol=1e-15 * b * l, rtol=1e-12)
        # and the FRD torque has the signs of ArduPilot's roll, pitch and yaw factors
        fr = mixing.LAYOUTS[frame].factors()[:, servo_rotor(k)]
        np.testing.assert_allclose(tau_frd, [l * b * fr[0], l * b * fr[1], d * fr[2]], atol=1e-15)


def test_papers_plus_is_arducopter_plusrev_and_unchanged():
    p = vehicle("plus")
    b, d, l = p.thrust_coeff_n_s2, p.drag_coeff_n_m_s2, p.arm_m
    # paper 2 eq. 7, the explicit matrix (exact, not approximately)
    expect = np.array([[b, b, b, b], [0.0, -l * b, 0.0, l * b], [-l * b, 0.0, l * b, 0.0], [-d, d, -d, d]])
    assert np.array_equal(mixing.mixer_matrix(p), expect)
    w = np.array([180.0, 190.0, 200.0, 170.0])
    assert mixing.rotor_residual(w) == mixing.rotor_residual(w, p) == w[1] + w[3] - w[0] - w[2]
    # the PLUSREV table gives the same matrix
    f = mixing.LAYOUTS["plus"].factors()
    np.testing.assert_allclose(np.array([np.full(4, b), l * b * f[0], -l * b * f[1], -d * f[2]]),
                               expect, rtol=0, atol=1e-20)


def test_ardupilot_spins_mirror_the_papers_yaw():
    w = np.array([181.0, 179.0, 185.0, 176.0])
    plus, ap, x = vehicle("plus"), vehicle("plus_ardupilot"), vehicle("x")
    mp, ma = mixing.mixer_matrix(plus), mixing.mixer_matrix(ap)
    np.testing.assert_array_equal(np.abs(ma[:3]), np.abs(mp[:3]))
    np.testing.assert_allclose(ma[:3], mp[:3], atol=1e-20)
    np.testing.assert_array_equal(ma[3], -mp[3])
    for v in (ap, x):
        assert mixing.rotor_residual(w, v) == pytest.approx(-mixing.rotor_residual(w))
        assert mixing.inputs_from_rotor_speeds(w, v)[4] == pytest.approx(-(w[1] + w[3] - w[0] - w[2]))


@pytest.mark.parametrize("frame", LAYOUTS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wrench_rotor_speeds_wrench_roundtrip(frame, seed):
    rng = np.random.default_rng(seed)
    p = vehicle(frame, ["ekbf_smc", "ireaco2013", "smfo2023"][seed])
    w_true = rng.uniform(0.4, 0.9, 4) * p.rotor_speed_max_rad_s
    u = mixing.inputs_from_rotor_speeds(w_true, p)
    w = mixing.rotor_speeds_from_inputs(u, p)
    np.testing.assert_allclose(w, w_true, rtol=1e-9)
    np.testing.assert_allclose(mixing.inputs_from_rotor_speeds(w, p), u, rtol=1e-9, atol=1e-12)
    # and the other way: a feasible wrench survives
    wrench = u[:4] + rng.normal(0, 1e-3, 4) * np.array([1.0, 0.1, 0.1, 0.01])
    np.testing.assert_allclose(mixing.inputs_from_rotor_speeds(mixing.rotor_speeds_from_inputs(wrench, p), p)[:4],
                               wrench, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("frame", LAYOUTS)
def test_servo_pwm_roundtrip_and_servo1_is_ardupilots_motor1(frame):
    p = vehicle(frame)
    rng = np.random.default_rng(5)
    w = rng.uniform(0.3, 0.9, 4) * p.rotor_speed_max_rad_s
    pwm = mixing.servo_pwm_from_rotor_speeds(w, p, 0.65)
    np.testing.assert_allclose(mixing.rotor_speeds_from_servo_pwm(pwm, p, 0.65), w, rtol=1e-12)
    # servo1 alone above the rest: the torque (FRD) of ArduPilot's motor 1
    pwm = np.array([1600.0, 1500.0, 1500.0, 1500.0])
    class Msg:
        servo1_raw, servo2_raw, servo3_raw, servo4_raw = pwm
    u = inputs_from_servo(Msg, p, 0.65)
    tau_frd = frames.vec_flu_to_frd(u[1:4])
    ang, yaw = ARDUPILOT[frame][1]
    expect = [math.cos(math.radians(ang + 90)), math.cos(math.radians(ang)), yaw]
    for t, e in zip(tau_frd, expect):
        assert (t > 1e-9 and e > 1e-9) or (t < -1e-9 and e < -1e-9) or (abs(t) < 1e-9 and abs(e) < 1e-9)


def test_frame_is_validated_and_loads_from_toml(tmp_path):
    assert set(FRAMES) == set(mixing.LAYOUTS) | {"none"}
    with pytest.raises(config.ConfigError, match="frame 'h': choose one of plus, x"):
        load_vehicle("ekbf_smc").replace(frame="h")
    src = (config.CONFIG_DIR / "vehicles" / "ekbf_smc.toml").read_text()
    f = tmp_path / "xq.toml"
    f.write_text(src + '\nframe = "x"\n')
    v = load_vehicle(str(f))
    assert v.frame == "x" and load_vehicle("ekbf_smc").frame == "plus"
    np.testing.assert_array_equal(v.vector(), load_vehicle("ekbf_smc").vector())   # kernels' layout unchanged
    with pytest.raises(config.ConfigError, match="no rotor layout"):
        mixing.mixer_matrix(v.replace(frame="none"))


def test_no_layout_gives_no_servo_inputs():
    class Msg:
        servo1_raw = servo2_raw = servo3_raw = servo4_raw = 1500
    assert inputs_from_servo(Msg, vehicle("none")) is None
    assert inputs_from_servo(Msg, vehicle("x")) is not None


def test_kernel_mixer_carries_the_matrices():
    for frame in LAYOUTS:
        p = vehicle(frame)
        mx = mixing.kernel_mixer(p)
        assert mx.shape == (mixing.NMIX,)
        assert mx[0] == (0.0 if frame == "plus" else 1.0)
        m = mx[1:17].reshape(4, 4)
        np.testing.assert_array_equal(m, mixing.mixer_matrix(p))
        np.testing.assert_allclose(mx[17:33].reshape(4, 4) @ m, np.eye(4), atol=1e-9)
        np.testing.assert_array_equal(mx[33:37], mixing.rotor_signs(p))


@pytest.mark.parametrize("fc, ft, frame", [(1, 1, "x"), (1.0, 0.0, "plus_ardupilot"), (1, 6, "plus"),
                                           (2, 1, None), (1, 3, None), (None, 1, None)])
def test_frame_from_ardupilot(fc, ft, frame):
    assert mixing.frame_from_ardupilot(fc, ft) == frame


def test_servo_vehicle_picks_the_autopilots_frame_with_one_line():
    v = load_vehicle("ekbf_smc")
    vx, msg = servo_vehicle(v, 1.0, 1.0)
    assert vx.frame == "x" and "QUAD/X" in msg and "'x' layout" in msg and "\n" not in msg
    vk, msg = servo_vehicle(v.replace(frame="x"), None, None)
    assert vk.frame == "x" and "not readable" in msg
    vn, msg = servo_vehicle(v, float("nan"), 1.0)
    assert vn.frame == "plus" and "not readable" in msg
    vh, msg = servo_vehicle(v, 2.0, 1.0)                       # hexa, monitor mode
    assert vh.frame == "none" and "FRAME_CLASS 2" in msg and "input-free" in msg
    vc, msg = servo_vehicle(v, 2.0, 1.0, monitor=False)        # control mode keeps the layout
    assert vc.frame == "plus" and "--inputs command" in msg
