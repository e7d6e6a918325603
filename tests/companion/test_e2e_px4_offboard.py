"""`mavobs run --arm` flies sim-vehicle's PX4 personality (`sim-vehicle --autopilot px4`, real
time, a subprocess) in OFFBOARD over real UDP loopback, as a user flies PX4 SITL: HEARTBEAT
autopilot 12, arm in Hold, take-off to MIS_TAKEOFF_ALT, a second of setpoints, OFFBOARD (seen in
the HEARTBEAT), the mission, AUTO.LAND, the land detector's disarm. Scored against the
emulator's truth. Then the two ways PX4 leaves OFFBOARD under us: a pilot's (GCS) mode change,
and its own offboard-loss failsafe when our stream stops (the companion frozen with SIGSTOP);
both are take-overs (exit 5, nothing commanded after); and a Ctrl-C, which lands in AUTO.LAND
(exit 130)."""

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from mavobs.companion.score import score_run
from mavobs.companion.simproc import free_udp_port

from .mavobs_proc import finish, kill, read_until, spawn

pytestmark = pytest.mark.e2e

OFFBOARD_CM = 6 << 16
POSCTL_CM = 3 << 16
AUTO_LAND_CM = 4 << 16 | 6 << 24
HOLD_CM = 4 << 16 | 3 << 24


class Px4Sim:
    """``sim-vehicle --autopilot px4`` on free ports: its offboard link sends to ``port`` (where
    the companion listens), its ground-station link to ``gcs_port``."""

    def __init__(self, tmp_path, extra=()):
        self.port, self.gcs_port = free_udp_port(), free_udp_port()
        self.truth = Path(tmp_path) / "truth.csv"
        self.log_path = Path(tmp_path) / "sim.log"
        self.argv = [sys.executable, "-m", "sim_vehicle", "--autopilot", "px4",
                     "--offboard-port", str(self.port), "--offboard-local-port", "0",
                     "--gcs-port", str(self.gcs_port), "--gcs-local-port", "0", "--seed", "7",
                     "--truth", str(self.truth), "--truth-rate", "100", *extra]
        self.url = f"udpin:127.0.0.1:{self.port}"
        self.p = None

    def __enter__(self):
        self._log = open(self.log_path, "w")
        self.p = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT)
        return self

    def __exit__(self, *exc):
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self._log.close()

    def modes(self):
        """custom_mode values in the truth, in order (repeats dropped), and the last armed flag."""
        import csv
        seen, armed = [], None
        with open(self.truth) as f:
            for row in csv.DictReader(f):
                try:
                    cm = int(float(row["mode"]))
                    int(float(row["armed"]))
                except (TypeError, ValueError):
                    continue             # the line the emulator is writing now
                if not seen or seen[-1] != cm:
                    seen.append(cm)
                armed = int(float(row["armed"]))
        return seen, armed


