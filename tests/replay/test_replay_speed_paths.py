"""The faster paths of `mavobs replay` (issue 12 defect 7) give what the slower ones gave.

- the tlog reader runs pymavlink's own parser on a memory map without importing
  ``pymavlink.mavutil``: every record it returns is the one pymavlink's ``mavlogfile`` returns
  (type, tlog stamp, raw packet, in order), BAD_DATA included;
- the servo inputs of a whole log in one pass are, bit for bit, ``inputs_from_servo``'s;
- the median without numpy's NaN check is ``np.median``;
- a tlog replay's process imports neither ``mavutil``, nor ``numpy.ma``, nor the ULog reader.
"""

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.mavlink.measurement import inputs_from_servo
from mavobs.model.params import FRAMES, load_vehicle
from mavobs.replay.damage import median
from mavobs.replay.reader import read_tlog
from mavobs.replay.servo_inputs import servo_inputs

DATA = Path(__file__).resolve().parents[1] / "data"
LOGS = [DATA / "sitl-arducopter47-guided-companion.tlog", DATA / "px4-1.16-sih-offboard.tlog",
        DATA / "sim-guided-4hz-sysid7.tlog", DATA / "real-3dr-arducopter-2015.tlog"]


def _mavlogfile_records(path):
    """(type, stamp, packet bytes) of every record of pymavlink's mavlogfile, with the MAVLink 2
    ardupilotmega parser replay uses (set on this reader only, robust parsing)."""
    f = mavutil.mavlogfile(str(path), robust_parsing=True)
    f.mav = mavlink2.MAVLink(f, srcSystem=255, srcComponent=0)
    f.mav.robust_parsing = True
    f.first_byte = False
    out = []
    try:
        while (m := f.recv_msg()) is not None:
            buf = m.get_msgbuf() if m.get_type() != "BAD_DATA" else bytes(m.data)
            out.append((m.get_type(), m._timestamp, bytes(buf)))
    finally:
        f.close()
    return out


@pytest.mark.parametrize("log", LOGS, ids=lambda p: p.stem)
def test_the_reader_returns_every_record_mavlogfile_returns(log):
    ref = _mavlogfile_records(log)
    ours = [(m.get_type(), m._timestamp, bytes(m._msgbuf)) for m in read_tlog(log, eager_types=None)]
    good = [r for r in ref if r[0] != "BAD_DATA"]
    assert len(ours) == len(good) > 500
    assert ours == good
    # records replay does not read come undecoded, and decode to the same message on use
    lazy = list(read_tlog(log))
    assert [m.get_type() for m in lazy] == [r[0] for r in good]
    some = [m for m in lazy if type(m).__name__ == "LazyMessage"][:50]
    assert some, "every record decoded eagerly"
    for m in some:
        d = m.to_dict()             # decodes it with pymavlink
        assert d["mavpackettype"] == m.get_type() and type(m).__name__ != "LazyMessage"


def test_the_reader_does_not_import_mavutil():
    code = ("import sys; from mavobs.replay.reader import scan_damage; "
            f"d = scan_damage({str(LOGS[2])!r}); "
            "print(d.decoded, 'pymavlink.mavutil' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    n, imported = r.stdout.split()
    assert int(n) > 500 and imported == "False"


def test_a_tlog_replay_imports_only_what_it_uses(tmp_path):
    """mavutil (its default MAVLink 1 dialect), numpy.ma (np.median's NaN check) and the ULog
    reader (pyulog's) were 0.1 s of the start-up of every tlog replay (docs/replay_speed.md)."""
    code = ("import sys; from mavobs.cli import main; "
            f"rc = main(['replay', {str(LOGS[0])!r}, '--observer', 'hgo', '--out', "
            f"{str(tmp_path / 'x.csv')!r}]); "
            "print(*[m in sys.modules for m in ('pymavlink.mavutil', 'numpy.ma', "
            "'mavobs.replay.ulog')]); sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "False False False"


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("expo", [0.0, 0.65, 1.0])
def test_servo_inputs_of_a_whole_log_are_inputs_from_servo_bit_for_bit(frame, expo):
    rng = np.random.default_rng(7)
    pwm = rng.integers(800, 2200, size=(400, 4))
    pwm[::37, rng.integers(0, 4)] = 0                     # an output off: no input
    vehicle = load_vehicle("ekbf_smc").replace(frame=frame)
    u = servo_inputs(pwm, vehicle, expo)
    assert u.shape == (400, 5)
    for row, got in zip(pwm, u):
        want = inputs_from_servo(SimpleNamespace(servo1_raw=row[0], servo2_raw=row[1],
                                                 servo3_raw=row[2], servo4_raw=row[3]),
                                 vehicle, expo)
        if want is None:
            assert np.isnan(got).all()
        else:
            assert got.tobytes() == want.tobytes()


def test_median_is_numpys():
    rng = np.random.default_rng(3)
    for n in range(1, 40):
        for _ in range(20):
            x = rng.normal(size=n) * 10.0 ** rng.integers(-6, 16)
            if rng.random() < 0.3:
                x = np.round(x)          # ties
            assert median(x) == float(np.median(x))
    assert np.isnan(median(np.zeros(0)))
