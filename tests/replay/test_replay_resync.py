"""Issue 12: a valid tlog behind leading junk, zero padding at its end, unknown message ids.

The junk is seeded random bytes (numpy default_rng(seed)); every MAVLink packet is framed by
pymavlink (the logs are real, extra packets are encoded by pymavlink's own dialects), and what
a read should find is what pymavlink's mavlogdump reads (its mavlink_connection + recv_match
loop, counted without BAD_DATA)."""

import re
import struct
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import development

from mavobs.replay.damage import Damage
from mavobs.replay.reader import NotATlogError, read_tlog, scan_damage

DATA = Path(__file__).resolve().parents[1] / "data"
SIM = DATA / "sim-guided-4hz-sysid7.tlog"


def mavlogdump_types(path) -> Counter:
    """Message types as mavlogdump.py reads them (mavlink_connection, recv_match until None)."""
    conn = mavutil.mavlink_connection(str(path), robust_parsing=True, dialect="ardupilotmega")
    seen = Counter()
    while (m := conn.recv_match()) is not None:
        if m.get_type() != "BAD_DATA":
            seen[m.get_type()] += 1
    conn.close()
    return seen


def our_types(path) -> tuple[Counter, Damage]:
    dmg = Damage(str(path))
    seen = Counter(m.get_type() for m in read_tlog(path, dmg))
    return seen, dmg


@pytest.fixture(scope="module")
def sim_clean():
    return our_types(SIM)


def _junk_then(log: Path, size: int, seed: int, tmp_path) -> Path:
    p = tmp_path / f"junk{size}-{seed}-{log.name}"
    p.write_bytes(np.random.default_rng(seed).bytes(size) + log.read_bytes())
    return p


@pytest.mark.parametrize("size", [512, 2048])
@pytest.mark.parametrize("seed", range(6))
def test_leading_junk_does_not_hide_a_valid_log(tmp_path, sim_clean, size, seed):
    """Before: the first decoded record (a chance packet in the junk, unknown id so no CRC
    check, garbage stamp) became the reference stamp and pymavlink's scan skipped the whole
    log looking for a stamp near it: 11 of these 12 files were 'not a tlog'."""
    clean, clean_dmg = sim_clean
    p = _junk_then(SIM, size, seed, tmp_path)
    seen, dmg = our_types(p)
    assert seen == mavlogdump_types(p) == clean          # every packet, nothing of the junk
    assert dmg.decoded == clean_dmg.decoded and dmg.garbage_stamps == 0
    assert dmg.skipped_bytes == size                     # the junk, reported
    assert any(f"{size} bytes" in line and "skipped" in line for line in dmg.lines())
    first = next(iter(read_tlog(p)))
    assert first._timestamp == next(iter(read_tlog(SIM)))._timestamp


@pytest.mark.parametrize("size, seed", [(512, 0), (2048, 1), (2048, 4)])
def test_leading_junk_before_a_damaged_real_log(tmp_path, sitl_corrupt, size, seed):
    """The corrupt SITL log (two writers, 26 message ids failing CRC) behind junk reads as it
    does alone: same packets, same damage."""
    clean, clean_dmg = our_types(sitl_corrupt)
    p = _junk_then(sitl_corrupt, size, seed, tmp_path)
    seen, dmg = our_types(p)
    assert seen == clean
    assert dmg.crc_fail == clean_dmg.crc_fail and dmg.bad_kinds == clean_dmg.bad_kinds
    assert dmg.garbage_stamps == 0
    # the junk, and what pymavlink's scan skips after corrupt records of the log itself
    assert dmg.skipped_bytes == clean_dmg.skipped_bytes + size
    # at least every CRC-checked packet mavlogdump reads (its reader also decodes one chance
    # unknown id where its parser starts misaligned, see test_replay_reader)
    dumped = mavlogdump_types(p)
    assert all(seen[k] >= n for k, n in dumped.items() if not k.startswith("UNKNOWN_"))
    assert sum(seen.values()) > sum(dumped.values())


def test_a_log_without_junk_reads_as_before(sitl_corrupt):
    d = scan_damage(sitl_corrupt)
    assert d.zero_padding_bytes == 0 and d.truncated_bytes == 34
    assert d.decoded == 9399 and d.bad == 1582 and d.crc_fail_total == 1507
    # after 1581 corrupt records pymavlink's scan skipped 4179 bytes to a plausible stamp:
    # silently before, reported now
    assert d.skipped_bytes == 4179


@pytest.mark.parametrize("zeros", [16, 100, 4096])
def test_zero_padding_at_the_end_is_not_a_truncated_record(tmp_path, sim_clean, zeros):
    clean, clean_dmg = sim_clean
    p = tmp_path / "padded.tlog"
    p.write_bytes(SIM.read_bytes() + bytes(zeros))
    seen, dmg = our_types(p)
    assert dmg.truncated_bytes == 0
    assert dmg.zero_padding_bytes == zeros
    assert seen == clean and dmg.bad == clean_dmg.bad == 0
    assert f"zero padding at the end (not a record): {zeros} bytes" in dmg.lines()
    assert not any("truncated" in line for line in dmg.lines())


