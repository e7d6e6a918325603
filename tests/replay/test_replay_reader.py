"""Tlog reading and damage accounting on the two real fixtures (README numbers) and on files
that are not tlogs. Every count below is measured by pymavlink's own parser."""

import random

import pytest
from pymavlink import mavutil

from mavobs.replay.damage import Damage, reason_kind
from mavobs.replay.reader import NotATlogError, ReplayError, read_tlog, scan_damage


def test_2015_log_damage_matches_the_readme(real_2015):
    d = scan_damage(real_2015)
    # README: 1314 packets of message 142 fail CRC (old message definition), nothing else
    assert dict(d.crc_fail) == {142: 1314}
    assert d.bad == 1314 and not d.bad_kinds
    assert d.garbage_stamps == 0 and d.backwards == 0
    # the last record stops 11 bytes into a 17-byte HEARTBEAT packet (8-byte stamp + 11)
    assert d.truncated_bytes == 19
    assert d.records == 76791 and d.usable_fraction > 0.98
    # README: 1116 s of wall time; the stamps of every decoded record span 1377 s (the
    # vehicle's ATTITUDE stream alone 1049 s, the ground station goes on after it stops)
    assert 1049 < d.span_s < 1400


def test_sitl_log_damage_is_counted_per_message_id(sitl_corrupt):
    d = scan_damage(sitl_corrupt)
    assert d.bad == d.crc_fail_total + sum(d.bad_kinds.values())
    assert d.crc_fail_total > 1400 and len(d.crc_fail) >= 26
    assert d.bad_kinds["Bad prefix"] > 0 and d.bad_kinds["invalid incompat_flags"] > 0
    assert d.backwards > 0            # two writers on one file
    assert 100 < d.span_s < 200       # README: 113 s of flight, stamps span the whole session
    assert 0.5 < d.usable_fraction < 0.95


def test_readme_counts_of_the_sitl_log_are_mavlink_connections_misaligned_start(sitl_corrupt):
    """The README's 2199 corrupt records and 'two garbage timestamps at the start' are what
    mavutil.mavlink_connection (its mmap reader, which indexes the file first and leaves its
    parser misaligned) returns; a fresh mavlogfile, as replay uses, decodes that start."""
    conn = mavutil.mavlink_connection(str(sitl_corrupt), robust_parsing=True, dialect="ardupilotmega")
    dmg = Damage(str(sitl_corrupt))
    while (m := conn.recv_msg()) is not None:
        if m.get_type() == "BAD_DATA":
            dmg.add_bad(m)
        else:
            dmg.decoded += 1
            dmg._stamps.append(m._timestamp)
    conn.close()
    dmg.finish_stamps()
    assert dmg.bad == 2199 and len(dmg.crc_fail) == 26        # the README's figures
    assert dmg.garbage_stamps == 2 and dmg.naive_span_s > 3.9e11
    ours = scan_damage(sitl_corrupt)
    assert ours.garbage_stamps == 0 and ours.decoded > dmg.decoded
    first = next(iter(read_tlog(sitl_corrupt)))
    assert first.get_type() == "HEARTBEAT" and abs(first._timestamp - 1537728225.3) < 1


def test_truncating_a_log_is_reported_not_fatal(real_2015, tmp_path):
    data = real_2015.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[:100_005])
    d = scan_damage(cut)
    assert 0 < d.truncated_bytes < 300 and d.decoded > 2000


@pytest.mark.parametrize("content, hint", [
    (b"time,x,y\n" + b"1,2,3\n" * 20000, "text"),
    (b"\x89PNG\r\n\x1a\n" + bytes(random.Random(1).getrandbits(8) for _ in range(100_000)), "PNG"),
    (b"\xa3\x95\x80\x80" + bytes(random.Random(2).getrandbits(8) for _ in range(100_000)), "DataFlash"),
    (bytes(random.Random(3).getrandbits(8) for _ in range(5_000)), ""),
])
def test_a_file_that_is_not_a_tlog_is_one_clear_error(tmp_path, content, hint):
    p = tmp_path / "x.tlog"
    p.write_bytes(content)
    with pytest.raises(NotATlogError, match="not a tlog") as e:
        scan_damage(p)
    assert hint in str(e.value) and "\n" not in str(e.value)


def test_missing_empty_and_directory_paths(tmp_path):
    with pytest.raises(ReplayError, match="no such file"):
        scan_damage(tmp_path / "nope.tlog")
    (tmp_path / "empty.tlog").write_bytes(b"")
    with pytest.raises(NotATlogError, match="empty"):
        scan_damage(tmp_path / "empty.tlog")
    with pytest.raises(ReplayError, match="directory"):
        scan_damage(tmp_path)


def test_reason_kind_strips_numbers():
    assert reason_kind("invalid incompat_flags 0x43 0xfd 12") == "invalid incompat_flags"
    assert reason_kind("Bad prefix") == "Bad prefix"
