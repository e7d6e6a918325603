"""The flight phases of control mode, in the autopilot's dialect: set-up, arm, take-off, the
mission flown with our setpoints (its guards: control given up, track lost, ground contact,
telemetry too sparse to start), and the landing (or LAND sent once, blind, on a lost link).

The dialects (mavobs.companion.dialects) are handed the session itself: their set-up, arm,
take-off and mode changes read its link, loop, pump and HEARTBEAT state."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.signals import TakenOver, Terminated
from mavobs.companion.streams import SETUP_HZ
from mavobs.errors import UserError
from mavobs.mavlink import requests as rq
from mavobs.model import state as S

#: telemetry time (s) after control start within which the mission must have begun (the
#: settle ends only on telemetry dense enough to fly on): otherwise a flight fault, landing
START_WAIT_S = 10.0
#: height above the take-off ground (m) that counts as ground contact once airborne
GROUND_CONTACT_M = 0.15
#: height above the take-off ground (m) from which the vehicle counts as airborne
AIRBORNE_M = 0.5
#: descent rate (m/s) at ground contact that is an impact whoever was flying
CRASH_VZ_M_S = 0.5
#: the mission's start while the autopilot is not yet in our mode (PX4's OFFBOARD is entered
#: on a stream of setpoints: level hover ones until then), as loop.paused_until_us
HELD_US = 1 << 62


class Flight:
    """One control-mode flight of ``session`` (mavobs.companion.session.Session): its
    outcome goes to the session's ``flight_faults``, ``taken_over``, ``interrupted``,
    ``terminated`` and ``result``. ``ground_z``: model-frame height of the take-off ground
    (m); ``airborne``: above it by AIRBORNE_M since; ``mission_held``: the mission waits for
    our control mode (loop.paused_until_us is HELD_US)."""

    def __init__(self, session):
        self.session = session
        self.ground_z: float | None = None
        self.airborne = False
        self.mission_held = False

    def control(self) -> None:
        s = self.session
        dialect = s.dialect
        dialect.setup(s)
        flying = False
        if s.loop.last_meas is not None:
            self.ground_z = float(s.loop.last_meas.values[S.Z])
        s.watch.our_modes = dialect.setup_modes | dialect.control_modes
        try:
            dialect.arm(s)
            flying = True
            # from the first HEARTBEAT showing it armed in our mode, another mode or a disarm
            # is someone else's (a pilot's RC switch, a second GCS, a failsafe)
            s.watch.state = "armed" if s.ap_armed and s.ap_mode in s.watch.our_modes else "waiting"
            s.event("armed")
            dialect.takeoff(s)
            self.fly()
            s.watch.state = None
        except TakenOver as exc:
            # the vehicle is someone else's now: no setpoint, no LAND, no disarm
            s.watch.state = None
            s.loop.stop_control()
            flying = False
            s.taken_over = str(exc)
            self.fault(str(exc))
        except KeyboardInterrupt as exc:
            s.watch.state = None
            s.loop.stop_control()
            s.interrupted = True
            if isinstance(exc, Terminated):
                s.terminated = True
                s.term_signal = exc.signum
                s.event(f"terminated ({exc.name}): landing and disarming before exit")
            else:
                s.event("interrupted: landing and disarming before exit")
        finally:
            s.watch.state = None
            self.mission_held = False
            s.loop.stop_control()
            if s.gusts.on and s.gusts.param is not None:
                s.gusts.set(s.link, False)
            if flying and s.health.link_lost:
                self.land_blind()
            elif flying:
                self.land()

    def fly(self) -> None:
        s = self.session
        opts = s.opts
        s.gusts.align(s.loop)
        s.loop.start_control()
        s.setpoints.reset()
        held = s.ap_mode not in s.dialect.control_modes
        if held:
            # not yet in our mode (PX4: OFFBOARD comes on the stream): level hover setpoints
            # until it is, then the settle and the mission
            self.mission_held = True
            s.loop.paused_until_us = HELD_US
        s.health.watch_streams = True
        # raise the telemetry rate only now: the first setpoints lock a lock-stepped autopilot
        # to us, so the faster stream cannot flood the link (acks are awaited while setpoints
        # keep flowing through dispatch)
        s.streams.request(s.link, quiet=True, on_other=s.dispatch)
        if held:
            s.dialect.enter_control(s)
            s.watch.our_modes = s.dialect.control_modes
            self.mission_held = False
            s.loop.paused_until_us = s.loop.last_meas.t_us + int(s.loop.config.settle_s * 1e6)
        m0 = s.loop.last_meas
        # the start wait counts from the answered request: its resends are paced in wall time,
        # and a lock-stepped autopilot on a lossy link ran 10 s of telemetry time meanwhile
        # (CI: "still too sparse" 0.45 s after the request was answered)
        planned_us = m0.t_us
        total = s.loop.mission.total_duration_s(m0.values[S.POS], float(m0.values[S.PSI]))
        # the mission ends itself (mission_done); its planned length from here, plus a margin
        # (the settle moves the start a little, and a waypoint leg with it), is a backstop;
        # --duration cuts it exactly
        end_s = total + 0.5
        if opts.duration_s is not None and opts.duration_s < total:
            total = end_s = opts.duration_s
        s.event(f"control: {opts.observer} + {opts.controller}, SET_ATTITUDE_TARGET at "
                f"{opts.rate_hz:g} Hz, mission {opts.mission} ({total:.1f} s)")
        wall_end = s.clock.now_s() + 3.0 * total + 30.0
        # the mission clock starts when the settle ends (loop.t_ctrl0_us moves there; later
        # than planned when the telemetry was too sparse to fly on meanwhile, e.g. a lost rate
        # request): the end is taken from it on every pass, so a late start never cuts it short
        while ((s.loop.mission_pending
                or s.loop.last_meas.t_us < s.loop.t_ctrl0_us + int(end_s * 1e6))
               and not s.loop.mission_done):
            if s.loop.gave_up:
                self.fault("control given up after repeated observer faults: landing")
                break
            if s.loop.lost_track is not None:
                self.fault(s.loop.lost_track + " (--max-track-error): landing")
                break
            if self.ground_contact():
                break
            if (s.loop.mission_pending
                    and s.loop.last_meas.t_us > planned_us + int(START_WAIT_S * 1e6)):
                self.fault(f"telemetry still too sparse to fly on {START_WAIT_S:g} s after "
                           f"control start ({s.meas_rate.hz():.0f} Hz, "
                           f"{s.telemetry_hz:g} Hz asked for): landing")
                break
            if s.clock.now_s() > wall_end:
                raise UserError(f"mission took more than {3.0 * total + 30.0:.0f} s of wall time")
            s.pump_once()
        s.loop.stop_control()
        s.result.control_t0_s = s.loop.t_ctrl0_us * 1e-6
        s.event(f"mission {'stopped' if s.flight_faults else 'done'} at "
                f"t={s.loop.last_meas.t_us * 1e-6:.2f} s")

    def fault(self, text: str) -> None:
        """A fault that fails the flight (non-zero exit, listed under faults). We land after
        it, so the autopilot's own reaction (a crash detector's disarm) is no take-over."""
        s = self.session
        s.watch.state = None
        s.flight_faults.append(text)
        s.event(text)

    def ground_contact(self) -> bool:
        """Ground contact while the mission is airborne (once it has been above AIRBORNE_M):
        a crash, reported as a flight fault; the session then lands (disarms on the ground)."""
        s = self.session
        m = s.loop.last_meas
        if m is None or self.ground_z is None or not np.isfinite(m.values[S.Z]):
            return False
        h = float(m.values[S.Z]) - self.ground_z
        if h > AIRBORNE_M:
            self.airborne = True
        vz = float(m.values[S.VZ])
        loop = s.loop
        flown = loop.flown_by_us
        # contact while we fly it, or an impact (descending faster than CRASH_VZ_M_S) at any
        # time; found resting on the ground after a link fault (the autopilot's own GUID_TIMEOUT
        # flew it meanwhile) is reported, and the mission goes on (control resumes and climbs)
        if self.airborne and h < GROUND_CONTACT_M and not (flown or vz < -CRASH_VZ_M_S):
            self.airborne = False
            s.event(f"on the ground at t={m.t_us * 1e-6:.2f} s after a link fault "
                    f"({h:+.2f} m above the take-off point): the mission goes on")
            return False
        if self.airborne and h < GROUND_CONTACT_M:
            self.fault(f"crash: ground contact at t={m.t_us * 1e-6:.2f} s during mission "
                       f"phase {s.phase_name} ({h:+.2f} m above the take-off point, "
                       f"vz {vz:+.1f} m/s): landing")
            return True
        return False

    def land_blind(self) -> None:
        """The link is lost while flying: nothing we ask can be answered, so LAND is sent once
        without waiting (it may still get through a link that died one way) and the vehicle is
        left to the autopilot, whose GUID_TIMEOUT levels it and whose own failsafes act."""
        s = self.session
        try:
            s.dialect.send_mode_once(s.link, s.dialect.land_mode)
        except OSError:
            pass
        s.event(f"link lost while flying: {s.dialect.land_mode} sent once, unacknowledged; "
                f"the vehicle is the autopilot's now ({s.dialect.lost_text}, then its own "
                "failsafes)")

    def land(self) -> None:
        s = self.session
        s.phase_name = "land"
        link = s.link
        # the set-up rate again, without waiting for acks: the landing comes first (up to 15 s
        # of acked requests on a lossy link used to delay it, after a fault too). On every way
        # here (mission end, fault, Ctrl-C): after a Ctrl-C the flight rate stayed on, and a
        # lock-stepped emulator free-running in LAND at 50x sent 100 Hz of telemetry time,
        # ~5,000 messages a second, past which the parameter restores' echoes were not seen
        # in their six tries (a CI-like run at load 10: "parameters restored" missing)
        s.streams.drop_to(link, SETUP_HZ)
        land_acked = False
        try:
            s.watch.state = "land"
            # an accepted DO_SET_MODE means ArduCopter is in LAND already (set_mode is done
            # before the ACK); the HEARTBEAT that shows it can come up to a second later
            land_acked = s.dialect.set_mode(s, s.dialect.land_mode)
            if (not land_acked
                    and rq.command_long(link, mavlink2.MAV_CMD_NAV_LAND, on_other=s.dispatch)
                    != mavlink2.MAV_RESULT_ACCEPTED):
                s.event("LAND refused or unanswered (mode and MAV_CMD_NAV_LAND): waiting to see "
                        "the vehicle come down anyway")
            else:
                s.event("landing")
            z0 = s.loop.last_meas.values[S.Z] if s.loop.last_meas is not None else 0.0
            t_land0 = s.loop.last_meas.t_us if s.loop.last_meas is not None else 0
            hb0 = s._hb_count

            def down():
                m = s.loop.last_meas
                # only a HEARTBEAT sent after the landing began counts: the one before may
                # predate our own arming (HEARTBEATs come at 1 Hz)
                if s._disarmed_since(hb0):
                    return True
                if m is None:
                    return False
                # landed: near the ground and still for a while (or the autopilot disarmed)
                return (m.t_us - t_land0 > 2e6 and abs(m.values[S.VZ]) < 0.05
                        and m.values[S.Z] < min(z0, 0.0) + 0.3 + 0.1 * abs(z0))
            while True:
                try:
                    s.pump_until(down, self.landing_timeout_s(z0), "landing")
                    if not s._disarmed_since(hb0):
                        s.dialect.disarm_on_the_ground(s)
                    break
                except KeyboardInterrupt as exc:
                    if s.interrupted:
                        raise
                    # the first Ctrl-C came while landing: keep landing (exit 130 after)
                    s.interrupted = True
                    s.terminated = isinstance(exc, Terminated)
                    if s.terminated:
                        s.term_signal = exc.signum
                    s.event("interrupted: still landing, waiting for disarm before exit "
                            "(Ctrl-C again leaves the vehicle in LAND mode)")
            crashed = any(f.startswith("crash") for f in s.flight_faults)
            s.event("landed and disarmed" + (" after a crash" if crashed else
                                             " after a flight fault" if s.flight_faults else ""))
            s.dialect.after_landing(s)
        except TakenOver as exc:
            s.taken_over = str(exc)
            self.fault(str(exc))
        except KeyboardInterrupt:
            land = s.dialect.land_mode
            in_land = s.ap_mode == land or (land_acked and s.ap_mode in s.watch.our_modes)
            s.event(f"interrupted again: leaving the vehicle in {land} mode" if in_land
                    else f"interrupted again before {land} took effect: the vehicle is left in "
                    f"{s.ap_mode} (its {s.dialect.lost_text} when our setpoints stop)")
        finally:
            s.watch.state = None

    def landing_timeout_s(self, z_m: float) -> float:
        """Wall time allowed for a landing from model-frame height ``z_m``: a minute, or three
        times what ArduCopter's LAND takes at its slowest (LAND_SPEED 0.5 m/s all the way)."""
        h = z_m - (self.ground_z if self.ground_z is not None else 0.0)
        return max(60.0, 3.0 * abs(h) / 0.5 if math.isfinite(h) else 60.0)

