"""The companion flies sim-vehicle's PX4 personality in lock-step (`sim-vehicle --autopilot px4
--lockstep`, a subprocess) over UDP loopback: every observer with backstepping and with SMC,
hold then helix in OFFBOARD, scored against the emulator's truth with the GUIDED flights'
bounds (tests/companion/test_e2e_flight.py); and PX4's offboard-loss failsafe when the
companion stops answering (SIGSTOP): dropped from lock-step after --lockstep-timeout, then
COM_OF_LOSS_T in simulated time, a take-over for the companion (exit 5).

In lock-step PX4's 1 s offboard-loss rule is simulated time: a companion starved of CPU only
slows the flight down, so these flights keep PX4's COM_OF_LOSS_T (the real-time flights of
test_e2e_px4_offboard.py raise it to 5 s and fly at half speed to survive a loaded machine).
"""

import re
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mavobs.companion.report import Console
from mavobs.companion.score import score_run
from mavobs.companion.session import Session, SessionOptions
from mavobs.companion.simproc import SimProcess, free_udp_port, start_beside
from mavobs.controllers import CONTROLLERS
from mavobs.mavlink.link import open_link
from mavobs.model import state as S
from mavobs.observers import OBSERVERS

from .mavobs_proc import finish, kill, read_until, spawn
from .test_e2e_flight import EST_POS_M, EST_VEL_M_S, MAX_FAULTS, TRACK_M

pytestmark = pytest.mark.e2e

OFFBOARD_CM = 6 << 16
POSCTL_CM = 3 << 16
#: wall seconds the emulator waits for an answer before it drops the companion from lock-step
#: (as tests/companion/flight.py: a companion starved of CPU for a second on a loaded box is
#: not dropped; a healthy run never waits that long)
LOCKSTEP_TIMEOUT_S = 3.0
#: the offboard-loss test's: shorter (the frozen companion is dropped sooner), still longer than
#: a loaded machine starves a companion before the freeze
LOSS_TIMEOUT_S = 2.0


def _modes(truth):
    """custom_mode values in the truth CSV, in order (repeats dropped), and the last armed flag."""
    import csv
    seen, armed = [], None
    with open(truth) as f:
        for row in csv.DictReader(f):
            try:
                cm, arm = int(float(row["mode"])), int(float(row["armed"]))
            except (TypeError, ValueError):
                continue             # the line the emulator is writing now
            if not seen or seen[-1] != cm:
                seen.append(cm)
            armed = arm
    return seen, armed


def sim_args(port, truth, extra=()):
    return ["--autopilot", "px4", "--lockstep", "--offboard-port", str(port), "--offboard-local-port", "0",
            "--gcs-port", "0", "--seed", "7", "--truth", str(truth), "--truth-rate", "100", *extra]


def fly_px4(out_dir, observer, controller, mission="hold@2+helix@5"):
    """One flight, the companion in-process (as the GUIDED flights' ``fly``): its socket bound
    and its kernels ready before the emulator starts (start_beside), the emulator stopped."""
    out_dir = Path(out_dir)
    truth, log, sim_log = out_dir / "truth.csv", out_dir / "run.csv", out_dir / "sim.log"
    port = free_udp_port()
    sim = SimProcess(sim_args(port, truth, ["--lockstep-timeout", str(LOCKSTEP_TIMEOUT_S)]), port=port,
                     log_path=str(sim_log), udp=False, hold=True)
    opts = SessionOptions(url=sim.url, observer=observer, controller=controller, mission=mission,
                          control=True, log=str(log), quiet=True, heartbeat_timeout_s=20.0)
    console = Console(quiet=True)
    session = Session(opts, console=console)
    link = open_link(sim.url)
    try:
        session.link = link
        try:
            start_beside(session, sim, link)
            session.peer_alive = sim.alive
            result = session.run()
        finally:
            sim.stop()
    finally:
        link.close()
    sc = score_run(str(log), str(truth), phases=result.phases)
    return session, result, sc, console.events, truth, sim_log


