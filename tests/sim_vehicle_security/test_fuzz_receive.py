"""Property-based fuzzing of sim_vehicle's byte-level receive path (``UdpLink.feed`` then the
dispatcher ``Simulator.handle``), in process, on a vehicle flying in GUIDED.

Inputs: random bytes; valid-CRC messages with hostile fields (NaN / inf quaternions, thrust
5.0 or -3, huge rates, wrong target ids, any command / mode / parameter write); valid-CRC
frames of every known message id with zero-length and maximum-length (255 byte) payloads;
concatenated and truncated streams of valid packets. Outcome asserted for each example: no
exception escapes, no handler hits its last-resort catch (``handler_error``), the plant's
state, rotor speeds and every kernel array stay finite after 50 ms of physics, and the link
keeps answering (a PARAM_REQUEST_READ gets its PARAM_VALUE)."""

from __future__ import annotations

import math
import os
import struct

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.generator.mavcrc import x25crc

from sv_inproc import InProcSim

# MAVOBS_FUZZ_EXAMPLES=5000 for a longer, randomised campaign (default: 150, derandomised)
_N = int(os.environ.get("MAVOBS_FUZZ_EXAMPLES", "0"))
SETTINGS = settings(max_examples=_N or 150, deadline=None, derandomize=not _N,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

_SIM = {}


def flying(slot: str = "fuzz") -> InProcSim:
    """A flying vehicle shared by the examples of the fuzz tests (state carries over between
    examples, which widens what is explored). When an example left it landed, disarmed or in
    another mode (or with fuzzed parameters it cannot climb with), a fresh one is flown."""
    s = _SIM.get(slot)
    if s is not None and s.sim.ap.armed and s.sim.ap.mode == 4 and s.sim.plant.x[2] > 1.0:
        return s
    if s is not None:
        _TOTALS.update({k: _TOTALS.get(k, 0) + v for k, v in s.sim.stats.items()})
        s.close()
    s = _SIM[slot] = InProcSim()
    s.fly()
    return s


_TOTALS: dict = {}


def check(s: InProcSim) -> None:
    s.step(50)
    assert s.finite(), s.sim.plant.x
    assert s.sim.stats.get("handler_error", 0) == 0, s.sim.stats
    n = len(s.sent)
    s.send(mavlink.MAVLink_param_request_read_message(1, 1, b"GUID_TIMEOUT", -1))
    assert any(b"GUID_TIMEOUT" in b for b in s.sent[n:]), "the link stopped answering"


floats = st.floats(allow_nan=True, allow_infinity=True, width=32)
hostile = st.one_of(floats, st.sampled_from([0.0, 5.0, -3.0, 1e30, -1e30, float("nan"), float("inf"),
                                             -float("inf"), 0.5, 1.0, 1e-45]))
target = st.one_of(st.just(1), st.integers(0, 255))
u8, u16, u32 = st.integers(0, 255), st.integers(0, 65535), st.integers(0, 2**32 - 1)
i32 = st.integers(-2**31, 2**31 - 1)
COMMANDS = st.one_of(st.sampled_from([400, 176, 22, 21, 20, 511, 512, 520, 512, 31337, 0, 65535]), u16)
PARAM_NAMES = st.sampled_from(["GUID_TIMEOUT", "SIM_MASS", "SIM_WMAX", "SIM_IXX", "SIM_MOT_TAU",
                               "MOT_THST_HOVER", "ANGLE_MAX", "SIM_GUST_FN", "SIM_WIND_SPD", "SIM_WIND_T",
                               "SIM_THR_COEF", "SIM_DRG_COEF", "GUID_OPTIONS", "WPNAV_SPEED_UP", "NOPE"])

messages = st.one_of(
    st.builds(lambda tb, ts, tc, mask, q, r, thr: mavlink.MAVLink_set_attitude_target_message(
        tb, ts, tc, mask, q, r[0], r[1], r[2], thr),
        u32, target, u8, u8, st.lists(hostile, min_size=4, max_size=4), st.tuples(hostile, hostile, hostile),
        hostile),
    st.builds(lambda tb, ts, fr, mask, v: mavlink.MAVLink_set_position_target_local_ned_message(
        tb, ts, 1, fr, mask, *v),
        u32, target, u8, u16, st.lists(hostile, min_size=11, max_size=11)),
    st.builds(lambda ts, cmd, conf, p: mavlink.MAVLink_command_long_message(ts, 1, cmd, conf, *p),
              target, COMMANDS, u8, st.lists(hostile, min_size=7, max_size=7)),
    st.builds(lambda ts, cmd, fr, p, x, y, z: mavlink.MAVLink_command_int_message(
        ts, 1, fr, cmd, 0, 0, p[0], p[1], p[2], p[3], x, y, z),
        target, COMMANDS, u8, st.lists(hostile, min_size=4, max_size=4), i32, i32, hostile),
    st.builds(lambda ts, name, v, t: mavlink.MAVLink_param_set_message(ts, 1, name.encode(), v, t),
              target, PARAM_NAMES, hostile, u8),
    st.builds(lambda ts, name, i: mavlink.MAVLink_param_request_read_message(ts, 1, name.encode(), i),
              target, PARAM_NAMES, st.integers(-32768, 32767)),
    st.builds(lambda ts, ch: mavlink.MAVLink_rc_channels_override_message(ts, 1, *ch),
              target, st.lists(u16, min_size=8, max_size=8)),
    st.builds(lambda ts, bm, cm: mavlink.MAVLink_set_mode_message(ts, bm, cm), target, u8, u32),
    st.builds(lambda ts, sid, rate, ss: mavlink.MAVLink_request_data_stream_message(ts, 1, sid, rate, ss),
              target, u8, u16, u8),
    st.builds(lambda tc1, ts1: mavlink.MAVLink_timesync_message(tc1, ts1),
              st.integers(-2**63, 2**63 - 1), st.integers(-2**63, 2**63 - 1)),
    st.builds(lambda t, a, b, c, d, e: mavlink.MAVLink_heartbeat_message(t, a, b, c, d, e), u8, u8, u8, u32,
              u8, u8),
)

CLIENT = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def _pack(msg) -> bytes:
    return bytes(msg.pack(CLIENT))


def _frame(msgid: int, payload: bytes, seq: int = 0) -> bytes:
    """A MAVLink 2 frame with a correct CRC (pymavlink's x25crc with the id's CRC_EXTRA) and
    any payload length, which pymavlink's packer never produces."""
    hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, 255, 190, msgid & 0xFFFF, msgid >> 16)
    crc = x25crc(hdr[1:] + payload)
    crc.accumulate(bytes([mavlink.mavlink_map[msgid].crc_extra]))
    return hdr + payload + struct.pack("<H", crc.crc)


