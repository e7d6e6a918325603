"""The PX4 OFFBOARD dialect's flow, in-process: a Session on the in-memory link against a
scripted PX4 (tests/companion/fake_autopilot.FakePX4: PX4 1.16's mode, arming, OFFBOARD and
failsafe rules, a vehicle that climbs, holds and descends) served by a thread in real time.
The physics and the flown figures are the end-to-end tests' (test_e2e_px4_offboard*.py)."""

import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.dialects import dialect_for
from mavobs.companion.dialects.px4 import PRESTREAM_S, PX4Offboard
from mavobs.companion.report import Console
from mavobs.companion.session import EXIT_TAKEN_OVER, Session, SessionOptions
from mavobs.errors import UserError
from mavobs.mavlink import requests as rq
from mavobs.mavlink.link import LinkError, memory_link

from .fake_autopilot import FakePX4, serve_px4


def _fly(mission="hold@3", opts_kw=None, **px4_kw):
    link, conn = memory_link()
    # the offboard-loss fallback only where a test asks for it (a loaded machine can stall the
    # session past PX4's 1.45 s, and the other flows must not meet the failsafe instead)
    px4_kw.setdefault("fallback_s", 1e9)
    px4 = FakePX4(conn, **px4_kw)
    stop = threading.Event()
    th = threading.Thread(target=serve_px4, args=(px4, stop), daemon=True)
    th.start()
    console = Console(quiet=True)
    kw = dict(url="memory:", observer="hgo", controller="backstepping", mission=mission,
              control=True, quiet=True, heartbeat_timeout_s=10.0, takeoff_alt_m=2.0,
              arm_timeout_s=20.0)
    kw.update(opts_kw or {})
    session = Session(SessionOptions(**kw), console=console, link=link)
    try:
        try:
            result = session.run()
            err = None
        except UserError as exc:       # LinkError, RequestError: what the CLI prints
            result, err = session.result, exc
    finally:
        stop.set()
        th.join(5)
        px4.service(px4.clock())        # what was sent last (a LAND sent as the session ended)
    return session, result, err, px4, console.events


def _commands(px4, cmd):
    return [m for m in px4.received if m.get_type() == "COMMAND_LONG" and m.command == cmd]


def test_the_dialect_is_chosen_from_the_heartbeats_autopilot_field():
    class Hb:
        custom_mode = 0
        autopilot = mavlink2.MAV_AUTOPILOT_PX4
    assert isinstance(dialect_for(Hb()), PX4Offboard)
    Hb.autopilot = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert dialect_for(Hb()).name == "ArduCopter GUIDED"
    d = PX4Offboard()
    assert d.mode_params("OFFBOARD") == (1.0, 6.0, 0.0)
    assert d.mode_params("AUTO.LAND") == (1.0, 4.0, 6.0)
    assert rq.px4_custom_mode("AUTO.LOITER") == 4 << 16 | 3 << 24


