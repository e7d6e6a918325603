"""The hover-throttle refinement tells a disturbance from the hover throttle (issue 10 item 7:
paper 1's 6 N gust read 0.31 -> 0.56 'refined'). A vertical point mass is flown in closed loop
with HoverThrust: the controller asks for hover (U1 = m g, so a_pred = 0), the throttle in use
is ``value``, the true thrust is value / h_true * m g."""

import math

import pytest

from mavobs.companion.hover import HoverThrust

M_KG, G = 0.78, 9.81
W = M_KG * G
DT = 0.02


def fly(h: HoverThrust, h_true: float, seconds: float, force_n=lambda t: 0.0, t0: float = 0.0):
    """Fly ``seconds``; ``force_n(t)`` a downward force. Returns the end time."""
    vz, t = 0.0, t0
    n = int(round(seconds / DT))
    for _ in range(n):
        thrust = h.value / h_true * W
        a = (thrust - W - force_n(t)) / M_KG
        vz += a * DT
        t += DT
        h.update(DT, 0.0, vz)
    return t


def test_a_gust_is_compensated_but_not_taken_for_the_hover_throttle():
    h_true = 0.306
    h = HoverThrust(h_true)
    t = fly(h, h_true, 10.0)
    gust = 6.0
    t_on = t
    t = fly(h, h_true, 8.0, lambda s: gust, t0=t)
    # the throttle in use answers the gust (the altitude loop needs it) ...
    assert h.value == pytest.approx(h_true * (1 + gust / W), rel=0.03)
    # ... while the hover throttle stays where it was, and the gust is read as a force
    assert h.hover == pytest.approx(h_true, rel=0.01)
    assert h.force_n(W) == pytest.approx(gust, rel=0.05)
    assert h.peak_force_ratio * W == pytest.approx(gust, rel=0.1)
    assert t - t_on == pytest.approx(8.0)
    fly(h, h_true, 8.0, t0=t)            # the gust is over
    assert h.value == pytest.approx(h_true, rel=0.02)
    assert abs(h.force_n(W)) < 0.1 * gust
    assert h.hover == pytest.approx(h_true, rel=0.01)


def test_a_wrong_mot_thst_hover_is_learnt_as_the_hover_throttle():
    h_true = 0.306
    h = HoverThrust(h_true * 1.12)       # MOT_THST_HOVER 12 % high
    fly(h, h_true, 120.0)
    assert h.value == pytest.approx(h_true, rel=0.01)
    assert h.hover == pytest.approx(h_true, rel=0.02)
    assert abs(h.force_n(W)) < 0.02 * W


def test_the_hover_throttle_stays_within_its_bounds_of_the_start():
    h_true = 0.306
    h = HoverThrust(h_true)
    # a steady 15 % of the weight from the start, for long: within the learning band, so
    # learnt, but never beyond hover_max_ratio of MOT_THST_HOVER
    fly(h, h_true, 300.0, lambda s: 0.15 * W)
    c = h.config
    assert h.start * c.hover_min_ratio - 1e-12 <= h.hover <= h.start * c.hover_max_ratio + 1e-12
    assert h.value == pytest.approx(h_true * 1.15, rel=0.02)
    assert math.isclose(h.value / h.hover - 1.0, h.force_ratio)