@pytest.fixture(scope="module", autouse=True)
def _close():
    yield
    for s in _SIM.values():
        s.close()
    if "s" in _SIGNED:
        import shutil
        _SIGNED["s"].close()
        shutil.rmtree(_SIGNED["dir"], ignore_errors=True)


@SETTINGS
@given(st.lists(st.binary(min_size=0, max_size=400), min_size=1, max_size=5))
def test_random_bytes_are_dropped(chunks):
    s = flying()
    for c in chunks:
        s.feed(c)
    check(s)


@SETTINGS
@given(st.lists(messages, min_size=1, max_size=6))
def test_valid_crc_messages_with_hostile_fields(msgs):
    s = flying()
    for m in msgs:
        s.feed(_pack(m))
    check(s)


@SETTINGS
@given(st.sampled_from(sorted(mavlink.mavlink_map)), st.one_of(st.just(0), st.just(255), st.integers(0, 255)),
       st.randoms(use_true_random=False))
def test_zero_and_max_length_payloads_of_every_message(msgid, n, rnd):
    s = flying()
    payload = bytes(rnd.getrandbits(8) for _ in range(n))
    s.feed(_frame(msgid, payload))
    s.feed(_frame(msgid, b"\xff" * n))
    check(s)


@SETTINGS
@given(st.lists(messages, min_size=2, max_size=8), st.integers(0, 10_000), st.booleans())
def test_concatenated_and_truncated_streams(msgs, cut, glue):
    s = flying()
    stream = b"".join(_pack(m) for m in msgs)
    cut = cut % (len(stream) + 1)
    if glue:
        s.feed(stream[:cut] + stream)          # a truncated packet glued to whole ones
    else:
        s.feed(stream[:cut])
        s.feed(stream[cut:])                    # the two halves as two datagrams
    check(s)


def test_the_fuzzed_vehicle_counted_what_it_dropped():
    """After the runs above, the drops were counted (not silently ignored)."""
    s = flying()
    tot = {k: _TOTALS.get(k, 0) + s.sim.stats.get(k, 0) for k in set(_TOTALS) | set(s.sim.stats)}
    assert tot["bad"] > 0 and tot["bad_setpoint"] > 0 and tot["other_sysid"] > 0, tot
    assert tot.get("handler_error", 0) == 0 and tot.get("telemetry_error", 0) == 0, tot


LEVEL = [1.0, 0.0, 0.0, 0.0]
NOYAW = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
         | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
         | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)


