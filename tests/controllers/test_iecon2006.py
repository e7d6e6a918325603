"""Paper 3's discrete input-output linearising controller (L1..L4, Ts = 1/14 s) on the
continuous nominal plant with the input held over each sample: the helix is followed; the
gains' poles are the paper's; resampled gains keep the continuous-time poles; the paper's own
Euler attitude inversion shows the period-2 torque oscillation our default removes."""


import numpy as np
import pytest

from mavobs.controllers import load_controller_config, make_controller
from mavobs.controllers.iecon2006 import chain_poles, gains_for_poles, resample
from mavobs.model import dynamics, mixing, state as S
from mavobs.model.integrators import rk4_step
from mavobs.trajectories import make_trajectory

TS = 1 / 14


def sampled_loop(ctrl, traj, duration_s, dt=TS, sub=10):
    """Controller sampled every ``dt``, plant integrated with RK4 in ``sub`` sub-steps."""
    p = ctrl.vehicle
    x = np.zeros(12)
    h = dt / sub
    rows = []
    ctrl.reset()
    for k in range(int(round(duration_s / dt))):
        t = k * dt
        cmd = ctrl.update(t, x, traj.sample(t), dt)
        w = mixing.rotor_speeds_from_inputs(cmd.wrench, p)
        u = np.append(cmd.wrench, mixing.rotor_residual(w))
        for j in range(sub):
            x = rk4_step(dynamics.f, t + j * h, x, h, u, p)
        r = traj.sample(t + dt)
        rows.append(np.r_[t + dt, x[S.POS] - r.pos_m, x[S.PSI] - r.yaw_rad, cmd.wrench])
    return np.array(rows)


def test_paper_gains_place_poles_inside_unit_disc():
    cfg = load_controller_config("iecon2006")
    assert cfg.ts_s == pytest.approx(1 / 14)
    for L in (cfg.L1, cfg.L2, cfg.L3, cfg.L4):
        p = chain_poles(L)
        assert np.abs(p).max() < 0.81
        np.testing.assert_allclose(gains_for_poles(p), L, atol=1e-12)
    np.testing.assert_allclose(resample(cfg.L1, TS, TS), cfg.L1, atol=1e-12)
    # half the step: poles p^(1/2), i.e. the same continuous-time rates
    np.testing.assert_allclose(np.sort(np.abs(chain_poles(resample(cfg.L3, TS, TS / 2)))),
                               np.sort(np.sqrt(np.abs(chain_poles(cfg.L3)))), rtol=1e-9)


@pytest.fixture(scope="module")
def helix_run():
    ctrl = make_controller("iecon2006", "iecon2006")
    return sampled_loop(ctrl, make_trajectory("helix"), 25.0)


def test_follows_paper3s_helix(helix_run):
    r = helix_run
    late = r[r[:, 0] > 5.0]
    assert np.abs(late[:, 1:3]).max() < 0.02     # X, Y within 2 cm of a 20 cm radius helix
    assert np.abs(late[:, 3]).max() < 1e-3       # Z
    assert np.abs(late[:, 4]).max() < 1e-3       # yaw pi/4
    # and the initial 0.2 m X offset (helix starts at X = 0.2) shrinks
    assert abs(r[0, 1]) > 0.15


def test_no_torque_chatter_in_steady_tracking(helix_run):
    late = helix_run[helix_run[:, 0] > 5.0]
    assert np.abs(late[:, 6:9]).max() < 0.01     # N m, smooth steady helix


def test_paper_euler_inversion_chatters_on_the_continuous_plant(tmp_path):
    f = tmp_path / "euler.toml"
    f.write_text('controller = "iecon2006"\nattitude_prediction = "euler"\n')
    r = sampled_loop(make_controller("iecon2006", "iecon2006", f), make_trajectory("helix"), 10.0)
    tx = r[r[:, 0] > 5.0, 6]
    flips = np.mean(np.sign(tx[1:]) != np.sign(tx[:-1]))
    assert flips > 0.8 and np.abs(tx).max() > 0.1   # period-2 sign alternation, large


def test_faster_sampling_with_resampled_gains_also_tracks():
    ctrl = make_controller("iecon2006", "iecon2006")
    r = sampled_loop(ctrl, make_trajectory("helix"), 12.0, dt=TS / 4, sub=3)
    late = r[r[:, 0] > 6.0]
    assert np.abs(late[:, 1:4]).max() < 0.02


def test_angular_acceleration_bound(tmp_path):
    f = tmp_path / "bounded.toml"
    f.write_text('controller = "iecon2006"\nmax_ang_acc_rad_s2 = 5.0\n')
    ctrl = make_controller("iecon2006", "iecon2006", f)
    x = np.zeros(12)
    x[S.PHI], x[S.THETA] = 0.3, -0.2          # far from the level target: big ask
    cmd = ctrl.update(0.0, x, make_trajectory("hold:0,0,0,60").sample(0.0), TS)
    ix, iy, iz = ctrl.vehicle.inertia_kg_m2
    assert abs(cmd.wrench[1]) == pytest.approx(ix * 5.0, rel=1e-6)
    assert abs(cmd.wrench[2]) == pytest.approx(iy * 5.0, rel=1e-6)
    assert abs(cmd.wrench[3]) <= iz * 5.0 * (1 + 1e-6)
    free = make_controller("iecon2006", "iecon2006").update(
        0.0, x, make_trajectory("hold:0,0,0,60").sample(0.0), TS)
    assert abs(free.wrench[1]) > 3 * ix * 5.0


def test_previewed_reference_is_the_taylor_form_on_a_quartic_and_the_samples_on_a_helix():
    """update() expands the present sample to k + 4 (exact for a polynomial of degree <= 4);
    update_previewed() takes the samples themselves (eq. 7): equal on a quartic, apart by the
    expansion's remainder on the helix."""
    from mavobs.controllers.base import Reference

    ctrl = make_controller("iecon2006", "iecon2006")
    c = np.array([0.3, -0.2, 0.1])              # pos(t) = c t^4 / 24 + 1 (snap constant)

    def quartic(t):
        return Reference(pos_m=c * t**4 / 24 + 1, vel_m_s=c * t**3 / 6, acc_m_s2=c * t**2 / 2,
                         jerk_m_s3=c * t, snap_m_s4=c.copy(), yaw_rad=0.1 + 0.05 * t,
                         yaw_rate_rad_s=0.05, yaw_acc_rad_s2=0.0)

    x = np.zeros(12)
    x[S.POS] = [1.05, 0.98, 1.02]
    t = 0.7
    a = ctrl.update(t, x, quartic(t), TS)
    ctrl.reset()
    b = ctrl.update_previewed(t, x, [quartic(t + i * TS) for i in range(5)], TS)
    np.testing.assert_allclose(a.wrench, b.wrench, rtol=1e-9, atol=1e-9)
    helix = make_trajectory("helix")
    ctrl.reset()
    a = ctrl.update(t, x, helix.sample(t), TS)
    ctrl.reset()
    b = ctrl.update_previewed(t, x, [helix.sample(t + i * TS) for i in range(5)], TS)
    assert 0 < np.abs(a.wrench - b.wrench).max() < 1e-2
    with pytest.raises(ValueError, match="k..k\\+4"):
        ctrl.update_previewed(t, x, [helix.sample(t)], TS)