def test_a_hold_arms_in_hold_takes_off_streams_then_enters_offboard_and_lands():
    session, result, err, px4, events = _fly()
    text = "\n".join(events)
    assert err is None and result.exit_code == 0, text
    names = px4.mode_names()
    # HOLD -> TAKEOFF -> HOLD -> OFFBOARD -> LAND -> HOLD (disarmed by its land detector)
    assert names[:4] == ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LOITER", "OFFBOARD"], names
    assert names[-2:] == ["AUTO.LAND", "AUTO.LOITER"] and not px4.armed, names
    # the take-off height went through MIS_TAKEOFF_ALT and was put back
    assert abs(px4.params["MIS_TAKEOFF_ALT"] - 2.5) < 1e-6 and "parameters restored" in text
    assert any("MIS_TAKEOFF_ALT 2.5 -> 2 m" in e for e in events), text
    # OFFBOARD asked for only after a stream of setpoints (> 2 Hz for PRESTREAM_S)
    # (the setpoints' time_boot_ms is the fake's clock at the telemetry they answer)
    t_ask, n_before = px4.offboard_asks[0]
    sps = [m for m in px4.received if m.get_type() == "SET_ATTITUDE_TARGET"]
    span_s = (px4.ms(t_ask) - sps[0].time_boot_ms) * 1e-3
    assert n_before >= 5 and span_s >= PRESTREAM_S, (n_before, span_s)
    assert any("mode OFFBOARD (seen in the HEARTBEAT)" in e for e in events), text
    # attitude + normalised thrust, body rates ignored; thrust about MPC_THR_HOVER
    sps = [m for m in px4.received if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert sps and all(m.type_mask == 0x07 for m in sps)
    assert all(0.3 < m.thrust < 0.7 for m in sps), sorted(m.thrust for m in sps)[:3]
    assert abs(sps[0].thrust - 0.49) < 1e-3
    # the mission flew in OFFBOARD only: its start after the HEARTBEAT showed OFFBOARD
    assert [p for p, _ in result.phases] == ["hold"]
    # landing by AUTO.LAND (main 4, sub 6)
    modes = [(m.param2, m.param3) for m in _commands(px4, mavlink2.MAV_CMD_DO_SET_MODE)]
    assert (4.0, 6.0) in modes and (4.0, 3.0) in modes, modes
    assert "landed and disarmed" in text


def test_no_setpoint_before_the_take_off_is_done_and_none_after_landing_began():
    session, result, err, px4, events = _fly()
    assert result.exit_code == 0
    t_first_sp = px4.setpoint_t[0] if px4.setpoint_t else None
    takeoff = _commands(px4, mavlink2.MAV_CMD_NAV_TAKEOFF)
    assert takeoff and t_first_sp is not None
    # (received order: every SET_ATTITUDE_TARGET after the take-off command)
    i_to = px4.received.index(takeoff[0])
    assert not any(m.get_type() == "SET_ATTITUDE_TARGET" for m in px4.received[:i_to])
    land = [m for m in _commands(px4, mavlink2.MAV_CMD_DO_SET_MODE) if (m.param2, m.param3) == (4.0, 6.0)]
    i_land = px4.received.index(land[0])
    assert not any(m.get_type() == "SET_ATTITUDE_TARGET" for m in px4.received[i_land:])


def test_a_pilots_mode_change_out_of_offboard_is_a_take_over():
    session, result, err, px4, events = _fly("hold@600", pilot_at_s=(2.0, "POSCTL"))
    text = "\n".join(events)
    assert result.exit_code == EXIT_TAKEN_OVER, text
    assert any("pilot took over (mode POSCTL)" in e for e in events), text
    assert px4.armed and px4.mode == FakePX4.POSCTL       # left flying, the pilot's
    land = [m for m in _commands(px4, mavlink2.MAV_CMD_DO_SET_MODE) if (m.param2, m.param3) == (4.0, 6.0)]
    assert not land and not _commands(px4, mavlink2.MAV_CMD_NAV_LAND)
    assert "parameters restored" in text


def test_the_offboard_loss_failsafe_is_a_take_over_too():
    """Telemetry stops for 2.5 s: no setpoint goes out without it, PX4 falls back to Position
    mode after COM_OF_LOSS_T, and the companion leaves it there: the fallback's HEARTBEAT after
    a silence over COM_OF_LOSS_T names the failsafe, and no setpoint follows (PX4 would
    re-enter OFFBOARD on it)."""
    session, result, err, px4, events = _fly("hold@600", silent_from_s=2.0, silent_for_s=2.5,
                                             fallback_s=1.45)
    text = "\n".join(events)
    assert result.exit_code == EXIT_TAKEN_OVER, text
    assert any("telemetry stale" in e and "COM_OF_LOSS_T" in e for e in events), text
    assert any("no setpoint sent for" in e and "PX4's offboard-loss failsafe has the vehicle "
               "(mode POSCTL)" in e for e in events), text
    assert px4.mode == FakePX4.POSCTL and px4.armed


def test_link_loss_sends_auto_land_once_and_exits_3():
    session, result, err, px4, events = _fly("hold@600", opts_kw={"link_timeout_s": 2.0},
                                             silent_from_s=2.0, silent_for_s=60.0, mute_all=True,
                                             fallback_s=1e9)
    text = "\n".join(events)
    assert isinstance(err, LinkError), (err, text)
    assert any("link lost while flying: AUTO.LAND sent once" in e for e in events), text
    land = [m for m in _commands(px4, mavlink2.MAV_CMD_DO_SET_MODE) if (m.param2, m.param3) == (4.0, 6.0)]
    assert len(land) == 1


def test_an_armed_px4_is_refused_before_anything_is_written():
    session, result, err, px4, events = _fly(armed=True)
    assert isinstance(err, UserError) and "already armed" in str(err), err
    sent = {m.get_type() for m in px4.received}
    assert not sent & {"SET_ATTITUDE_TARGET", "PARAM_SET", "SET_MODE"}
    assert not [m for m in px4.received if m.get_type() == "COMMAND_LONG"
                and m.command != mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL]


def test_nogps_is_refused_on_px4_in_one_line():
    session, result, err, px4, events = _fly(opts_kw={"nogps": True})
    assert isinstance(err, UserError) and "--nogps" in str(err) and "PX4" in str(err)
    assert not any(m.get_type() in ("SET_ATTITUDE_TARGET", "PARAM_SET") for m in px4.received)


def test_offboard_never_shown_gives_up_and_lands(monkeypatch):
    """A PX4 that ACKs OFFBOARD but never enters it (its stream check failing): the HEARTBEAT
    decides, the flight is given up after OFFBOARD_TIMEOUT_S and the vehicle landed."""
    from mavobs.companion.dialects import px4 as px4mod
    monkeypatch.setattr(px4mod, "OFFBOARD_TIMEOUT_S", 3.0)
    monkeypatch.setattr(FakePX4, "_streaming", lambda self, now: False)
    session, result, err, px4, events = _fly("hold@600")
    text = "\n".join(events)
    assert isinstance(err, rq.RequestError) and "did not enter OFFBOARD" in str(err), (err, text)
    assert len(px4.offboard_asks) >= 2          # asked again while the HEARTBEAT said otherwise
    assert "landed and disarmed" in text and not px4.armed


@pytest.mark.parametrize("layout,expect", [
    ([(0.15, 0.15, 0.05), (-0.15, -0.15, 0.05), (0.15, -0.15, -0.05), (-0.15, 0.15, -0.05)], "x"),
    ([(0.0, 0.2, 0.05), (0.0, -0.2, 0.05), (0.2, 0.0, -0.05), (-0.2, 0.0, -0.05)], "plus_ardupilot"),
    ([(0.0, 0.2, -0.05), (0.0, -0.2, -0.05), (0.2, 0.0, 0.05), (-0.2, 0.0, 0.05)], "plus"),
    ([(0.0, 0.2, 0.05), (0.0, -0.2, 0.05), (0.2, 0.0, 0.05), (-0.2, 0.0, 0.05)], None),
    # a hexacopter whose first four rotors happen to sit like a '+': CA_ROTOR_COUNT tells (a real
    # PX4 has CA_ROTOR0..11_* whatever its airframe)
    ([(0.0, 0.2, 0.05), (0.0, -0.2, 0.05), (0.2, 0.0, -0.05), (-0.2, 0.0, -0.05), 6], None),
])
def test_the_servo_layout_is_read_from_px4s_control_allocation(layout, expect):
    """CA_ROTOR_COUNT, then CA_ROTORn_PX/PY (forward/right, m) and CA_ROTORn_KM (> 0:
    counter-clockwise) of motors 1..4, matched to the layouts mavobs models; an unmodelled one
    keeps the vehicle's and says so."""
    count = layout[-1] if isinstance(layout[-1], int) else 4
    layout = [r for r in layout if not isinstance(r, int)]
    params = {"CA_ROTOR_COUNT": count}
    for n, (px, py, km) in enumerate(layout):
        params.update({f"CA_ROTOR{n}_PX": px, f"CA_ROTOR{n}_PY": py, f"CA_ROTOR{n}_KM": km})
    link, conn = memory_link()
    px4 = FakePX4(conn, params=params)
    stop = threading.Event()
    th = threading.Thread(target=serve_px4, args=(px4, stop), daemon=True)
    th.start()
    try:
        s = Session(SessionOptions(url="memory:", control=True, quiet=True), console=Console(quiet=True),
                    link=link)
        s.prepare()
        s.link.wait_heartbeat(timeout_s=10)
        text = PX4Offboard().servo_frame(s)
    finally:
        stop.set()
        th.join(5)
    if expect is None:
        assert "does not model" in text and s.loop.vehicle.frame == s.vehicle.frame, text
    else:
        assert s.loop.vehicle.frame == expect and f"'{expect}' layout" in text, text
