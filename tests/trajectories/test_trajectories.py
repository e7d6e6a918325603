"""Trajectories: analytic derivatives against finite differences, the helix of paper 3, the
minimum-jerk profile's boundary conditions, waypoint missions and the spec parser's errors."""

import math

import numpy as np
import pytest

from mavobs.config import ConfigError
from mavobs.trajectories import (Helix, Hold, PointToPoint, Waypoints, load_mission,
                                 make_trajectory, min_jerk)

H = 1e-4


def _vec(ref, k):
    return [ref.pos_m, ref.vel_m_s, ref.acc_m_s2, ref.jerk_m_s3, ref.snap_m_s4][k]


def _check_derivatives(traj, times, rtol=2e-5, atol=2e-6):
    """Each derivative equals the central difference of the one below it."""
    for t in times:
        lo, hi = traj.sample(t - H), traj.sample(t + H)
        mid = traj.sample(t)
        for k in range(4):
            fd = (_vec(hi, k) - _vec(lo, k)) / (2 * H)
            scale = 1.0 + np.abs(_vec(mid, k + 1)).max()
            np.testing.assert_allclose(_vec(mid, k + 1), fd, rtol=rtol, atol=atol * scale * 1e3
                                       if k == 3 else atol * scale)
        np.testing.assert_allclose(mid.yaw_rate_rad_s, (hi.yaw_rad - lo.yaw_rad) / (2 * H),
                                   atol=1e-6)
        np.testing.assert_allclose(mid.yaw_acc_rad_s2,
                                   (hi.yaw_rate_rad_s - lo.yaw_rate_rad_s) / (2 * H), atol=1e-5)


def test_helix_is_paper3s_samples():
    h = Helix()
    for k in (0, 1, 7, 50, 140):
        r = h.sample(k / 14.0)
        np.testing.assert_allclose(r.pos_m, [0.2 * math.cos(0.12 * k), 0.2 * math.sin(0.12 * k),
                                             0.01 * k - 0.1], atol=1e-12)
        assert r.yaw_rad == pytest.approx(math.pi / 4)


def test_helix_derivatives_match_finite_differences():
    _check_derivatives(Helix(radius_m=0.5, rad_per_sample=0.2), [0.3, 2.0, 7.7])


def test_point_to_point_derivatives_and_rest_at_both_ends():
    tr = PointToPoint((0, 0, 0), (1.0, -2.0, 3.0), 4.0, t0_s=1.0, start_yaw_rad=0.1,
                      end_yaw_rad=1.2)
    _check_derivatives(tr, [1.3, 2.5, 3.0, 4.6])
    for t in (0.0, 1.0, 5.0, 9.0):
        r = tr.sample(t)
        np.testing.assert_allclose(r.vel_m_s, 0, atol=1e-12)
        np.testing.assert_allclose(r.acc_m_s2, 0, atol=1e-12)
    np.testing.assert_allclose(tr.sample(5.0).pos_m, [1, -2, 3], atol=1e-12)
    assert tr.sample(5.0).yaw_rad == pytest.approx(1.2)


def test_min_jerk_peak_speed_is_15_over_8():
    taus = np.linspace(0, 1, 2001)
    assert max(min_jerk(t)[1] for t in taus) == pytest.approx(15 / 8, rel=1e-6)


def test_yaw_turns_the_short_way():
    tr = PointToPoint((0, 0, 0), (0, 0, 0), 1.0, start_yaw_rad=math.radians(170),
                      end_yaw_rad=math.radians(-170))
    assert tr.sample(0.5).yaw_rad == pytest.approx(math.radians(180), abs=1e-9)


def test_waypoints_visit_each_point_with_holds_and_smooth_derivatives():
    m = load_mission("square")
    tr = Waypoints(m)
    seen = []
    for seg in tr._segments:
        seen.append(tr.sample(seg.end_s + 0.5 * 0.999).pos_m)  # inside each hold
    np.testing.assert_allclose(seen, [w.pos_m for w in m.waypoints], atol=1e-9)
    _check_derivatives(tr, np.linspace(0.3, tr.duration_s - 0.3, 13))
    # peak speed respects the mission's limit
    speeds = [np.linalg.norm(tr.sample(t).vel_m_s) for t in np.linspace(0, tr.duration_s, 3001)]
    assert max(speeds) <= m.max_speed_m_s + 1e-9


def test_hold_spec_and_default_start():
    assert isinstance(make_trajectory("hold"), Hold)
    np.testing.assert_allclose(make_trajectory("hold", start_m=(1, 2, 3)).sample(5).pos_m, [1, 2, 3])
    r = make_trajectory("hold:0,0,5").sample(3.0)
    np.testing.assert_allclose(r.pos_m, [0, 0, 5])
    assert make_trajectory("hold:1,2,3,90").sample(0).yaw_rad == pytest.approx(math.pi / 2)


def test_specs_parse():
    assert isinstance(make_trajectory("helix"), Helix)
    assert make_trajectory("helix:radius_m=0.5,yaw_deg=0").radius_m == 0.5
    assert isinstance(make_trajectory("waypoints:square"), Waypoints)
    p = make_trajectory("p2p:1,0,2,3")
    np.testing.assert_allclose(p.sample(3.0).pos_m, [1, 0, 2])


@pytest.mark.parametrize("spec", [
    "", "circle", "hold:1,2", "hold:a,b,c", "hold:1,2,nan", "p2p", "p2p:1,2,3,-1",
    "helix:radius=1", "helix:radius_m=x", "waypoints:", "waypoints:no_such_mission",
    "waypoints:/no/such/file.toml",
])
def test_bad_specs_are_config_errors(spec):
    with pytest.raises(ConfigError):
        make_trajectory(spec)


def test_bad_mission_file_is_config_error(tmp_path):
    f = tmp_path / "m.toml"
    f.write_text("max_speed_m_s = 1.0\nwaypoints = []\n")
    with pytest.raises(ConfigError):
        make_trajectory(f"waypoints:{f}")
    f.write_text("[[waypoints]]\npos_m = [0, 0, 1]\nspeed = 3\n")
    with pytest.raises(ConfigError, match="unknown key 'speed'"):
        make_trajectory(f"waypoints:{f}")


def test_non_finite_time_is_refused():
    with pytest.raises(ValueError):
        Helix().sample(float("nan"))



def test_waypoints_fly_from_the_start_position_to_their_first_waypoint_first():
    a = make_trajectory("waypoints:square")
    np.testing.assert_allclose(a.sample(0.0).pos_m, load_mission("square").waypoints[0].pos_m)
    b = make_trajectory("waypoints:square", start_m=(5.0, -1.0, 0.5), start_yaw_rad=0.3)
    np.testing.assert_allclose(b.sample(0.0).pos_m, (5.0, -1.0, 0.5))   # no step at the start
    assert b.sample(0.0).yaw_rad == pytest.approx(0.3)
    assert b.duration_s > a.duration_s                                  # the leg to waypoint 1
    np.testing.assert_allclose(b.sample(b.duration_s).pos_m, a.sample(a.duration_s).pos_m)


def test_bad_start_position_is_config_error():
    with pytest.raises(ConfigError):
        make_trajectory("hold", start_m=(0.0, float("nan"), 1.0))
