"""``kind = "flight"``: one case is one whole flight of ``mavobs run --arm`` against a lock-stepped
``sim-vehicle`` (two processes on the worker, over UDP loopback): take-off, the mission, landing,
scored against the emulator's truth (:func:`mavobs.companion.score.score_run`).

The emulator is started through :class:`mavobs.companion.simproc.SimProcess` held before its
simulated time starts (``hold``) until the companion has bound its port, as ``mavobs demo``
starts it; it is ready to arm from boot (``--ekf-warmup 0``) so gusts and faults meet the flight
at the autopilot times the case names. Link faults (``loss``, ``delay_ms``, ``jitter_ms``,
``duplicate``, ``reorder``, ``corrupt``) are the emulator's, drawn from ``seed`` as its sensor
noise and turbulence are: a case is a function of its fields (docs/lockstep.md, rule 6, says
what of a lock-step flight still depends on the wall clock: when its set-up ends).

Metrics are those of every case (:mod:`mavobs.sweep.casemetrics`) over the controlled samples,
times counted from the first one; ``faults`` lists the companion's faults and flight faults and
a non-zero exit code with its outcome. Every process is bounded by ``timeout_s`` (wall) and
stopped when the case ends, however it ends.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from mavobs import config
from mavobs.sweep import casemetrics

#: wall seconds for the companion to bind its UDP port (its imports and start-up; 2-10 s on a
#: loaded 2-core machine)
BIND_TIMEOUT_S = 120.0
#: the emulator's wait for a lock-step answer (tests/companion/flight.py's choice: a companion
#: starved of CPU for 1 s at load 10 was dropped from lock-step once)
LOCKSTEP_TIMEOUT_S = 3.0
LINK_FAULTS = ("loss", "delay_ms", "jitter_ms", "duplicate", "reorder", "corrupt")


@dataclass(frozen=True)
class FlightCase:
    """One flight (see module docstring); autopilot times in seconds from boot."""

    seed: int = 0
    duration_s: float = 10.0
    vehicle: str = "ekbf_smc"
    observer: str = "hgo"
    observer_config: str = ""
    mask: str = ""
    controller: str = "backstepping"
    gains: str = ""
    mission: str = "hold"
    rate_hz: float = 50.0
    takeoff_alt_m: float = 2.0
    gust_n: float = 0.0
    gust_start_s: float = 15.0
    gust_duration_s: float = 5.0
    wind_m_s: float = 0.0
    wind_from_deg: float = 0.0
    turbulence_m_s: float = 0.0
    noise: bool = True
    loss: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    max_track_error_m: float = 1.0
    settle_tol_m: float = 0.1
    score_from_s: float = 0.0
    timeout_s: float = 600.0

    def __post_init__(self):
        from mavobs.experiments import common
        config.check_seed(self.seed, "seed")
        common.check_names([("observer", self.observer)], [("controller", self.controller)])
        if self.mask not in ("", "pose", "full"):
            raise ValueError(f"mask: choose pose or full (or leave it out), got {self.mask!r}")
        if "@" in self.mission:
            raise ValueError("mission: give the phases without @SECONDS (duration_s is the "
                             "mission's length)")
        common.check_ranges(self, {
            "duration_s": (0.1, 3600.0, "s"),
            "rate_hz": (1.0, 400.0, "Hz"),
            "takeoff_alt_m": (0.5, 100.0, "m"),
            "gust_n": (0.0, 100.0, "N (downward)"),
            "gust_start_s": (0.0, 1e5, "s"),
            "gust_duration_s": (0.0, 1e5, "s"),
            "wind_m_s": (0.0, 30.0, "m/s"),
            "wind_from_deg": (0.0, 360.0, "deg"),
            "turbulence_m_s": (0.0, 10.0, "m/s"),
            "loss": (0.0, 0.9, "(probability)"),
            "delay_ms": (0.0, 5000.0, "ms"),
            "jitter_ms": (0.0, 5000.0, "ms"),
            "duplicate": (0.0, 0.9, "(probability)"),
            "reorder": (0.0, 0.9, "(probability)"),
            "corrupt": (0.0, 0.9, "(probability)"),
            "max_track_error_m": (0.0, 1000.0, "m"),
            "settle_tol_m": (1e-6, 100.0, "m"),
            "score_from_s": (0.0, 3600.0, "s"),
            "timeout_s": (10.0, 86400.0, "s"),
        })


def sim_args(case: FlightCase, truth: str) -> list[str]:
    """The emulator's command line for ``case`` (its output port is SimProcess's)."""
    a = ["--lockstep", "--ekf-warmup", "0", "--seed", str(case.seed), "--vehicle", case.vehicle,
         "--truth", truth, "--truth-rate", "100", "--stream-rate", "0",
         "--lockstep-timeout", str(LOCKSTEP_TIMEOUT_S)]
    if case.gust_n:
        a += ["--gust", f"0,0,{case.gust_n!r},{case.gust_start_s!r}"
              + (f",{case.gust_duration_s!r}" if case.gust_duration_s > 0 else "")]
    if case.wind_m_s or case.turbulence_m_s:
        a += ["--wind", f"{case.wind_m_s!r},{case.wind_from_deg!r},{case.turbulence_m_s!r}"]
    if not case.noise:
        a += ["--no-noise"]
    for k in LINK_FAULTS:
        v = getattr(case, k)
        if v:
            a += [f"--{k.removesuffix('_ms')}", repr(v)]
    return a


def companion_args(case: FlightCase, url: str, log: str) -> list[str]:
    """``mavobs run`` for ``case`` in control mode, its JSON document on stdout."""
    a = ["run", "--connect", url, "--arm", "--observer", case.observer,
         "--controller", case.controller, "--vehicle", case.vehicle,
         "--mission", f"{case.mission}@{case.duration_s!r}", "--rate", repr(case.rate_hz),
         "--takeoff-alt", repr(case.takeoff_alt_m), "--log", log, "--json", "--quiet",
         "--heartbeat-timeout", "20", "--stale-timeout", "1.5",
         "--max-track-error", repr(case.max_track_error_m), "--gust", repr(case.gust_n)]
    if case.observer_config:
        a += ["--observer-config", case.observer_config]
    if case.gains:
        a += ["--gains", case.gains]
    if case.mask:
        a += ["--mask", case.mask]
    return a


def check(case: FlightCase) -> None:
    """Names, files and the mission checked in this process before anything starts."""
    from mavobs.companion.mission import parse_mission
    from mavobs.controllers import load_controller_config
    from mavobs.model.params import load_vehicle
    from mavobs.observers import make_observer

    veh = load_vehicle(case.vehicle)
    make_observer(case.observer, veh, mask=case.mask or None, config=case.observer_config or None)
    load_controller_config(case.controller, case.gains or None)
    parse_mission(f"{case.mission}@{case.duration_s!r}")


def _bound(port: int) -> bool:
    """True once someone (the companion) has bound UDP 127.0.0.1:port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return False
    except OSError:
        return True
    finally:
        s.close()