class Gcs:
    def __init__(self, port):
        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250,
                                            source_component=190)

    def set_mode(self, main, sub=0, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.m.mav.heartbeat_send(6, 8, 0, 0, 4)
            self.m.mav.command_long_send(1, 1, 176, 0, 1, main, sub, 0, 0, 0, 0)
            ack = self.m.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
            if ack is not None and ack.command == 176:
                return ack.result
        return None

    def param_set(self, name, value, timeout=60.0):
        """PARAM_SET until its echo carries ``value`` (the emulator may still be starting)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.m.mav.heartbeat_send(6, 8, 0, 0, 4)
            self.m.mav.param_set_send(1, 1, name.encode(), float(value), 9)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                pv = self.m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
                if pv is not None and pv.param_id == name and abs(pv.param_value - value) < 1e-6:
                    return True
        return False

    def close(self):
        self.m.close()


def _run(sim, observer, controller, mission, log, extra=()):
    return spawn([sys.executable, "-m", "mavobs", "run", "--connect", sim.url, "--observer", observer,
                  "--controller", controller, "--arm", "--mission", mission, "--log", str(log),
                  "--heartbeat-timeout", "60", "--quiet", *extra])


def _phases(text):
    return [(m.group(1), float(m.group(2)))
            for m in re.finditer(r"mission phase (\w+) \(.*?\) at t=([0-9.]+) s", text)]


#: COM_OF_LOSS_T (s) for the flights scored on their tracking: PX4's 1 s is PX4's rule, tested
#: below, but a CI box at load 10 on 2 cores descheduled a companion or the emulator for over a
#: second and PX4 fell back to Position mid-flight (a take-over, exit 5). These flights measure
#: tracking, so their emulator waits longer
SCORED_LOSS_T_S = 5.0
#: and their emulator runs at half speed: PX4 runs in real time only (no lock-step), and at
#: load 8-10 with two flights at once (each companion ~17 % of a core, each emulator ~30 %) the
#: setpoints of a real-time flight came late enough to crash it 2 s into the mission in 3 of 4
#: flights; in slow motion the same stall costs half the simulated time
SCORED_SPEEDUP = 0.5


def _fly(tmp_path, observer, controller, mission, extra=()):
    log = tmp_path / "run.csv"
    with Px4Sim(tmp_path, ["--speedup", str(SCORED_SPEEDUP)]) as sim:
        gcs = Gcs(sim.gcs_port)
        try:
            assert gcs.param_set("COM_OF_LOSS_T", SCORED_LOSS_T_S), "the emulator took no COM_OF_LOSS_T"
        finally:
            gcs.close()
        p = _run(sim, observer, controller, mission, log, extra)
        try:
            out, err = finish(p, 400)
        except BaseException:
            kill(p)
            raise
    text = out + err
    return p.returncode, text, sim, log


def test_the_hold_takes_off_enters_offboard_holds_lands_and_disarms(tmp_path):
    """The issue's done-when command (mavobs run ... --observer smo --controller backstepping
    --arm --mission hold --duration 40), the emulator in slow motion (SCORED_SPEEDUP)."""
    rc, text, sim, log = _fly(tmp_path, "smo", "backstepping", "hold", ["--duration", "40"])
    assert rc == 0, text
    assert "mode OFFBOARD (seen in the HEARTBEAT)" in text and "landed and disarmed" in text, text
    assert "parameters restored" in text and "Traceback" not in text
    modes, armed = sim.modes()
    assert OFFBOARD_CM in modes and armed == 0, [hex(m) for m in modes]
    # disarmed, PX4 goes back to OFFBOARD (the last armable mode asked), where the next arm
    # is refused: the companion asks Hold
    assert "mode Hold asked after the disarm" in text and modes[-1] == HOLD_CM, [hex(m) for m in modes]
    assert re.search(r"faults +none", text), text                # asking Hold is no fault
    sc = score_run(str(log), str(sim.truth), phases=_phases(text))
    tr = sc.phase_track["hold"]
    sel = sc.controlled & np.isfinite(sc.ref[:, 0])
    worst = float(np.max(np.linalg.norm(sc.truth[sel][:, :3] - sc.ref[sel], axis=1)))
    after = float(re.search(r"after ([0-9.]+) s of setpoints", text).group(1))
    print(f"PX4 HOLD smo+backstepping: track rms {np.round(tr, 3)} m, worst {worst:.3f} m, "
          f"OFFBOARD after {after:.2f} s of setpoints, exit {rc}")
    assert worst < 0.5, worst
    assert np.all(tr < 0.15), tr


# a few observers with each controller (the GUIDED flights cover every observer): bounds are
# the GUIDED ones widened for a real-time emulator on a loaded machine
HELIX_TRACK_M = {"backstepping": (0.2, 0.2, 0.2), "smc": (0.3, 0.3, 0.9)}


@pytest.mark.parametrize("observer,controller", [("hgo", "smc"), ("ekbf", "backstepping")])
def test_hold_then_helix_in_offboard(tmp_path, observer, controller):
    rc, text, sim, log = _fly(tmp_path, observer, controller, "hold@2+helix@8")
    # the servo inputs through the layout PX4's control allocation (CA_ROTORn_*) describes
    assert "CA_ROTOR0..3 (+90 deg CW, -90 deg CW, +0 deg CCW, +180 deg CCW): servo inputs " \
        "through the 'plus' layout" in text, text
    assert rc == 0, text
    assert "landed and disarmed" in text and "Traceback" not in text
    assert re.search(r"hover throttle +[0-9.]+ \(MPC_THR_HOVER\) -> [0-9.]+ refined", text), text
    sc = score_run(str(log), str(sim.truth), phases=_phases(text))
    tr = sc.phase_track
    print(f"PX4 HELIX {observer}+{controller}: hold {np.round(tr.get('hold'), 3)} helix "
          f"{np.round(tr.get('helix'), 3)} est pos {np.round(sc.est_rms[:3], 3)}")
    assert set(tr) == {"hold", "helix"}, tr
    assert np.all(tr["helix"] < HELIX_TRACK_M[controller]), tr


def test_a_pilots_mode_change_out_of_offboard_leaves_the_vehicle_to_the_pilot(tmp_path):
    with Px4Sim(tmp_path) as sim:
        gcs = Gcs(sim.gcs_port)
        p = _run(sim, "hgo", "backstepping", "hold@600", tmp_path / "run.csv")
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
            time.sleep(1.0)
            assert gcs.set_mode(3) == 0                    # POSCTL, from the ground station
            out, err = finish(p, 30)
        except BaseException:
            kill(p)
            raise
        finally:
            gcs.close()
    text = "".join(lines) + out
    assert p.returncode == 5, text + err
    assert "pilot took over (mode POSCTL)" in text and "landing" not in text.split("pilot took over")[1]
    modes, armed = sim.modes()
    assert modes[-1] == POSCTL_CM and armed == 1, [hex(m) for m in modes]     # flying, the pilot's
    assert "parameters restored" in text and "Traceback" not in text + err


def test_the_offboard_loss_failsafe_when_our_stream_stops_is_a_take_over(tmp_path):
    """The companion frozen (SIGSTOP) for 3 s mid-hold: no setpoint for COM_OF_LOSS_T, PX4 falls
    back to Position mode by itself, its user intention still OFFBOARD (a setpoint would put it
    back in OFFBOARD: docs/px4_sitl_check.md, where a real PX4 climbed 4.3 m on a thawed
    companion's backlog); thawed, the companion sends nothing more and names the failsafe."""
    with Px4Sim(tmp_path) as sim:
        p = _run(sim, "hgo", "backstepping", "hold@600", tmp_path / "run.csv")
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
            time.sleep(1.0)
            p.send_signal(signal.SIGSTOP)
            time.sleep(3.0)
            p.send_signal(signal.SIGCONT)
            out, err = finish(p, 60)
            time.sleep(3.0)                 # HEARTBEATs at 1 Hz: a re-entry would show by now
        except BaseException:
            p.send_signal(signal.SIGCONT)
            kill(p)
            raise
    text = "".join(lines) + out
    assert p.returncode == 5, text + err
    assert re.search(r"no setpoint sent for [0-9.]+ s .*longer than COM_OF_LOSS_T 1 s: PX4's "
                     r"offboard-loss failsafe has the vehicle", text), text
    modes, armed = sim.modes()
    assert modes[-1] == POSCTL_CM and armed == 1, [hex(m) for m in modes]
    fell = modes.index(POSCTL_CM)
    assert OFFBOARD_CM not in modes[fell:], [hex(m) for m in modes]    # no stale re-entry
    assert "Failsafe activated" in sim.log_path.read_text()
    assert "parameters restored" in text and "Traceback" not in text + err


def test_ctrl_c_in_offboard_lands_in_auto_land_and_waits_for_the_land_detectors_disarm(tmp_path):
    with Px4Sim(tmp_path) as sim:
        p = _run(sim, "hgo", "backstepping", "hold@600", tmp_path / "run.csv")
        lines = []
        try:
            assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
            time.sleep(1.0)
            p.send_signal(signal.SIGINT)
            out, err = finish(p, 90)
        except BaseException:
            kill(p)
            raise
    text = "".join(lines) + out
    modes, armed = sim.modes()
    assert p.returncode == 130, text + err
    assert "interrupted: landing and disarming before exit" in text and "landed and disarmed" in text, text
    assert AUTO_LAND_CM in modes and armed == 0, [hex(m) for m in modes]
    assert "Disarmed by landing" in sim.log_path.read_text()
    assert "parameters restored" in text and "Traceback" not in text + err
