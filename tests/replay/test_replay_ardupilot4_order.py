"""A real ArduCopter 4.7 SITL log (ATTITUDE before GLOBAL_POSITION_INT and LOCAL_POSITION_NED of
the same time_boot_ms in every cycle): replay measures each ATTITUDE with the position of its
own instant, not the previous cycle's."""

from pathlib import Path

import numpy as np
from pymavlink import mavutil

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.collect import Collector
from mavobs.replay.reader import read_tlog

LOG = Path(__file__).resolve().parents[1] / "data" / "sitl-arducopter47-guided-companion.tlog"


def _local_positions():
    """time_boot_ms -> LOCAL_POSITION_NED (north, east, down) of the autopilot, read with pymavlink."""
    m = mavutil.mavlink_connection(str(LOG))
    out = {}
    while True:
        x = m.recv_match(type="LOCAL_POSITION_NED")
        if x is None:
            return out
        out.setdefault(x.time_boot_ms, (x.x, x.y, x.z))


def test_every_measurement_carries_the_local_position_of_its_own_instant():
    col = Collector(load_vehicle("ekbf_smc"))
    for msg in read_tlog(str(LOG)):
        col.feed(msg)
    track = col.tracks()[1]
    lpn = _local_positions()
    t_ms = track.t_us // 1000
    local = track.pos_src == 1
    rows = [i for i in np.flatnonzero(local) if t_ms[i] in lpn]
    assert len(rows) > 900
    want = np.array([[lpn[t_ms[i]][0], -lpn[t_ms[i]][1], -lpn[t_ms[i]][2]] for i in rows])   # NED -> NWU
    got = track.values[rows][:, S.POS]
    assert np.max(np.abs(got - want)) < 1e-6
    # the previous cycle's position (what was used before pairing) differs by up to decimetres here
    prev = {t: p for t, p in zip(sorted(lpn)[1:], [lpn[k] for k in sorted(lpn)[:-1]])}
    both = [k for k, i in enumerate(rows) if t_ms[i] in prev]
    old = np.array([[prev[t_ms[rows[k]]][0], -prev[t_ms[rows[k]]][1], -prev[t_ms[rows[k]]][2]] for k in both])
    assert np.max(np.abs(old - want[both])) > 0.05
