"""A short soak (``mavobs bench soak``): 2 minutes of simulated flight in lock-step with link
faults, the companion and sim_vehicle as child processes, both killed with SIGKILL mid-flight:
the CSV log and both tlogs must be readable, hold everything up to the last flush interval, and
neither process may grow beyond the stated bound."""

import json

import pytest

from mavobs.cli import main

pytestmark = pytest.mark.e2e

#: RSS growth allowed between 10 % of the run and its end (kB); the one-hour soak measured
#: +132 kB for the companion and +8 kB for sim_vehicle (see the issue 6 report)
MAX_GROWTH_KB = 8_000
#: bytes waiting in a UDP socket (kernel accounting, ~1 kB a datagram): a reader that keeps up
#: holds a few frames most of the time (median); a starved one may spike (the companion's buffer
#: is 4-8 MB so a burst is kept, not dropped), a growing queue would climb to the buffer's size
MEDIAN_QUEUE_B = 16_000
MAX_QUEUE_B = 1_000_000


def test_short_soak_logs_survive_kill_9_and_memory_is_flat(tmp_path, capsys):
    rc = main(["bench", "soak", "--sim-seconds", "120", "--out-dir", str(tmp_path), "--json",
               "--sample-s", "1", "--wall-limit", "300"])
    cap = capsys.readouterr()
    out = cap.out
    assert out.strip(), cap.err            # a soak that gave up says why on stderr
    res = json.loads(out)
    assert rc == 0, out
    assert res["sim_seconds_flown"] >= 120
    for k in ("csv", "companion_tlog", "sim_tlog"):
        assert res[k]["readable"] and res[k]["error"] is None, res[k]
    assert res["csv"]["whole"] and res["csv"]["t_monotonic"]
    assert res["companion_tlog"]["bad"] == 0
    assert res["csv_has_flushed"] and res["ctlog_has_flushed"], res
    assert res["csv"]["out_of_order"] > 0 and res["csv"]["duplicates"] > 0   # the faults were on
    for who in ("companion_rss_kb", "sim_rss_kb"):
        assert res[who]["growth_kb"] is not None and res[who]["growth_kb"] < MAX_GROWTH_KB, res[who]
    assert max(res["median_udp_queue_bytes"].values()) < MEDIAN_QUEUE_B, res["median_udp_queue_bytes"]
    assert max(res["max_udp_queue_bytes"].values()) < MAX_QUEUE_B, res["max_udp_queue_bytes"]