def _die_with_parent() -> None:
    """In the companion's child process (Linux): SIGTERM when its parent, the worker, dies
    (a worker killed mid-case must not leave a flight behind; SIGTERM lands and exits 143).
    Elsewhere nothing: the emulator stopping ends the companion's link within its timeout."""
    try:
        import ctypes
        import signal as _signal
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(_signal.SIGTERM), 0, 0, 0)     # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _stop(proc: subprocess.Popen | None) -> None:
    if proc is None or proc.poll() is not None:
        return
    try:
        proc.terminate()           # mavobs run: SIGTERM lands, disarms, exits 143
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=15)


def run(case: FlightCase) -> dict:
    """Fly ``case``; its metrics, faults and wall time (module docstring). Raises RuntimeError
    when the flight produced nothing to score (the row is then an error)."""
    from mavobs.companion.score import score_run
    from mavobs.companion.simproc import SimProcess
    from mavobs.model.state import POS

    t0 = time.perf_counter()
    deadline = time.monotonic() + case.timeout_s
    with tempfile.TemporaryDirectory(prefix="mavobs-sweep-") as tmp:
        truth, log = os.path.join(tmp, "truth.csv"), os.path.join(tmp, "companion.csv")
        out_path, err_path = os.path.join(tmp, "run.json"), os.path.join(tmp, "run.err")
        sim = SimProcess(sim_args(case, truth), log_path=os.path.join(tmp, "sim.log"), hold=True)
        comp = None
        try:
            sim.start()
            with open(out_path, "w") as fo, open(err_path, "w") as fe:
                comp = subprocess.Popen([sys.executable, "-m", "mavobs",
                                         *companion_args(case, sim.url, log)],
                                        stdout=fo, stderr=fe, stdin=subprocess.DEVNULL,
                                        start_new_session=True,
                                        preexec_fn=_die_with_parent if sys.platform == "linux"
                                        else None,
                                        env=dict(os.environ, PYTHONUNBUFFERED="1"))
            bind_by = time.monotonic() + BIND_TIMEOUT_S
            while not _bound(sim.port):
                if comp.poll() is not None or time.monotonic() > min(bind_by, deadline):
                    raise RuntimeError(f"mavobs run did not open {sim.url} (exit "
                                       f"{comp.poll()}): {_tail(err_path)}")
                time.sleep(0.05)
            while sim.poll() not in ("waiting", "ready"):
                sim.check_alive(RuntimeError)
                if time.monotonic() > deadline:
                    raise RuntimeError("sim_vehicle did not start within timeout_s")
                time.sleep(0.05)
            sim.go()
            try:
                rc = comp.wait(timeout=max(1.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                raise RuntimeError(f"the flight took longer than timeout_s = "
                                   f"{case.timeout_s:g} s (wall)") from None
        finally:
            _stop(comp)
            sim.stop()
        try:
            doc = json.loads(open(out_path).read())
        except (OSError, ValueError):
            raise RuntimeError(f"mavobs run exited {comp.returncode} without its JSON "
                               f"document: {_tail(err_path)}") from None
        faults = [str(f) for f in doc.get("faults", [])]
        faults += [str(f) for f in doc.get("flight_faults", []) if str(f) not in faults]
        if rc != 0:
            faults.append(f"exit {rc} ({doc.get('outcome', '?')})"
                          + (f": {doc['error']}" if doc.get("error") else ""))
        try:
            phases = [(p["name"], float(p["t_start_s"])) for p in doc.get("phases", [])]
            sc = score_run(log, truth, phases=phases)
        except Exception as exc:   # no log rows: the flight never got going
            if not faults:
                raise RuntimeError(f"nothing to score: {exc}") from None
            sc = None
    if sc is not None and sc.controlled.any():
        ctrl = sc.controlled
        t = sc.t - sc.t[ctrl][0]
        track = np.where(ctrl[:, None], sc.truth[:, POS] - sc.ref, np.nan)
        est = np.where(ctrl[:, None], sc.est[:, POS] - sc.truth[:, POS], np.nan)
        m = casemetrics.from_errors(t, track, est, case.settle_tol_m, case.score_from_s)
    else:
        m = casemetrics.nan_metrics()
    m.update(n_faults=len(faults), faults="; ".join(faults), wall_s=time.perf_counter() - t0)
    return m


def _tail(path: str) -> str:
    try:
        lines = [ln.strip() for ln in open(path, errors="replace") if ln.strip()]
    except OSError:
        return ""
    return lines[-1] if lines else ""


__all__ = ["FlightCase", "run", "check", "sim_args", "companion_args"]