@pytest.mark.parametrize("name,msg,dropped", [
    ("nan quaternion", mavlink.MAVLink_set_attitude_target_message(0, 1, 1, NOYAW, [math.nan] * 4, 0, 0, 0, 0.5), True),
    ("inf quaternion", mavlink.MAVLink_set_attitude_target_message(0, 1, 1, NOYAW, [math.inf, 0, 0, 0], 0, 0, 0, 0.5),
     True),
    ("non-unit quaternion", mavlink.MAVLink_set_attitude_target_message(0, 1, 1, NOYAW, [2, 0, 0, 0], 0, 0, 0, 0.5),
     True),
    ("thrust 5.0", mavlink.MAVLink_set_attitude_target_message(0, 1, 1, NOYAW, LEVEL, 0, 0, 0, 5.0), False),
    ("thrust -3", mavlink.MAVLink_set_attitude_target_message(0, 1, 1, NOYAW, LEVEL, 0, 0, 0, -3.0), False),
    ("rates 1e6 rad/s", mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0x80, LEVEL, 1e6, -1e6, 1e6, 0.5), True),
    ("position 1e9 m", mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b110111111000, 1e9, 0, -5,
                                                                              0, 0, 0, 0, 0, 0, 0, 0), True),
    ("velocity inf", mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b110111000111, 0, 0, 0,
                                                                            math.inf, 0, 0, 0, 0, 0, 0, 0), True),
    ("target system 42", mavlink.MAVLink_set_attitude_target_message(0, 42, 1, NOYAW, [0.7071, 0, 0.7071, 0], 0, 0, 0,
                                                                      1.0), True),
])
def test_hostile_setpoints_dropped_or_bounded(name, msg, dropped):
    """Named hostile setpoints: the dropped ones are counted, the accepted ones (thrust
    outside 0..1 is a climb-rate demand) are clamped: 1 s later the vehicle is finite, level
    within ANGLE_MAX and climbs no faster than WPNAV_SPEED_UP / sinks no faster than
    WPNAV_SPEED_DN."""
    s = flying("named")
    before = {k: v for k, v in s.sim.stats.items()}
    for _ in range(20):
        s.feed(_pack(msg))
        s.step(50)
    after = s.sim.stats
    n_drop = sum(after[k] - before.get(k, 0) for k in ("bad_setpoint", "other_sysid"))
    assert (n_drop == 20) if dropped else (n_drop == 0), (name, before, after)
    x = s.sim.plant.x
    assert s.finite()
    assert max(abs(x[6]), abs(x[7])) <= math.radians(s.sim.params["ANGLE_MAX"] / 100) + 0.02, x
    assert -s.sim.params["WPNAV_SPEED_DN"] / 100 - 0.3 < x[5] < s.sim.params["WPNAV_SPEED_UP"] / 100 + 0.3, x


_SIGNED = {}


def signed_flying() -> tuple[InProcSim, mavlink.MAVLink]:
    import tempfile
    if "s" not in _SIGNED:
        d = tempfile.mkdtemp(prefix="mavobs-fuzz-key-")
        key = os.path.join(d, "key")
        with open(key, "w") as f:
            f.write("fuzz passphrase\n")
        from mavobs.mavlink import signing
        s = InProcSim("--signing-key", key)
        client = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        signing.setup(client, signing.load_key(key))
        s.fly(client)
        _SIGNED.update(s=s, client=client, dir=d)
    return _SIGNED["s"], _SIGNED["client"]


@SETTINGS
@given(st.lists(messages, min_size=1, max_size=4), st.integers(0, 2**48 - 1), st.binary(min_size=6, max_size=6),
       st.integers(0, 255), st.booleans())
def test_signed_vehicle_accepts_nothing_forged_or_unsigned(msgs, ts, sig, link_id, unsigned):
    """A signed vehicle fed unsigned packets, or signed-looking ones with any timestamp, link
    id and a guessed signature: nothing but HEARTBEAT is accepted, nothing crashes, and the
    genuine client is still heard afterwards (no forged timestamp locks its stream out)."""
    s, client = signed_flying()
    other = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    received = s.sim.stats["received"]
    hb = 0
    for m in msgs:
        buf = bytearray(m.pack(other))
        hb += m.get_type() == "HEARTBEAT"
        if not unsigned:
            buf[2] |= mavlink.MAVLINK_IFLAG_SIGNED
            crc = x25crc(bytes(buf[1:-2]))
            crc.accumulate(bytes([m.crc_extra]))
            buf[-2:] = struct.pack("<H", crc.crc)
            buf += bytes([link_id]) + struct.pack("<IH", ts & 0xFFFFFFFF, ts >> 32) + sig
        s.feed(bytes(buf))
    assert s.sim.stats["received"] - received == hb, s.sim.stats
    check_signed = len(s.sent)
    s.send(mavlink.MAVLink_param_request_read_message(1, 1, b"GUID_TIMEOUT", -1), client)
    assert any(b"GUID_TIMEOUT" in b for b in s.sent[check_signed:]), "the genuine client was locked out"
    s.step(50)
    assert s.finite() and s.sim.stats.get("handler_error", 0) == 0
