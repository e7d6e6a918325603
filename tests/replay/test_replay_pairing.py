"""Issue 12, defect 1 in replay: on the real ArduCopter 4.7 SITL log (ATTITUDE sent before the
positions of the same time_boot_ms in each of its 1108 cycles) the position and velocity
replay puts at time T are the autopilot's LOCAL_POSITION_NED of T, not of the cycle before
(before the fix: z off by up to 0.29 m and vz by 0.65 m/s during the climb)."""

from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from mavobs.model import state as S
from mavobs.model.params import load_vehicle
from mavobs.replay.collect import POS_NAMES
from mavobs.replay.session import replay_file

SITL47 = Path("/work/shared/fixtures/tlogs/sitl-arducopter47-guided-companion.tlog")


def _local_positions(path) -> dict[int, np.ndarray]:
    conn = mavutil.mavlink_connection(str(path))
    out = {}
    while (m := conn.recv_match(type="LOCAL_POSITION_NED")) is not None:
        if m.get_srcComponent() == 1:
            out[m.time_boot_ms] = np.array([m.x, -m.y, -m.z, m.vx, -m.vy, -m.vz])   # NED -> NWU
    return out


@pytest.mark.skipif(not SITL47.exists(), reason=f"{SITL47} not here")
def test_replay_pairs_4x_order_by_time_boot_ms():
    res = replay_file(str(SITL47), ["hgo"], load_vehicle("ekbf_smc"), progress=False)
    tr = res.track
    ref = _local_positions(SITL47)
    local = POS_NAMES.index("local")
    errs = []
    for t, v, src in zip(tr.t_us, tr.values, tr.pos_src):
        r = ref.get(int(t) // 1000)
        if r is not None and src == local:
            errs.append(np.abs(v[[S.X, S.Y, S.Z, S.VX, S.VY, S.VZ]] - r))
    errs = np.array(errs)
    assert len(errs) >= 1100
    assert errs[:, :3].max() < 1e-4          # float32 on the wire
    assert errs[:, 3:].max() < 1e-4
    assert tr.stats.paired >= 1100 and tr.stats.unpaired == 0
