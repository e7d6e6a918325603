import math

import numpy as np
import pytest

from mavobs.mavlink import frames as F


@pytest.mark.parametrize("seed", range(10))
def test_model_and_ned_attitudes_describe_the_same_rotation(seed):
    rng = np.random.default_rng(seed)
    roll, pitch, yaw = rng.uniform(-1.2, 1.2, 3)
    phi, theta, psi = F.euler_ned_to_model(roll, pitch, yaw)
    # R_nwu_flu = D R_ned_frd D: compare through rotation matrices built from quaternions
    def rot(q):
        w, x, y, z = q
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])
    d = np.diag([1.0, -1.0, -1.0])
    r_ned = rot(F.quat_from_euler(roll, pitch, yaw))
    r_model = rot(F.quat_from_euler(phi, theta, psi))
    np.testing.assert_allclose(r_model, d @ r_ned @ d, atol=1e-12)
    np.testing.assert_allclose(F.model_euler_from_quat_ned_frd(F.quat_ned_frd_from_model_euler(phi, theta, psi)),
                               [phi, theta, psi], atol=1e-12)


def test_nose_up_in_ned_is_negative_model_pitch_and_north_stays_north():
    assert F.euler_ned_to_model(0, 0.2, 0)[1] == pytest.approx(-0.2)
    np.testing.assert_array_equal(F.vec_ned_to_nwu([1, 2, -3]), [1, -2, 3])


@pytest.mark.parametrize("seed", range(5))
def test_body_rate_euler_rate_roundtrip(seed):
    rng = np.random.default_rng(seed)
    att = rng.uniform(-1, 1, 3)
    rates = rng.normal(size=3)
    pqr = F.model_euler_rates_to_body_rates_frd(att, rates)
    np.testing.assert_allclose(F.body_rates_frd_to_model_euler_rates(att, pqr), rates, atol=1e-12)


def test_wrap_pi():
    assert F.wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