def test_a_truncated_record_before_zero_padding_is_still_reported(tmp_path, real_2015):
    """The 2015 log ends 11 bytes into a HEARTBEAT: zeros after it are padding, the cut
    record stays damage (its packet now fails CRC instead of being short)."""
    p = tmp_path / "cut-padded.tlog"
    p.write_bytes(real_2015.read_bytes()[-200_019:] + bytes(4096))
    alone = tmp_path / "cut.tlog"
    alone.write_bytes(real_2015.read_bytes()[-200_019:])
    a, b = scan_damage(alone), scan_damage(p)
    assert a.truncated_bytes == 19 and b.truncated_bytes == 0
    assert b.decoded == a.decoded and b.bad == a.bad + 1
    assert 0 < b.zero_padding_bytes <= 4096


def test_an_all_zero_file_is_one_clear_error(tmp_path):
    p = tmp_path / "zeros.tlog"
    p.write_bytes(bytes(5000))
    with pytest.raises(NotATlogError, match="not a tlog") as e:
        scan_damage(p)
    assert "zero bytes" in str(e.value) and "\n" not in str(e.value)


def test_unknown_message_ids_are_counted_per_real_id(tmp_path, sim_clean):
    """pymavlink returns every unknown id as get_msgId() == -2 ('39 over 1 ids'); the id is
    in the type name. Packets of the development dialect (ids 53 and 420, not in
    ardupilotmega) are encoded by pymavlink between the records of a real log."""
    mav = development.MAVLink(None, srcSystem=1, srcComponent=1)
    extra = {53: development.MAVLink_mission_checksum_message(0, 0xDEADBEEF),
             420: development.MAVLink_radio_rc_channels_message(1, 0, 0, 0, 2, [1500] * 2 + [0] * 30)}
    src = mavutil.mavlogfile(str(SIM), robust_parsing=True)
    out, k = bytearray(), 0
    while (m := src.recv_msg()) is not None:
        stamp = struct.pack(">Q", int(m._timestamp * 1e6))
        out += stamp + m.get_msgbuf()
        k += 1
        if k % 100 == 0:
            msg = extra[53] if k % 300 else extra[420]
            out += stamp + msg.pack(mav)
    src.close()
    p = tmp_path / "unknown.tlog"
    p.write_bytes(bytes(out))
    seen, dmg = our_types(p)
    n420 = k // 300
    n53 = k // 100 - n420
    assert dict(dmg.unknown_ids) == {53: n53, 420: n420}
    assert seen["UNKNOWN_53"] == n53 and dmg.decoded == sim_clean[1].decoded + n53 + n420
    assert any(f"{n53 + n420} packets over 2 ids" in line for line in dmg.lines())


def test_damage_lines_say_one_as_one():
    d = Damage("x.tlog", file_bytes=1, records=1, decoded=1, backwards=1, max_back_s=0.5,
               truncated_bytes=1)
    d.crc_fail[142] = 1
    d.unknown_ids[300] = 1
    text = "\n".join(d.lines())
    assert "of 1 byte decoded" in text
    assert "CRC failures: 1 over 1 message id (id:count 142:1)" in text
    assert "1 packet over 1 id (id:count 300:1)" in text
    assert "going backwards: 1 time (" in text
    assert "truncated last record: 1 byte" in text
    assert not re.search(r"\b1 (ids|packets|times|bytes)\b", text)


def _record_starts(path) -> list[int]:
    """File offsets of the records pymavlink's tlog reader returns (stamp first)."""
    src = mavutil.mavlogfile(str(path), robust_parsing=True)
    starts = []
    while True:
        pos = src.f.tell()
        if src.recv_msg() is None:
            break
        starts.append(pos)
    src.close()
    return starts


@pytest.mark.parametrize("cut", [5, 1000, 30_011])
def test_a_log_cut_mid_record_at_its_start_reads(tmp_path, cut):
    """The tail of a log from an arbitrary byte (a copy from an offset, a ring buffer): its
    partial first record was taken as the reference before, and the tail of the 2015 log from
    a byte 200019 before its end was 'not a tlog'. Now every whole record is read."""
    p = tmp_path / "tail.tlog"
    p.write_bytes(SIM.read_bytes()[cut:])
    whole = sum(1 for s in _record_starts(SIM) if s >= cut)
    seen, dmg = our_types(p)
    assert dmg.decoded - sum(dmg.unknown_ids.values()) == whole
    assert dmg.garbage_stamps == 0 and 0 < dmg.skipped_bytes < 300
    dumped = mavlogdump_types(p)
    assert all(seen[k] >= n for k, n in dumped.items() if not k.startswith("UNKNOWN_"))
