"""Link-fault injection: rates match their probabilities (seeded), delays and blackouts hold."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavobs.errors import UserError
from sim_vehicle.link_faults import FaultInjector, FaultSpec


def _packets(n):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return [mavlink.MAVLink_attitude_message(i, 0, 0, 0, 0, 0, 0).pack(mav) for i in range(n)]


def _run(spec, n=4000, seed=3, step_us=4000):
    inj = FaultInjector(spec, seed=seed)
    got = []
    for i, pkt in enumerate(_packets(n)):
        inj.send(i * step_us, pkt)
        got += inj.due(i * step_us)
    got += inj.flush(10**12)
    return inj, got


def test_no_faults_is_transparent():
    inj, got = _run(FaultSpec(), n=100)
    assert got == _packets(100)
    assert not FaultSpec().active


def test_loss_rate_is_close_to_its_probability():
    inj, got = _run(FaultSpec(loss=0.2))
    assert len(got) / 4000 == pytest.approx(0.8, abs=0.03)
    assert inj.counters.lost + len(got) == 4000


def test_corruption_breaks_the_crc():
    inj, got = _run(FaultSpec(corrupt=1.0), n=200)
    rx = mavlink.MAVLink(None)
    passed = []
    for pkt in got:
        try:
            passed.append(rx.decode(bytearray(pkt)).get_type())
        except Exception:
            pass
    # a flipped bit either fails the CRC or turns the message id into one without a known
    # CRC_EXTRA (pymavlink yields UNKNOWN_n, which receivers drop); never a valid ATTITUDE
    assert all(t.startswith("UNKNOWN_") for t in passed), passed
    assert len(passed) < 60
    assert inj.counters.corrupted == 200


def test_jitter_reorders_and_delays_within_bounds():
    spec = FaultSpec(delay_ms=10, jitter_ms=50)
    inj = FaultInjector(spec, seed=1)
    pkts = _packets(500)
    for i, pkt in enumerate(pkts):
        inj.send(i * 1000, pkt)
    assert inj.due(9_999) == []  # nothing arrives before the fixed 10 ms delay
    delivered = inj.due(10**9)
    assert sorted(delivered) == sorted(pkts)
    assert delivered != pkts  # jitter of 50 ms at 1 kHz must reorder


def test_duplicates_and_swaps_are_counted():
    inj, got = _run(FaultSpec(duplicate=0.1, reorder=0.1))
    assert len(got) == 4000 + inj.counters.duplicated
    assert inj.counters.reordered > 0
    assert got != sorted(got, key=_packets(4000).index)


def test_blackout_drops_everything_in_its_window():
    inj, got = _run(FaultSpec(blackout=((4.0, 5.0),)), n=4000, step_us=4000)  # 16 s of link time
    assert inj.counters.blacked_out == pytest.approx(5.0 / 0.004, abs=2)


def test_seed_makes_it_deterministic():
    _, a = _run(FaultSpec(loss=0.3, jitter_ms=20), seed=7)
    _, b = _run(FaultSpec(loss=0.3, jitter_ms=20), seed=7)
    _, c = _run(FaultSpec(loss=0.3, jitter_ms=20), seed=8)
    assert a == b and a != c


@pytest.mark.parametrize("kw", [dict(loss=1.5), dict(loss=-0.1), dict(jitter_ms=-1), dict(blackout=((1.0, 0.0),))])
def test_bad_specs_are_one_clear_error(kw):
    with pytest.raises(UserError):
        FaultSpec(**kw)


@pytest.mark.parametrize("spec", ["5", "a:b", "1:-2", "nan:3"])
def test_bad_blackout_strings(spec):
    with pytest.raises(UserError, match="--blackout"):
        FaultSpec.parse_blackout(spec)
