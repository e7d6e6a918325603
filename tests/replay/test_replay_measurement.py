"""The measurement-path changes replay needed for real logs (mavobs.mavlink.measurement):
altitude datum changes, the 'auto' density rule, yaw unwrapping. Messages built and decoded by
pymavlink."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.mavlink.measurement import DATUM_JUMP_M, MeasurementBuilder
from mavobs.model import state as S


def _wire(msg, src=1):
    buf = msg.pack(mavlink.MAVLink(None, srcSystem=src, srcComponent=1))
    return mavlink.MAVLink(None).decode(bytearray(buf))


def att(t_ms, yaw=0.0):
    return _wire(mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0))


def gpi(t_ms, alt_mm, lat=-353623300, vz_cm_s=0):
    return _wire(mavlink.MAVLink_global_position_int_message(
        t_ms, lat, 1491657500, alt_mm, alt_mm, 0, 0, vz_cm_s, 0))


def lpn(t_ms, x=0.0):
    return _wire(mavlink.MAVLink_local_position_ned_message(t_ms, x, 0.0, 0.0, 0.0, 0.0, 0.0))


def test_an_altitude_datum_change_keeps_the_position_continuous():
    """ArduPilot reports relative altitude as alt until the EKF origin is set, then AMSL (the
    2015 fixture: 1.78 m -> 589.75 m between two fixes 0.4 s apart)."""
    b = MeasurementBuilder(sysid=1, position_source="global")
    b.feed(gpi(1000, 1780))
    z0 = b.feed(att(1010)).values[S.Z]
    b.feed(gpi(1400, 589_750))
    z1 = b.feed(att(1410)).values[S.Z]
    assert abs(z1 - z0) < 0.1 and b.stats.datum_jumps == 1
    b.feed(gpi(1800, 589_750 + 3000))         # a real 3 m climb in 0.4 s is kept
    assert abs(b.feed(att(1810)).values[S.Z] - (z1 + 3.0)) < 1e-6
    assert b.stats.datum_jumps == 1


def test_a_fast_climb_explained_by_vz_is_not_a_datum_change():
    b = MeasurementBuilder(sysid=1, position_source="global")
    b.feed(gpi(0, 0))
    # 60 m in 2 s at a reported 30 m/s climb (vz is down-positive, cm/s)
    b.feed(gpi(2000, 60_000, vz_cm_s=-3000))
    assert b.stats.datum_jumps == 0 and DATUM_JUMP_M < 60
    assert abs(b.feed(att(2010)).values[S.Z] - 60.0) < 1e-6


def test_auto_prefers_global_position_once_it_is_clearly_denser():
    """2015 fixture: LOCAL_POSITION_NED at 1.5 Hz, GLOBAL_POSITION_INT at 3.5 Hz; interleaving
    the two frames gave position steps of metres at each switch."""
    b = MeasurementBuilder(sysid=1)
    srcs = []
    for k in range(60):
        t = 1000 + 100 * k
        b.feed(gpi(t, 0))
        if k % 3 == 0:
            b.feed(lpn(t + 1, x=5.0))
        srcs.append(b.feed(att(t + 2)).position_source)
    assert srcs[-1] == "global" and srcs[-30:].count("local") == 0
    assert b.stats.source_switches <= 2


def test_equal_rates_keep_local_position():
    b = MeasurementBuilder(sysid=1)
    for k in range(40):
        t = 1000 + 100 * k
        b.feed(lpn(t))
        b.feed(gpi(t + 1, 0))
        m = b.feed(att(t + 2))
    assert m.position_source == "local"


def test_unwrap_yaw_keeps_psi_continuous():
    yaws = np.linspace(3.0, 3.4, 9)                       # crosses +pi (ATTITUDE wraps it)
    wrapped = [math.atan2(math.sin(y), math.cos(y)) for y in yaws]
    plain = MeasurementBuilder(sysid=1)
    unwrapped = MeasurementBuilder(sysid=1, unwrap_yaw=True)
    p, u = [], []
    for k, y in enumerate(wrapped):
        p.append(plain.feed(att(100 + 10 * k, y)).values[S.PSI])
        u.append(unwrapped.feed(att(100 + 10 * k, y)).values[S.PSI])
    assert np.max(np.abs(np.diff(p))) > 6                 # default unchanged: wrapped
    np.testing.assert_allclose(np.diff(u), -np.diff(yaws), atol=1e-6)   # model psi = -yaw


def _climb(builder, vz_sign):
    """A 1 m/s climb for 10 s with vz reported with ``vz_sign`` (+1: the spec's positive down)."""
    for k in range(50):
        t = 1000 + 200 * k
        builder.feed(gpi(t, 200 * k, vz_cm_s=vz_sign * -100))
        m = builder.feed(att(t + 1))
    return m


def test_global_vz_following_the_spec_is_kept():
    b = MeasurementBuilder(sysid=1, position_source="global")
    m = _climb(b, +1)
    assert not b.stats.global_vz_flipped
    assert abs(m.values[S.VZ] - 1.0) < 1e-9          # NWU: up is positive


def test_global_vz_sent_positive_up_is_detected_and_flipped():
    """Both real fixtures (ArduCopter 3.2, 3.3) report vz > 0 while climbing."""
    b = MeasurementBuilder(sysid=1, position_source="global")
    m = _climb(b, -1)
    assert b.stats.global_vz_flipped
    assert abs(m.values[S.VZ] - 1.0) < 1e-9


def test_a_fallback_to_global_position_keeps_the_local_frame():
    """LOCAL_POSITION_NED (EKF origin) and GLOBAL_POSITION_INT (about the first fix) differ by
    a fixed offset; when local goes stale the fallback must not step by that offset."""
    b = MeasurementBuilder(sysid=1)
    for k in range(20):
        t = 1000 + 100 * k
        b.feed(gpi(t, 0))                       # the first fix is the global origin: x = 0
        b.feed(lpn(t + 20, x=5.0))              # local frame: the vehicle is 5 m north
        m = b.feed(att(t + 30))
    assert m.position_source == "local" and abs(m.values[S.X] - 5.0) < 1e-6
    for k in range(20, 40):                     # local stops, global goes on
        t = 1000 + 100 * k
        b.feed(gpi(t, 0))
        m = b.feed(att(t + 30))
    assert m.position_source == "global"
    assert abs(m.values[S.X] - 5.0) < 1e-3 and b.stats.aligned_fallbacks > 0


def _climb_start(builder, vz_sign, local=False):
    """Hover for 2 s, then a climb accelerating at 1 m/s^2, fixes at 5 Hz; vz reported with
    ``vz_sign`` (+1: the spec's positive down); optionally a LOCAL_POSITION_NED (NED) after
    each fix. Returns (true climb rate, reported NWU vz) of every fix after the first."""
    out, alt, v = [], 0.0, 0.0
    for k in range(25):
        t = 1000 + 200 * k
        if k >= 10:
            v += 0.2
            alt += v * 0.2
        builder.feed(gpi(t, int(alt * 1000), vz_cm_s=int(round(vz_sign * -v * 100))))
        if local:
            builder.feed(_wire(mavlink.MAVLink_local_position_ned_message(
                t + 20, 0.0, 0.0, -alt, 0.0, 0.0, -v)))
        m = builder.feed(att(t + 30))
        if k:
            out.append((v, m.values[S.VZ]))
    return out


def test_the_first_seconds_of_a_climb_get_the_right_vz_sign():
    """SITL fixture, 71.3-72.3 s: vz sent positive up gave a reference of -0.4..-1.5 m/s while
    climbing at that rate, until five clear votes latched the flip. The altitude change over
    the last second decides the sign meanwhile (once it exceeds 5 cm: from the second climbing
    fix here), and a LOCAL_POSITION_NED votes."""
    for local in (False, True):
        b = MeasurementBuilder(sysid=1, position_source="global")
        for v, vz in _climb_start(b, -1, local=local):
            if v > 0.3:
                assert vz == pytest.approx(v, abs=1e-9), (local, v, vz)
        assert b.stats.global_vz_flipped                 # and the vote latches it


def test_a_climb_following_the_spec_keeps_the_spec_sign():
    for local in (False, True):
        b = MeasurementBuilder(sysid=1, position_source="global")
        for v, vz in _climb_start(b, +1, local=local):
            assert vz == pytest.approx(v, abs=1e-9)
        assert not b.stats.global_vz_flipped


def test_local_taking_over_at_start_up_is_not_a_switch():
    """A clean sim log: GLOBAL_POSITION_INT arrives before the first LOCAL_POSITION_NED, which
    then takes over at once; that was reported as 'position source switched 1 times'."""
    b = MeasurementBuilder(sysid=1)
    b.feed(gpi(1000, 0))
    assert b.feed(att(1010)).position_source == "global"
    for k in range(1, 30):
        t = 1000 + 100 * k
        b.feed(lpn(t))
        b.feed(gpi(t + 1, 0))
        m = b.feed(att(t + 2))
    assert m.position_source == "local" and b.stats.source_switches == 0
    for k in range(30, 50):                   # local stops: a genuine switch to global
        t = 1000 + 100 * k
        b.feed(gpi(t + 1, 0))
        m = b.feed(att(t + 2))
    assert m.position_source == "global" and b.stats.source_switches == 1
