"""Every exit path of the GUIDED dialect, in its PX4 OFFBOARD twin, end to end: `mavobs run
--arm` as a child process over real UDP loopback against a scripted PX4 (FakePX4 in a thread:
PX4 1.16's mode, arming, OFFBOARD and failsafe rules; a vehicle that climbs, holds and
descends). Ctrl-C and SIGTERM land in AUTO.LAND and wait for the disarm (exit 130 / 143); a
pilot's mode change and PX4's own offboard-loss fallback are take-overs (exit 5, nothing
commanded after); link loss sends AUTO.LAND once (exit 3); control lost lands (exit 4)."""

import signal
import sys
import threading

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from mavobs.companion.simproc import free_udp_port

from .fake_autopilot import FakePX4, serve_px4
from .mavobs_proc import finish, kill, read_until, spawn

pytestmark = pytest.mark.e2e

AUTO_LAND = (4.0, 6.0)


class Px4Thread:
    """FakePX4 on a free port, its offboard-loss fallback off unless asked for (``fallback_s``):
    a loaded machine can stall the companion for more than PX4's 1.45 s, and the tests of the
    other exits must not meet the failsafe's take-over instead."""

    def __init__(self, **kw):
        kw.setdefault("fallback_s", 1e9)
        self.port = free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{self.port}", source_system=1,
                                               source_component=1)
        self.px4 = FakePX4(self.conn, **kw)
        self.stop = threading.Event()
        self.th = threading.Thread(target=serve_px4, args=(self.px4, self.stop), daemon=True)

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(5)
        self.conn.close()

    def lands(self):
        return [m for m in self.px4.received if m.get_type() == "COMMAND_LONG"
                and m.command == mavlink2.MAV_CMD_DO_SET_MODE and (m.param2, m.param3) == AUTO_LAND]


def _run(ap, mission="hold@600", extra=()):
    return spawn([sys.executable, "-m", "mavobs", "run", "--connect", f"udpin:127.0.0.1:{ap.port}",
                  "--quiet", "--arm", "--mission", mission, "--observer", "hgo",
                  "--controller", "backstepping", *extra])


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_in_offboard_lands_in_auto_land_and_waits_for_the_disarm(sig, code):
    with Px4Thread() as ap:
        p = _run(ap)
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
            p.send_signal(sig)
            out, err = finish(p, 60)
        except BaseException:
            kill(p)
            raise
        px4 = ap.px4
        text = "".join(lines) + out
        assert p.returncode == code, text + err
        assert "landing and disarming before exit" in text and "landed and disarmed" in text, text
        assert len(ap.lands()) >= 1 and not px4.armed
        assert "parameters restored" in text and abs(px4.params["MIS_TAKEOFF_ALT"] - 2.5) < 1e-6
        assert "Traceback" not in text + err


@pytest.mark.parametrize("how", ["pilot", "failsafe"])
def test_leaving_offboard_is_a_take_over_nothing_commanded_after(how):
    kw = (dict(pilot_at_s=(3.0, "POSCTL")) if how == "pilot"
          else dict(silent_from_s=3.0, silent_for_s=2.5, fallback_s=1.45))
    with Px4Thread(**kw) as ap:
        p = _run(ap)
        lines = []
        try:
            out, err = finish(p, 120)
        except BaseException:
            kill(p)
            raise
        px4 = ap.px4
        text = "".join(lines) + out
        assert p.returncode == 5, text + err
        if how == "pilot":
            assert "pilot took over (mode POSCTL)" in text and "left in POSCTL" in text, text
        else:       # the fallback's HEARTBEAT after our silence: the failsafe, named
            assert "telemetry stale" in text and "COM_OF_LOSS_T" in text, text
            assert "PX4's offboard-loss failsafe has the vehicle (mode POSCTL)" in text, text
        assert not ap.lands() and px4.armed and px4.mode == FakePX4.POSCTL
        assert "parameters restored" in text and "Traceback" not in text + err


def test_link_loss_in_offboard_sends_auto_land_once_and_exits_3():
    with Px4Thread(silent_from_s=3.0, silent_for_s=600.0, mute_all=True, fallback_s=1e9) as ap:
        p = _run(ap, extra=["--link-timeout", "3"])
        try:
            out, err = finish(p, 120)
        except BaseException:
            kill(p)
            raise
        text = out + err
        assert p.returncode == 3, text
        assert "link lost while flying: AUTO.LAND sent once" in out, text
        assert "MIS_TAKEOFF_ALT (was 2.5) left as we set them" in out, text
        assert len(ap.lands()) == 1 and "Traceback" not in text


def test_control_lost_in_offboard_lands_with_a_flight_fault():
    """The vehicle drifts north at 0.4 m/s whatever it is told: beyond --max-track-error for
    2 s, the companion gives the flight up and lands (exit 4)."""
    with Px4Thread(drift_m_s=0.4) as ap:
        p = _run(ap)
        try:
            out, err = finish(p, 120)
        except BaseException:
            kill(p)
            raise
        text = out + err
        assert p.returncode == 4, text
        assert "--max-track-error" in out and "landed and disarmed after a flight fault" in out, text
        assert len(ap.lands()) >= 1 and not ap.px4.armed and "Traceback" not in text
