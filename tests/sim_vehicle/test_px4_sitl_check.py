"""The PX4 personality against what a real PX4 SITL (SIH quad, PX4 main 2026-03, built and flown
for docs/px4_sitl_check.md) did where the emulator differed: the offboard-loss fallback's delay,
the disarmed nav state (OFFBOARD without a stream, the mode after disarming), STATUSTEXT only to
links that heard a ground station's HEARTBEAT, and DO_SET_MODE's two acknowledgements.

In process, in simulated time (no sockets, no wall clock): the vehicle's links are stand-ins that
keep what is sent to them."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from mavobs.model.params import load_vehicle
from sim_vehicle.px4 import modes as MD
from sim_vehicle.px4 import offboard as OB
from sim_vehicle.px4.commander import ACCEPTED, TEMP_REJECTED
from sim_vehicle.px4.streams import LinkStreams
from sim_vehicle.px4.vehicle import Px4Config, Px4Vehicle

SETPOINT_PERIOD_US = 50_000      # 20 Hz, as MAVSDK's offboard plugin


class _Sink:
    def __init__(self):
        self.sent = []

    def send(self, msg):
        self.sent.append(msg)


class FakeLink:
    """What Px4Vehicle needs of a link: ``mav.send``, ``peers``, ``name``."""

    def __init__(self, name: str):
        self.name = name
        self.mav = _Sink()
        self.peers = {}

    def of_type(self, mtype: str):
        return [m for m in self.mav.sent if m.get_type() == mtype]


def _incoming(msg, src_system: int = 245, src_component: int = 190):
    """``msg`` as it arrives: packed by a client with that system/component id and decoded."""
    mav = M.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    return mav.decode(bytearray(msg.pack(mav)))


def make(links: int = 0) -> tuple[Px4Vehicle, list[FakeLink]]:
    fakes = [FakeLink(f"link{i}") for i in range(links)]
    veh = Px4Vehicle(Px4Config(vehicle=load_vehicle("ekbf_smc"), noise=False, quiet=True, warmup_s=0.0),
                     links=[(f, LinkStreams("onboard")) for f in fakes])
    run_to(veh, 100_000)
    return veh, fakes


def run_to(veh: Px4Vehicle, t_end_us: int, stream: OB.Setpoint | None = None) -> None:
    """Advance simulated time to ``t_end_us``; with ``stream``, a setpoint every 50 ms."""
    next_sp = veh.plant.t_us
    while veh.plant.t_us < t_end_us:
        t = veh.plant.t_us
        if stream is not None and t >= next_sp:
            veh.commander.setpoint(stream, t)
            next_sp = t + SETPOINT_PERIOD_US
        t_next = min(veh.next_event_us(t), t_end_us, next_sp if stream is not None else t_end_us)
        veh.plant.advance_to(max(t_next, t + 1))
        veh.events(veh.plant.t_us)


def hold_here(veh: Px4Vehicle) -> OB.Setpoint:
    return OB.Setpoint("position", pos_ned=(0.0, 0.0, -1.0), yaw_ned=0.0)


def fly_offboard(veh: Px4Vehicle) -> OB.Setpoint:
    """Arm in Hold, stream position setpoints 1 s, OFFBOARD, 2 s more: armed in OFFBOARD."""
    c = veh.commander
    assert c.arm(True, False, veh.plant.t_us) == ACCEPTED
    sp = hold_here(veh)
    run_to(veh, veh.plant.t_us + 1_000_000, stream=sp)
    assert c.set_mode(MD.OFFBOARD, veh.plant.t_us) == ACCEPTED
    run_to(veh, veh.plant.t_us + 2_000_000, stream=sp)
    assert c.nav == MD.OFFBOARD and c.armed
    return sp


def test_offboard_loss_falls_back_a_tenth_of_a_second_past_com_of_loss_t():
    """PX4 SITL's ULog: the fallback 1.064 s and 1.096 s after the last setpoint (COM_OF_LOSS_T
    1 s), not 1.45 s; HEARTBEAT base_mode 0xd1 in Position; STATUSTEXT "Failsafe activated" (the
    real one, severity 2); and setpoints again put it straight back in OFFBOARD (the intention)."""
    veh, _ = make()
    c = veh.commander
    sp = fly_offboard(veh)
    texts = []
    c.log = lambda s, severity=M.MAV_SEVERITY_INFO: texts.append((severity, s))
    last = c.last_sp_us
    t_fb = None
    while veh.plant.t_us < last + 3_000_000:
        run_to(veh, veh.plant.t_us + 2_000)
        if c.nav != MD.OFFBOARD:
            t_fb = veh.plant.t_us
            break
    assert t_fb is not None, "no fallback within 3 s"
    delay_s = (t_fb - last) / 1e6
    assert 1.0 <= delay_s <= 1.2, delay_s
    assert c.nav == MD.POSCTL and c.intention == MD.OFFBOARD and c.armed
    assert c.base_mode() == 0xD1          # PX4 SITL in that fallback: MANUAL_INPUT, no GUIDED
    # the STATUSTEXT is "Failsafe activated" alone (what it switches to goes in an EVENT)
    assert texts == [(M.MAV_SEVERITY_CRITICAL, "Failsafe activated\t")]
    t0 = veh.plant.t_us
    c.setpoint(sp, t0)
    assert c.nav == MD.OFFBOARD                          # at the first setpoint, by itself


def test_disarmed_offboard_request_shows_offboard_and_arming_is_refused():
    """PX4 SITL: disarmed, DO_SET_MODE OFFBOARD without a stream is ACCEPTED and the HEARTBEAT
    shows OFFBOARD with base_mode 0x01; arming then fails (TEMPORARILY_REJECTED)."""
    veh, _ = make()
    c = veh.commander
    assert c.set_mode(MD.OFFBOARD, veh.plant.t_us) == ACCEPTED
    run_to(veh, veh.plant.t_us + 1_000_000)
    assert c.custom_mode() == MD.encode(MD.OFFBOARD)
    assert c.base_mode() == M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert c.arm(True, False, veh.plant.t_us) == TEMP_REJECTED
    assert not c.armed
    assert c.set_mode(MD.LOITER, veh.plant.t_us) == ACCEPTED     # Hold: arms
    assert c.arm(True, False, veh.plant.t_us) == ACCEPTED


def test_after_an_offboard_flight_landed_the_disarmed_mode_is_offboard():
    """UserModeIntention::onDisarm: back to the last mode asked that does not prevent arming.
    PX4 SITL after `mavobs run --arm` (OFFBOARD, then AUTO.LAND): OFFBOARD, base_mode 0x11."""
    veh, _ = make()
    c = veh.commander
    fly_offboard(veh)
    assert c.set_mode(MD.LAND, veh.plant.t_us) == ACCEPTED
    run_to(veh, veh.plant.t_us + 30_000_000)
    assert not c.armed, "the land detector did not disarm within 30 s"
    assert c.custom_mode() == MD.encode(MD.OFFBOARD)
    assert c.base_mode() == M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    # a Hold asked on the way (as MAVSDK's offboard.stop()) is what comes back instead
    veh2, _ = make()
    c2 = veh2.commander
    fly_offboard(veh2)
    assert c2.set_mode(MD.LOITER, veh2.plant.t_us) == ACCEPTED
    assert c2.set_mode(MD.LAND, veh2.plant.t_us) == ACCEPTED
    run_to(veh2, veh2.plant.t_us + 30_000_000)
    assert not c2.armed and c2.custom_mode() == MD.encode(MD.LOITER)


def test_statustext_goes_only_to_links_that_heard_a_ground_station():
    """PX4's STATUSTEXT stream sends only while is_gcs_connected(): a MAV_TYPE_GCS HEARTBEAT on
    that link in the last 2.5 s. The real SITL sent none to a client that said it was an
    onboard controller, and every one to a ground station on the same PX4."""
    veh, (gcs, onboard) = make(links=2)
    hb_gcs = M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    hb_cc = M.MAVLink_heartbeat_message(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    veh.handle(_incoming(hb_gcs, 255), gcs, None, None)
    veh.handle(_incoming(hb_cc), onboard, None, None)
    veh._status("Armed by external command\t")
    veh.send_due(veh.plant.t_us)
    assert [m.text for m in gcs.of_type("STATUSTEXT")] == ["Armed by external command\t"]
    assert onboard.of_type("STATUSTEXT") == []
    # 3 s later without another ground-station HEARTBEAT: nobody gets one
    run_to(veh, veh.plant.t_us + 3_000_000)
    n = len(gcs.of_type("STATUSTEXT"))
    veh._status("Takeoff detected\t")
    veh.send_due(veh.plant.t_us)
    assert len(gcs.of_type("STATUSTEXT")) == n and onboard.of_type("STATUSTEXT") == []


def test_do_set_mode_is_acknowledged_twice_accepted_first():
    """PX4 (mavlink_receiver.cpp since 2025-04): the receiver ACKs ACCEPTED as it publishes the
    command, Commander ACKs its own result after: armed in Hold without a stream, OFFBOARD gets
    ACCEPTED then TEMPORARILY_REJECTED (the real SITL: results 0 then 1, both from 1/1), and
    "Switching to Offboard is currently not available"."""
    veh, (ln,) = make(links=1)
    c = veh.commander
    assert c.arm(True, False, veh.plant.t_us) == ACCEPTED
    veh.handle(_incoming(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, 8, 0, 0, 0, 3), 255), ln, None, None)
    cmd = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                         M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0, 0, 0, 0, 0)
    veh.handle(_incoming(cmd), ln, None, None)
    acks = [(a.command, a.result) for a in ln.of_type("COMMAND_ACK")]
    assert acks == [(M.MAV_CMD_DO_SET_MODE, ACCEPTED), (M.MAV_CMD_DO_SET_MODE, TEMP_REJECTED)]
    assert c.nav == MD.LOITER
    assert any("Switching to Offboard is currently not available" in m.text for m in ln.of_type("STATUSTEXT"))
    # SET_MODE (the message, not the command) has Commander's ACK only
    n = len(ln.of_type("COMMAND_ACK"))
    veh.handle(_incoming(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                    MD.encode(MD.LOITER))), ln, None, None)
    assert [a.result for a in ln.of_type("COMMAND_ACK")[n:]] == [ACCEPTED]


def test_takeoff_is_done_within_nav_mc_alt_rad_and_climbs_on_in_hold():
    """The navigator takes the takeoff as reached within NAV_MC_ALT_RAD (0.8 m) of its altitude,
    however fast it climbs (the real SITL: Hold at 1.74 m of MIS_TAKEOFF_ALT 2.5 m, climbing on);
    Hold then keeps the takeoff altitude as its target."""
    from mavobs.model import state as S

    veh, _ = make()
    c = veh.commander
    z0 = veh.plant.x[S.Z]
    assert c.arm(True, False, veh.plant.t_us) == ACCEPTED
    assert c.takeoff(float("nan"), veh.plant.t_us) == ACCEPTED
    t, hold_at = veh.plant.t_us, None
    while veh.plant.t_us < t + 20_000_000 and hold_at is None:
        run_to(veh, veh.plant.t_us + 10_000)
        if c.nav == MD.LOITER:
            hold_at = (veh.plant.x[S.Z] - z0, veh.plant.x[S.VZ])
    assert hold_at is not None
    assert 2.5 - 0.8 - 0.05 <= hold_at[0] <= 2.5 - 0.8 + 0.1 and hold_at[1] > 0.3, hold_at
    run_to(veh, veh.plant.t_us + 5_000_000)
    assert abs(veh.plant.x[S.Z] - z0 - 2.5) < 0.1 and c.nav == MD.LOITER


def test_servo_output_raw_time_wraps_at_32_bits_as_mavlink_sends_it():
    """SERVO_OUTPUT_RAW's time_usec is a uint32: past 4295 s of simulated time it wraps (as the
    ArduCopter personality's does) instead of failing to pack."""
    veh, _ = make()
    t = (1 << 32) + 123_456
    msg = veh.builder.build("SERVO_OUTPUT_RAW", t)
    msg.pack(M.MAVLink(None, srcSystem=1, srcComponent=1))
    assert msg.time_usec == 123_456
