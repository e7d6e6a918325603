"""In-process checks of the PX4 personality's pure parts: custom_mode encoding as
px4_custom_mode.h, the bytewise INT32 parameter encoding, and the motor order of
SERVO_OUTPUT_RAW as PX4 numbers a quad's motors."""

from __future__ import annotations

import struct

import pytest

from mavobs.model.params import load_vehicle
from sim_vehicle import kernel as K
from sim_vehicle.px4 import modes as MD
from sim_vehicle.px4 import params as PP
from sim_vehicle.px4.vehicle import Px4Config, Px4Vehicle


def test_custom_mode_encoding_as_px4():
    assert MD.encode(MD.OFFBOARD) == 0x00060000
    assert MD.encode(MD.LOITER) == 0x03040000
    assert MD.encode(MD.TAKEOFF) == 0x02040000
    assert MD.encode(MD.LAND) == 0x06040000
    assert MD.encode(MD.RTL) == 0x05040000
    assert MD.encode(MD.POSCTL) == 0x00030000
    assert MD.decode(0x06040000) == (4, 6)
    assert MD.from_set_mode(4, 0) == MD.LOITER            # AUTO without a sub mode: Hold
    assert MD.from_set_mode(6, float("nan")) == MD.OFFBOARD
    assert MD.base_mode(MD.LOITER, False) == 0x1D and MD.base_mode(MD.LOITER, True) == 0x9D
    assert MD.base_mode(MD.OFFBOARD, True) == 0x91


def test_int32_parameters_travel_bytewise():
    t = PP.default_table(0.3)
    p = t.param("COM_OBL_RC_ACT")
    t.set("COM_OBL_RC_ACT", 5)
    wire = PP.to_wire(p)
    assert struct.unpack("<i", struct.pack("<f", wire))[0] == 5
    assert PP.from_wire(p, wire, PP.INT32) == 5
    f = t.param("COM_OF_LOSS_T")
    assert PP.to_wire(f) == pytest.approx(1.0) and PP.from_wire(f, 2.5, PP.REAL32) == 2.5


@pytest.mark.parametrize("frame, expected", [
    # the rotor (model index) on each of PX4's motors 1..4
    ("plus", (1, 3, 0, 2)),            # quad +: 1 right, 2 left, 3 front, 4 back (the papers' 0 front,
                                       # 1 right, 2 rear, 3 left)
    ("x", (1, 3, 0, 2)),               # quad X: 1 front-right, 2 back-left, 3 front-left, 4 back-right
                                       # (model X rotors: 0 front-left, 1 front-right, 2 back-right, 3 back-left)
])
def test_servo_outputs_in_px4_motor_order(frame, expected):
    veh = Px4Vehicle(Px4Config(vehicle=load_vehicle("ekbf_smc").replace(frame=frame), noise=False, quiet=True))
    veh.commander.armed = True
    wmax = veh.plant.lim[1]
    w = [0.2 * wmax, 0.4 * wmax, 0.6 * wmax, 0.8 * wmax]      # distinct speed per model rotor
    veh.plant.cst[K.S_WCMD:K.S_WCMD + 4] = w
    m = veh.builder.build("SERVO_OUTPUT_RAW", 0)
    pwm = (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw)
    assert pwm == tuple(round(1000 + 1000 * (w[r] / wmax) ** 2) for r in expected)   # THR_MDL_FAC 0
    veh.params.set("THR_MDL_FAC", 1.0)
    m = veh.builder.build("SERVO_OUTPUT_RAW", 0)
    assert m.servo1_raw == round(1000 + 1000 * w[expected[0]] / wmax)


def test_geometry_parameters_describe_the_layout():
    """CA_ROTORn_PX/PY/KM (PX4's control allocation, motor n+1): the X's motor 1 front-right CCW,
    motor 3 front-left CW; the papers' "+" motor 3 front spinning CCW; read-only."""
    from sim_vehicle.params import ParamError
    v = load_vehicle("ekbf_smc")
    x = PP.default_table(0.3, vehicle=v.replace(frame="x"))
    assert x["CA_ROTOR0_PX"] > 0 and x["CA_ROTOR0_PY"] > 0 and x["CA_ROTOR0_KM"] > 0
    assert x["CA_ROTOR2_PX"] > 0 and x["CA_ROTOR2_PY"] < 0 and x["CA_ROTOR2_KM"] < 0
    assert x["CA_ROTOR0_KM"] == pytest.approx(v.drag_coeff_n_m_s2 / v.thrust_coeff_n_s2, rel=1e-4)
    plus = PP.default_table(0.3, vehicle=v)
    assert plus["CA_ROTOR2_PX"] == pytest.approx(v.arm_m) and plus["CA_ROTOR2_KM"] > 0
    assert plus["SYS_AUTOSTART"] == 5001 and x["SYS_AUTOSTART"] == 10040
    with pytest.raises(ParamError):
        plus.set("CA_ROTOR2_PX", 1.0)
    plus.set("CA_ROTOR2_PX", struct.unpack("<f", struct.pack("<f", plus["CA_ROTOR2_PX"]))[0])


def test_ports_are_px4_sitls():
    """px4-rc.mavlink: API link binds 14580+N and sends to 14540+N, GCS link binds 18570+N and sends
    to 14550."""
    from sim_vehicle.cli import build_parser
    from sim_vehicle.px4.cli import ports
    p = build_parser()
    assert ports(p.parse_args(["--autopilot", "px4"])) == (14580, 14540, 18570, 14550)
    assert ports(p.parse_args(["--autopilot", "px4", "--px4-instance", "2"])) == (14582, 14542, 18572, 14550)
    assert ports(p.parse_args(["--autopilot", "px4", "--offboard-port", "20000", "--offboard-local-port", "0",
                               "--gcs-port", "0"])) == (0, 20000, 18570, 0)
