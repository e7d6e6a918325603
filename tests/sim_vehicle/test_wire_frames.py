"""sim_vehicle's wire-side conversions (sim_vehicle.wire) are written apart from the companion's
mavobs.mavlink.frames (issue 12), so a sign or order error on one side shows up end to end.
Here the two agree on random seeded states, and both agree with scipy's Rotation and with a
finite-difference oracle for the body rates: three derivations, one answer."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mavobs.mavlink import frames
from sim_vehicle import wire

SEEDS = range(8)


def _states(seed, n=50):
    rng = np.random.default_rng(seed)
    att = np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-1.45, 1.45, n),
                           rng.uniform(-math.pi, math.pi, n)])
    return rng, att, rng.normal(scale=2.0, size=(n, 3)), rng.normal(scale=10.0, size=(n, 3))


def _same_angle(a, b):
    return abs(math.remainder(a - b, 2 * math.pi)) < 1e-9


def _same_quat(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.allclose(a, b, atol=1e-9) or np.allclose(a, -b, atol=1e-9)


@pytest.mark.parametrize("seed", SEEDS)
def test_vectors_and_euler_angles_agree_with_the_companions_frames(seed):
    _, att, rates, vec = _states(seed)
    for a, v in zip(att, vec):
        np.testing.assert_allclose(wire.ned_from_nwu(v), frames.vec_nwu_to_ned(v), atol=1e-12)
        np.testing.assert_allclose(wire.nwu_from_ned(v), frames.vec_ned_to_nwu(v), atol=1e-12)
        np.testing.assert_allclose(wire.frd_from_flu(v), frames.vec_flu_to_frd(v), atol=1e-12)
        mine, theirs = wire.euler_ned_from_model(*a), frames.euler_model_to_ned(*a)
        assert all(_same_angle(x, y) for x, y in zip(mine, theirs)), (a, mine, theirs)
        back = wire.model_from_euler_ned(*theirs)
        assert all(_same_angle(x, y) for x, y in zip(back, a)), (a, back)
        ned = frames.euler_model_to_ned(*a)
        assert all(_same_angle(x, y) for x, y in zip(wire.model_from_euler_ned(*ned),
                                                     frames.euler_ned_to_model(*ned)))


@pytest.mark.parametrize("seed", SEEDS)
def test_quaternions_agree_with_frames_and_scipy(seed):
    _, att, _, _ = _states(seed)
    for a in att:
        mine = wire.quat_ned_frd_from_model(*a)
        assert _same_quat(mine, frames.quat_ned_frd_from_model_euler(*a))
        r, p, y = frames.euler_model_to_ned(*a)
        x, yq, z, w = Rotation.from_euler("ZYX", [y, p, r]).as_quat()     # scipy: scalar last
        assert _same_quat(mine, (w, x, yq, z))
        assert _same_quat(wire.quat_from_euler_ned(r, p, y), frames.quat_from_euler(r, p, y))
        back = wire.model_from_quat_ned_frd(mine)
        assert all(_same_angle(u, v) for u, v in zip(back, frames.model_euler_from_quat_ned_frd(mine)))
        assert all(_same_angle(u, v) for u, v in zip(back, a))


@pytest.mark.parametrize("seed", SEEDS)
def test_body_rates_agree_with_frames_and_a_finite_difference_of_the_attitude(seed):
    _, att, rates, _ = _states(seed)
    h = 1e-6
    for a, de in zip(att, rates):
        mine = wire.body_rates_frd_from_model(a, de)
        np.testing.assert_allclose(mine, frames.model_euler_rates_to_body_rates_frd(a, de), atol=1e-9)
        # oracle: R^T dR/dt is the skew matrix of the body rates (FRD from the NED attitude)
        r0 = np.array(wire.matrix_ned_frd_from_model(*a))
        r1 = np.array(wire.matrix_ned_frd_from_model(*(a + h * de)))
        w = r0.T @ (r1 - r0) / h
        np.testing.assert_allclose(mine, (w[2, 1], w[0, 2], w[1, 0]), atol=1e-4 * (1 + np.abs(de).max()))


def test_heading_sign_on_the_wire_is_compass():
    # model psi positive turns left (NWU): 90 deg left of north is west, compass 270 = -90 deg
    assert wire.euler_ned_from_model(0.0, 0.0, math.pi / 2)[2] == pytest.approx(-math.pi / 2)
    # nose up in NED pitch is negative model theta
    assert wire.euler_ned_from_model(0.0, -0.3, 0.0)[1] == pytest.approx(0.3)
    assert wire.ned_from_nwu((1.0, 2.0, 3.0)) == (1.0, -2.0, -3.0)
