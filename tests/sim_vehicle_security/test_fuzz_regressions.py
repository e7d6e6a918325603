"""Crashes the fuzzing found, kept as regression tests.

1. A PARAM_SET inside a SIM_* parameter's range but outside what the 1 kHz fixed-step plant
   can integrate (SIM_MASS 1e-4 kg, SIM_THR_COEF 1000, SIM_KDT_Z 1e6, SIM_WMAX 1e6) drove the
   state to NaN within seconds; the next RAW_IMU then raised ValueError / struct.error out of
   the event loop and killed sim-vehicle (SIM_DRG_COEF 5, seven orders of magnitude above a
   real rotor's, spun the vehicle past the gyro's range). Now such a vehicle is refused (check_simulable) and
   a telemetry message that cannot be built is dropped and counted instead of raising."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sv_inproc import InProcSim


@pytest.fixture(scope="module")
def s():
    sim = InProcSim()
    sim.fly()
    yield sim
    sim.close()


@pytest.mark.parametrize("name,value", [("SIM_MASS", 1e-4), ("SIM_MASS", 1e-9), ("SIM_THR_COEF", 1e3),
                                        ("SIM_THR_COEF", 1e6), ("SIM_KDT_Z", 1e6), ("SIM_WMAX", 1e6),
                                        ("SIM_KAF_X", 1e6), ("SIM_DRG_COEF", 5.0), ("SIM_JR", 1.0),
                                        ("SIM_IXX", 1e-7)])
def test_unsimulable_vehicle_is_refused(s, name, value):
    before = s.sim.params[name]
    n_bad = s.sim.stats.get("bad_param", 0)
    s.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    assert s.sim.params[name] == before
    assert s.sim.stats["bad_param"] == n_bad + 1
    s.step(3000)
    assert s.finite() and s.sim.plant.x[2] > 2.5 and s.sim.stats.get("telemetry_error", 0) == 0


def test_a_plausible_change_is_still_accepted(s):
    m0 = s.sim.params["SIM_MASS"]
    s.send(mavlink.MAVLink_param_set_message(1, 1, b"SIM_MASS", m0 * 1.3, mavlink.MAV_PARAM_TYPE_REAL32))
    assert s.sim.params["SIM_MASS"] == pytest.approx(m0 * 1.3, rel=1e-6)
    s.step(3000)
    assert s.finite() and s.sim.plant.vehicle.mass_kg == pytest.approx(m0 * 1.3, rel=1e-6)


def test_telemetry_that_cannot_be_built_is_dropped_not_raised():
    sim = InProcSim("--stream-rate", "50")
    try:
        saved = sim.sim.plant.x.copy()
        sim.sim.plant.x[:] = np.nan           # as if the physics had diverged
        sim.sim.send_frame(["RAW_IMU", "SCALED_IMU", "LOCAL_POSITION_NED", "VFR_HUD", "ATTITUDE"], 0)
        assert sim.sim.stats["telemetry_error"] >= 1
        sim.sim.plant.x[:] = saved
    finally:
        sim.close()


def test_imu_beyond_its_int16_range_saturates_instead_of_failing_to_pack():
    """2. A fuzzed sequence (a COMMAND_INT DO_SET_MODE to STABILIZE after fuzzed gains and
    setpoints) left the vehicle spinning or loaded beyond the int16 range of RAW_IMU /
    SCALED_IMU (32.767 rad/s, 32.767 g); packing raised struct.error out of the event loop.
    Now the IMU saturates like a real one and nothing is dropped."""
    s = InProcSim("--stream-rate", "0")
    try:
        s.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))     # a peer to send to
        x = s.sim.plant.x
        x[9:12] = (0.0, 0.0, 60.0)              # a 60 rad/s yaw spin
        n = len(s.sent)
        s.sim.send_frame(["RAW_IMU", "SCALED_IMU", "HIGHRES_IMU", "ATTITUDE"], 0)
        assert s.sim.stats.get("telemetry_error", 0) == 0, s.sim.stats
        rx = mavlink.MAVLink(None)
        got = {m.get_type(): m for m in (rx.decode(bytearray(b)) for b in s.sent[n:])}
        assert abs(got["RAW_IMU"].zgyro) == 32767 and abs(got["SCALED_IMU"].zgyro) == 32767
        assert abs(got["HIGHRES_IMU"].zgyro) > 50             # float field: the true value
    finally:
        s.close()