@pytest.mark.parametrize("controller", ["backstepping", "smc"])
@pytest.mark.parametrize("observer", list(OBSERVERS))
def test_hold_and_helix_in_offboard_lockstep(tmp_path, observer, controller):
    if controller not in CONTROLLERS:
        pytest.skip(f"controller {controller} not built yet")
    session, result, sc, events, truth, sim_log = fly_px4(tmp_path, observer, controller)
    text = "\n".join(events)
    assert result.exit_code == 0, text + Path(sim_log).read_text()[-3000:]
    assert any(e.startswith("mode OFFBOARD (seen in the HEARTBEAT)") for e in events), text
    assert "landed and disarmed" in events and "parameters restored" in events, text
    modes, armed = _modes(truth)
    assert OFFBOARD_CM in modes and armed == 0, [hex(m) for m in modes]
    st = session.loop.stats
    assert st.setpoints > 300
    assert st.control_faults <= MAX_FAULTS[controller], text
    tr = sc.phase_track
    print(f"PX4 LOCKSTEP {observer}-{controller} hold {np.round(tr.get('hold'), 3)} helix "
          f"{np.round(tr.get('helix'), 3)} est pos {np.round(sc.est_rms[S.POS], 3)} vel "
          f"{np.round(sc.est_rms[S.VEL], 3)} faults {st.control_faults}")
    assert set(tr) == {"hold", "helix"}, tr
    for phase in ("hold", "helix"):
        assert np.all(tr[phase] < TRACK_M[controller, phase]), (phase, tr[phase])
    assert np.max(sc.est_rms[S.POS]) < EST_POS_M, sc.est_rms
    assert np.max(sc.est_rms[S.VEL]) < EST_VEL_M_S, sc.est_rms
    # PX4's 1 s offboard-loss rule never fired: the emulator waited for every answer
    assert "Failsafe activated" not in Path(sim_log).read_text()


def test_offboard_loss_in_lockstep_the_companion_dropped_then_com_of_loss_t_a_take_over(tmp_path):
    """docs/lockstep.md rule 4 for PX4: the companion frozen (SIGSTOP) mid-hold stops answering;
    after --lockstep-timeout (wall) the emulator drops it and free-runs, and PX4's COM_OF_LOSS_T
    (1 s, simulated) then falls back to Position mode; thawed, the companion sees the mode change
    as a take-over (exit 5) and commands nothing."""
    port = free_udp_port()
    truth, sim_log = tmp_path / "truth.csv", tmp_path / "sim.log"
    with open(sim_log, "w") as log_f:
        import subprocess
        sim = subprocess.Popen([sys.executable, "-m", "sim_vehicle", *sim_args(port, truth, ["--lockstep-timeout", str(LOSS_TIMEOUT_S)])],
                               stdout=log_f, stderr=subprocess.STDOUT)
        try:
            p = spawn([sys.executable, "-m", "mavobs", "run", "--connect", f"udpin:127.0.0.1:{port}",
                       "--observer", "hgo", "--controller", "backstepping", "--arm", "--mission", "hold@600",
                       "--log", str(tmp_path / "run.csv"), "--heartbeat-timeout", "60", "--quiet"])
            lines = []
            try:
                assert read_until(p, lines, "mission phase hold", 120), "".join(lines)
                time.sleep(0.5)
                p.send_signal(signal.SIGSTOP)
                # the emulator waits LOSS_TIMEOUT_S (wall), then free-runs: PX4 falls back
                # 1.08 s (simulated) after the last setpoint
                deadline = time.monotonic() + 30.0
                while time.monotonic() < deadline and "Failsafe activated" not in sim_log.read_text():
                    time.sleep(0.1)
                time.sleep(0.5)
                p.send_signal(signal.SIGCONT)
                out, err = finish(p, 60)
                # thawed, the companion sends nothing more (PX4, its intention still OFFBOARD,
                # would re-enter OFFBOARD on a setpoint of its backlog)
                deadline = time.monotonic() + 20.0
                while time.monotonic() < deadline and _modes(truth)[0][-1] != POSCTL_CM:
                    time.sleep(0.2)
            except BaseException:
                p.send_signal(signal.SIGCONT)
                kill(p)
                raise
        finally:
            sim.send_signal(signal.SIGINT)
            try:
                sim.wait(10)
            except subprocess.TimeoutExpired:
                sim.kill()
                sim.wait()
    text = "".join(lines) + out
    log = sim_log.read_text()
    assert p.returncode == 5, text + err + log[-3000:]
    assert "PX4's offboard-loss failsafe has the vehicle" in text, text
    # the fallback 1.08 s of simulated time after the last setpoint the emulator had (COM_OF_LOSS_T
    # 1 s + PX4's latency; the frame it waited on came 20 ms after that setpoint's), whatever the
    # wall time the companion stayed frozen
    fs = re.search(r"t=([0-9.]+)s offboard signal lost: switching to Position", log)
    assert fs, log
    drops = [d for d in re.finditer(rf"t=([0-9.]+)s lock-step peer silent for {LOSS_TIMEOUT_S:g} s after "
                                    r"frame t=([0-9.]+)s: dropped, free-running", log)
             if float(d.group(1)) <= float(fs.group(1))]
    assert drops, log
    assert 1.03 <= float(fs.group(1)) - float(drops[-1].group(2)) <= 1.08, (drops[-1].group(0), fs.group(0))
    modes, armed = _modes(truth)
    assert modes[-1] == POSCTL_CM and armed == 1, [hex(m) for m in modes]
    assert OFFBOARD_CM not in modes[modes.index(POSCTL_CM):], [hex(m) for m in modes]
    assert "parameters restored" in text and "Traceback" not in text + err
