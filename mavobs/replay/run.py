"""Several observers side by side on the same measurements of one :class:`Track`.

Time: ``t_s`` is the autopilot's clock (``time_boot_ms``) in seconds from the first sample,
continued across reboots (a new segment starts where the previous one ended), so it never
goes back; ``--from/--to`` select on it. ``dt`` of each step is the real time_boot_ms step.

Each observer is reset (``reset(x0)``: measured channels from the sample, the others 0) at
the first usable sample, at each new segment (reboot), after each gap over the threshold, at
each reset of the autopilot's own estimate (``Track.est_reset``: a position or yaw step no
motion explains, or the autopilot's reset text; :mod:`mavobs.mavlink.estimator_reset`) and
after an observer error (ObserverInputError, counted as ``errors``) or divergence (an
estimate non-finite or beyond the measurement path's physical bounds MAX_VEL_M_S,
MAX_RATE_RAD_S, counted as ``diverged``; the sample is not scored). A sample is
usable once every measured channel has been received (positions need a first fix).

The observers run on every usable sample; only the airborne ones are scored unless
``all_phases`` (:mod:`mavobs.replay.phases`: ``Replay.phase``, ``Replay.in_phase``).

CPU time per observer (``ObserverRun.cpu_s``) is its pass over the samples alone: each observer
is first warmed up on a throw-away instance (built, reset and stepped twice on the first usable
samples: numba's compile or cache load and the first call's set-up, 0.45 s on a cold start, were
charged to whichever observer ran first); that warm-up is ``ObserverRun.warmup_s``.

Inputs (``input_mode``):

- ``servo``: SERVO_OUTPUT_RAW through the vehicle's rotor model.
- ``target``: ATTITUDE_TARGET thrust (normalised, hover at the vehicle's hover throttle),
  torques 0.
- For both: the papers' model has no ground contact, so while the thrust is under
  GROUND_THRUST of the hover thrust (disarmed, on the ground) the hover input is used instead
  (counted, ``ground_samples``); so are samples before the first input message.
- ``none`` (input-free): every step gets the hover input u = (m g, 0, 0, 0, 0). For a
  model-based observer that means its prediction assumes thrust balancing weight along the
  body z axis and no torque: tilt still predicts horizontal acceleration, but climbs, brakes
  and rate changes are unmodelled and left to the measurement correction, so velocity and rate
  estimates lag and carry a bias where the vehicle manoeuvres.
- ``auto``: servo if the log has SERVO_OUTPUT_RAW *and* its in-flight thrust through the rotor
  model is within SERVO_FIT of the model's hover thrust (the model fits the airframe; a wrong
  airframe turns PWM into large false thrusts and torques), else target under the same check
  (its hover throttle is the vehicle's), else none; the reasons are added to the notes. With
  servo inputs chosen this way, each body torque is kept only if it predicts the angular
  acceleration seen in the autopilot's rates (regression slope in TORQUE_FIT_K, correlation
  above TORQUE_FIT_CORR, over spans of FIT_SPAN_S whatever the log's rate: :func:`span_fit`,
  :func:`gate_torques`), else it is set to 0 and the notes say so; and
  the auto-chosen thrust (servo or target) must predict the vertical acceleration in the
  autopilot's velocity the same way (:func:`thrust_fit_dynamic`), else the next source is
  tried (servo -> target -> none). These checks read the reference only to decide which input
  channels to trust; ``--inputs servo|target`` uses every channel as it is.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from mavobs.mavlink.measurement import MAX_RATE_RAD_S, MAX_VEL_M_S
from mavobs import _jit
from mavobs.errors import UserError
from mavobs.model import state as S
from mavobs.model.dynamics import hover_input
from mavobs.model.params import VehicleParams
from mavobs.observers import ObserverInputError, flight_config, make_observer
from mavobs.replay import phases
from mavobs.replay.collect import Track
from mavobs.replay.damage import median

GROUND_THRUST = 0.1
SERVO_FIT = (0.7, 1.3)
TORQUE_FIT_K = (0.3, 3.0)
TORQUE_FIT_CORR = 0.3
FIT_SPAN_S = 0.1     # the input checks compare velocity changes over >= this span (span_fit)
INPUT_MODES = ("auto", "servo", "target", "none")

#: how the observers' kernels run (mavobs._jit): ``auto`` picks per run (choose_kernels)
KERNEL_MODES = ("auto", _jit.COMPILED, _jit.INTERPRETED)
#: CPU seconds an interpreted pass costs, per observer step and per RK4 sub-step, for the
#: observers whose kernels run on lists (mavobs._jit ``lists=``); the others always run
#: compiled. Measured on this project's 2-core box (docs/replay_speed.md).
INTERP_COST_S = {"hgo": (36e-6, 26e-6), "smo": (37e-6, 28e-6), "iecon2006": (35e-6, 0.0)}
#: CPU seconds a process that has not imported numba spends importing it and loading the
#: observer's kernels from numba's cache (0.70-0.82 s measured, docs/replay_speed.md)
NUMBA_STARTUP_S = 0.7

INPUT_TEXT = {
    "servo": "SERVO_OUTPUT_RAW through the vehicle's rotor model",
    "target": "ATTITUDE_TARGET thrust only (torques 0)",
    "none": "input-free: every observer gets the hover input u = (m g, 0, 0, 0, 0) (thrust "
            "balancing weight, no torque); velocity and rate estimates rest on the pose measurements",
}


@dataclass
class ObserverRun:
    """One observer over the selected samples: x (n, 12) estimates (NaN where it did not run),
    scored (n,) bool samples that count (ran, not a reset sample)."""

    name: str
    x: np.ndarray
    scored: np.ndarray
    resets: int = 0
    errors: int = 0
    diverged: int = 0
    cpu_s: float = 0.0
    first_error: str = ""
    mask: np.ndarray | None = None     # the channels this observer measured
    config: str = ""                   # the config it ran with (configs/observers/<config>.toml)
    note: str = ""
    warmup_s: float = 0.0              # CPU of the warm-up before the timed pass (not in cpu_s)


@dataclass
class Replay:
    """The result of replaying one track: the selected samples and every observer's run."""

    track: Track
    idx: np.ndarray              # indices into the track of the selected samples
    t_s: np.ndarray              # (n,) autopilot time from the first sample, s
    y: np.ndarray                # (n, 12) measurements (= the track's values)
    u: np.ndarray                # (n, 5) inputs handed to the observers
    mask: np.ndarray             # (12,) measured channels
    input_mode: str
    ground_samples: int
    skipped_no_fix: int
    runs: list[ObserverRun] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    stale: int = 0               # usable samples whose measured channels were not all fresh
    keep_stale: bool = False     # whether they were fed (else skipped)
    phase: np.ndarray | None = None       # (n,) phase code (mavobs.replay.phases.PHASES)
    in_phase: np.ndarray | None = None    # (n,) bool the samples scored (airborne, or all)
    all_phases: bool = False
    restart: np.ndarray | None = None     # (n,) bool observers restarted here (gap, reboot, reset)
    durations_s: np.ndarray | None = None  # (n,) seconds each sample stands for (phases.durations)
    kernels: str = _jit.COMPILED          # how the observers' kernels ran (choose_kernels)

    @property
    def reference(self) -> np.ndarray:
        """(n, 12) the autopilot's own estimate (velocities, Euler rates, ...)."""
        return self.y


def time_axis(track: Track) -> np.ndarray:
    """t_s (N,): autopilot seconds from the first sample, continued across segments."""
    n = track.n
    t = np.zeros(n)
    if n == 0:
        return t
    dt = np.diff(track.t_us).astype(float) * 1e-6
    new_seg = np.diff(track.segment) != 0
    dt[new_seg | (dt < 0)] = 0.0
    t[1:] = np.cumsum(dt)
    return t


def thrust_fit(u: np.ndarray, count: int, vehicle: VehicleParams) -> float | None:
    """Median in-flight (above GROUND_THRUST of hover) thrust of ``u`` (N, 5) / the model's
    hover thrust: about 1 when the model fits the airframe. None without such samples."""
    if not count:
        return None
    th = u[:, S.U_THRUST]
    th = th[np.isfinite(th) & (th >= GROUND_THRUST * vehicle.hover_thrust_n)]
    return median(th) / vehicle.hover_thrust_n if th.size else None


def servo_fit(track: Track, vehicle: VehicleParams) -> float | None:
    return thrust_fit(track.u_servo, track.n_servo, vehicle)


def _fits(fit: float | None) -> bool:
    return fit is not None and SERVO_FIT[0] < fit < SERVO_FIT[1]


def choose_inputs(track: Track, mode: str, vehicle: VehicleParams, notes: list[str] | None = None) -> str:
    """The input source for ``mode`` (see the module docstring); reasons go to ``notes``."""
    if mode not in INPUT_MODES:
        raise ValueError(f"input mode '{mode}': choose {', '.join(INPUT_MODES)}")
    notes = [] if notes is None else notes
    fits = {}
    for src, what, u, count in (("servo", "servo thrust", track.u_servo, track.n_servo),
                                ("target", "ATTITUDE_TARGET thrust", track.u_target, track.n_target)):
        fit = thrust_fit(u, count, vehicle)
        fits[src] = fit
        if fit is not None and not _fits(fit) and mode in ("auto", src):
            notes.append(f"{what} in flight is {fit:.2f} x the hover thrust of vehicle "
                         f"'{vehicle.name}': the log's airframe differs from the model"
                         + (f" ({src} inputs not used; --inputs {src} forces them, --vehicle "
                            "picks another model)" if mode == "auto" else ""))
    if mode == "auto":
        for src in ("servo", "target"):
            if _fits(fits[src]):
                return src
        return "none"
    return mode


TORQUE_AXES = ("tau_x", "tau_y", "tau_z")


def span_fit(t_s: np.ndarray, obs: np.ndarray, a_pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Observed and predicted mean accelerations over spans of at least FIT_SPAN_S.

    ``obs`` (n, k) a reported velocity-like signal, ``a_pred`` (n, k) the model's acceleration
    of the input held from each sample to the next. From every sample i to the first sample j
    with t_j - t_i >= FIT_SPAN_S (one step when the log is slower), with no gap, reboot or
    non-finite value between: ((obs_j - obs_i) / T, integral of a_pred / T), T = t_j - t_i.
    Differencing sample to sample amplifies the reported signal's noise with the rate (a
    100 Hz log of a hover gave the correct servo thrust a correlation of 0.21, over 0.1 s spans
    0.57); over a fixed span in seconds the check no longer depends on the log's rate.
    Returns (m, k) arrays (m = 0 without a span)."""
    n = t_s.size
    obs = obs.reshape(n, -1)
    a_pred = a_pred.reshape(n, -1)
    if n < 2:
        return np.zeros((0, obs.shape[1])), np.zeros((0, obs.shape[1]))
    dt = np.diff(t_s)
    ok = ((dt > 0) & (dt < 1.0) & np.isfinite(obs[1:]).all(axis=1) & np.isfinite(obs[:-1]).all(axis=1)
          & np.isfinite(a_pred[:-1]).all(axis=1))
    run_id = np.concatenate([[0], np.cumsum(~ok)])        # steps i..j-1 all ok <=> equal ids
    inc = np.where(ok[:, None], np.nan_to_num(a_pred[:-1]) * np.where(ok, dt, 0.0)[:, None], 0.0)
    cum = np.vstack([np.zeros((1, obs.shape[1])), np.cumsum(inc, axis=0)])
    i = np.arange(n - 1)
    j = np.maximum(np.searchsorted(t_s, t_s[:-1] + FIT_SPAN_S - 1e-9, side="left"), i + 1)
    keep = j < n
    i, j = i[keep], j[keep]
    keep = (run_id[i] == run_id[j]) & ok[i]
    i, j = i[keep], j[keep]
    span = (t_s[j] - t_s[i])[:, None]
    return (obs[j] - obs[i]) / span, (cum[j] - cum[i]) / span


def _enough(t_s: np.ndarray, m: int) -> bool:
    """At least 20 spans that do not overlap: 20 x FIT_SPAN_S of usable time (and 20 steps)."""
    dt = np.diff(t_s)
    ok = (dt > 0) & (dt < 1.0)
    return m >= 20 and ok.sum() >= 20 and float(dt[ok].sum()) >= 20 * FIT_SPAN_S


def _slope_corr(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    xx = float(x @ x)
    if xx <= 1e-12 * len(x) or float(np.std(y)) == 0.0 or float(np.std(x)) == 0.0:
        return float("nan"), float("nan")
    return float(x @ y) / xx, float(np.corrcoef(x, y)[0, 1])


def torque_fit(t_s: np.ndarray, rates: np.ndarray, u: np.ndarray, vehicle: VehicleParams):
    """Per body axis, does the servo torque predict the vehicle's angular acceleration?

    Regresses the change of the autopilot's reported rates over spans of FIT_SPAN_S
    (:func:`span_fit`) on the model's tau / I of the held input over the same spans: returns
    (slope k, correlation) per axis. Used only to decide which input channels are trusted;
    observers never see the reference."""
    a_obs, a_pred = span_fit(t_s, rates, u[:, S.U_TAU] / np.asarray(vehicle.inertia_kg_m2))
    if not _enough(t_s, a_obs.shape[0]):
        return [(float("nan"), float("nan"))] * 3
    return [_slope_corr(a_pred[:, j], a_obs[:, j]) for j in range(3)]


def thrust_fit_dynamic(t_s: np.ndarray, y: np.ndarray, u: np.ndarray, vehicle: VehicleParams):
    """(slope, correlation) of the change of the autopilot's vertical velocity over spans of
    FIT_SPAN_S (:func:`span_fit`) against the model's vertical acceleration
    cos(phi) cos(theta) U1 / m - g of the held input over the same spans (NaN when there are
    too few). Like :func:`torque_fit`, it only decides which inputs to trust."""
    tilt = np.cos(y[:, S.PHI]) * np.cos(y[:, S.THETA])
    a_obs, a_pred = span_fit(t_s, y[:, S.VZ], tilt * u[:, S.U_THRUST] / vehicle.mass_kg - vehicle.g_m_s2)
    if not _enough(t_s, a_obs.shape[0]):
        return float("nan"), float("nan")
    return _slope_corr(a_pred[:, 0], a_obs[:, 0])


def gate_torques(t_s: np.ndarray, rates: np.ndarray, u: np.ndarray, vehicle: VehicleParams,
                 notes: list[str]) -> np.ndarray:
    """Zero the torque channels whose fit fails (TORQUE_FIT_K, TORQUE_FIT_CORR): a wrong
    airframe (inertia, arm, motor order, spin direction) turns PWM differences into torques
    the vehicle never felt, which a model-based observer integrates into false rates."""
    fits = torque_fit(t_s, rates, u, vehicle)
    dropped = []
    for j, (k, c) in enumerate(fits):
        if not (np.isfinite(k) and TORQUE_FIT_K[0] < k < TORQUE_FIT_K[1] and c > TORQUE_FIT_CORR):
            if np.any(u[:, S.U_TAU.start + j] != 0):
                dropped.append(f"{TORQUE_AXES[j]} (slope {k:.2f}, corr {c:.2f})")
            u[:, S.U_TAU.start + j] = 0.0
    if dropped:
        notes.append("servo torques that do not predict the reported angular acceleration are "
                     "not used (set to 0): " + ", ".join(dropped) + "; --inputs servo keeps them")
    return u


def build_inputs(track: Track, idx: np.ndarray, mode: str, vehicle: VehicleParams) -> tuple[np.ndarray, int]:
    """u (n, 5) for the selected samples and the number of hover substitutions on the ground."""
    hover = hover_input(vehicle)
    n = idx.size
    if mode == "none":
        return np.tile(hover, (n, 1)), 0
    src = track.u_servo if mode == "servo" else track.u_target
    u = src[idx].copy()
    bad = ~np.isfinite(u).all(axis=1)
    ground = ~bad & (u[:, S.U_THRUST] < GROUND_THRUST * vehicle.hover_thrust_n)
    u[bad | ground] = hover
    return u, int(ground.sum())


def interpreted_cost_s(name: str, vehicle, mask, dts: np.ndarray, paper_configs: bool = False):
    """Estimated CPU seconds of observer ``name``'s pass over steps ``dts`` run interpreted
    (INTERP_COST_S; its sub-steps from its own h_max), or None if it only runs compiled."""
    if name not in INTERP_COST_S:
        return None
    a_step, a_sub = INTERP_COST_S[name]
    config = None if paper_configs else flight_config(name)
    try:
        with _jit.interpreted():             # building it must not import numba
            obs, _, _ = _make(name, vehicle, mask, config)
    except Exception:                        # noqa: BLE001 - the real pass reports it
        return None
    h = getattr(obs, "_h_max", None)
    d = dts[dts > 0]
    subs = float(np.maximum(1.0, np.ceil(d / h - 1e-9)).sum()) if h else float(d.size)
    return a_step * d.size + a_sub * subs


def choose_kernels(observers: list[str], vehicle, mask, dts: np.ndarray, kernels: str = "auto",
                   paper_configs: bool = False) -> str:
    """``compiled`` or ``interpreted`` for this run (``kernels`` other than auto: that one).
    auto: compiled where numba is already imported (its start-up is paid), or where any
    observer only runs compiled, or where the interpreted passes are estimated to cost more
    than NUMBA_STARTUP_S; else interpreted (a short log: numba is never imported)."""
    if kernels != "auto":
        if kernels not in KERNEL_MODES:
            raise UserError(f"kernels must be one of {', '.join(KERNEL_MODES)}, got {kernels!r}")
        return kernels
    if _jit.numba_loaded():
        return _jit.COMPILED
    total = 0.0
    for name in observers:
        c = interpreted_cost_s(name, vehicle, mask, dts, paper_configs)
        if c is None:
            return _jit.COMPILED
        total += c
    return _jit.INTERPRETED if total < NUMBA_STARTUP_S else _jit.COMPILED


def replay_track(track: Track, observers: list[str], vehicle: VehicleParams, *,
                 input_mode: str = "auto", mask=None, t_from: float | None = None,
                 t_to: float | None = None, keep_stale: bool = False, gap_s: float = 1.0,
                 progress=None, paper_configs: bool = False, all_phases: bool = False,
                 kernels: str = "auto") -> Replay:
    """Run every observer in ``observers`` over the track's samples. ``progress(k)`` is
    called with the number of steps done since its previous call. ``kernels``: how the
    observers' kernels run (KERNEL_MODES, :func:`choose_kernels`; the same functions either
    way, the same results), recorded in ``Replay.kernels``.

    A sample whose measured channels are not all fresh (a position message slower than
    ATTITUDE, or lost) is skipped unless ``keep_stale``: feeding a held position as if measured
    at the ATTITUDE time turns its staircase into velocity spikes (SITL fixture: hgo's vx RMS
    against the autopilot 0.53 m/s with them, 0.19 m/s without). The next step's dt spans the
    skipped samples; a span over ``gap_s`` restarts the observers."""
    notes: list[str] = []
    mask = np.asarray(S.MASK_POSE if mask is None else mask, dtype=bool)
    if track.n and mask[S.POS].any() and not track.have[:, S.POS].any():
        mask = mask.copy()
        mask[S.POS] = mask[S.VEL] = False
        notes.append("no position in the log (no LOCAL_POSITION_NED, no GLOBAL_POSITION_INT with "
                     "a fix): observers measure the attitude only; velocities are not estimated "
                     "against a reference")
    t_all = time_axis(track)
    usable = track.have[:, mask].all(axis=1) if track.n else np.zeros(0, dtype=bool)
    sel = usable.copy()
    fresh = track.fresh[:, mask].all(axis=1) if track.n else np.zeros(0, dtype=bool)
    stale = usable & ~fresh
    if not keep_stale:
        sel &= fresh
    if t_from is not None:
        sel &= t_all >= t_from
    if t_to is not None:
        sel &= t_all <= t_to
    idx = np.flatnonzero(sel)
    mode = choose_inputs(track, input_mode, vehicle, notes)
    u, ground = build_inputs(track, idx, mode, vehicle)
    while input_mode == "auto" and mode in ("servo", "target"):
        k, c = thrust_fit_dynamic(t_all[idx], track.values[idx], u, vehicle)
        if np.isnan(k) or (TORQUE_FIT_K[0] < k < TORQUE_FIT_K[1] and c > TORQUE_FIT_CORR):
            break
        notes.append(f"{mode} thrust does not predict the reported vertical acceleration (slope "
                     f"{k:.2f}, corr {c:.2f}): {mode} inputs not used")
        target_ok = _fits(thrust_fit(track.u_target, track.n_target, vehicle))
        mode = "target" if mode == "servo" and target_ok else "none"
        u, ground = build_inputs(track, idx, mode, vehicle)
    if mode == "servo" and input_mode == "auto":
        u = gate_torques(t_all[idx], track.values[idx][:, S.RATE], u, vehicle, notes)
    rep = Replay(track=track, idx=idx, t_s=t_all[idx], y=track.values[idx], u=u, mask=mask,
                 input_mode=mode, ground_samples=ground,
                 skipped_no_fix=int((~usable).sum()), notes=notes,
                 stale=int(stale.sum()), keep_stale=keep_stale)
    seg = track.segment[idx]
    gap = track.gap[idx]
    dts = np.zeros(idx.size)
    dts[1:] = np.diff(track.t_us[idx]).astype(float) * 1e-6
    restart = np.ones(idx.size, dtype=bool)
    if idx.size > 1:
        restart[1:] = (seg[1:] != seg[:-1]) | gap[1:] | (dts[1:] > gap_s)
        if track.est_reset is not None and track.est_reset.any():
            # an estimate reset at a sample not selected (stale, outside the window) restarts
            # the observers at the next selected one
            cum = np.cumsum(track.est_reset)
            restart[1:] |= cum[idx[1:]] > cum[idx[:-1]]
    rep.restart = restart
    rep.all_phases = all_phases
    rep.phase = phases.classify(track, t_all)[idx]
    rep.in_phase = np.ones(idx.size, dtype=bool) if all_phases else rep.phase == phases.AIRBORNE
    rep.durations_s = phases.durations(rep.t_s, restart)
    run_dts = np.where(restart, 0.0, dts)        # the steps the observers take
    rep.kernels = choose_kernels(observers, vehicle, mask, run_dts, kernels, paper_configs)
    prev = _jit.set_mode(rep.kernels)
    try:
        for name in observers:
            rep.runs.append(_run_one(name, vehicle, mask, rep.y, u, dts, restart, progress,
                                     paper_configs))
    finally:
        _jit.set_mode(prev)
    return rep


def _x0(y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    x0 = np.zeros(S.N_STATE)
    x0[mask] = y[mask]
    return x0


def _make(name, vehicle, mask, config):
    """The observer with ``mask``; an observer that cannot run on it (smco, smfo need every
    state measured) gets its own default mask instead, and the run says so."""
    try:
        return make_observer(name, vehicle, mask=mask, config=config), mask, ""
    except UserError as exc:
        obs = make_observer(name, vehicle, mask=None, config=config)
        own = np.asarray(obs.mask, dtype=bool)
        return obs, own, (f"{exc}; run with its own mask "
                          f"({''.join('1' if b else '0' for b in own)}): the channels it measures "
                          f"beyond the requested ones are the autopilot's estimates, so its score "
                          f"on them shows filtering, not estimation")


def _warm_up(name, vehicle, mask, config, y, u, dts) -> float:
    """CPU seconds of building a throw-away instance of the observer, resetting it and stepping
    it twice on the first samples (numba compile or cache load, first-call set-up), so that the
    timed pass measures the observer alone. Errors here are ignored: the real pass reports them."""
    t0 = time.process_time()
    try:
        obs, m, _ = _make(name, vehicle, mask, config)
        if y.shape[0]:
            obs.reset(_x0(y[0], m))
            for k in range(1, min(3, y.shape[0])):
                obs.step(y[k], u[k], dts[k] if dts[k] > 0 else 0.01)
    except Exception:                    # noqa: BLE001 - the timed pass reports what fails
        pass
    return time.process_time() - t0


def _plausible(x: np.ndarray) -> bool:
    """An estimate (12,) every entry finite, velocities within MAX_VEL_M_S and rates within
    MAX_RATE_RAD_S (the measurement path's bounds); on its floats, a step at a time."""
    v = x.tolist()
    for e in v:
        if not math.isfinite(e):
            return False
    for e in v[S.VEL]:
        if not abs(e) <= MAX_VEL_M_S:
            return False
    for e in v[S.RATE]:
        if not abs(e) <= MAX_RATE_RAD_S:
            return False
    return True


def _run_one(name, vehicle, mask, y, u, dts, restart, progress, paper_configs=False) -> ObserverRun:
    # a log is a real flight, with the forces the papers' models leave out: the observers run
    # with the configs a live flight uses (mavobs run), unless the paper's are asked for. On the
    # 20 Hz sim log ekbf's velocity RMS is 0.24 m/s with ekbf_flight, 1.25 m/s with paper 2's Q
    config = None if paper_configs else flight_config(name)
    obs, mask, note = _make(name, vehicle, mask, config)
    warmup_s = _warm_up(name, vehicle, mask, config, y, u, dts)
    n = y.shape[0]
    x = np.full((n, S.N_STATE), np.nan)
    scored = np.zeros(n, dtype=bool)
    run = ObserverRun(name=name, x=x, scored=scored, mask=mask, note=note, config=config or name,
                      warmup_s=warmup_s)
    need_reset = True
    t0 = time.process_time()
    for k in range(n):
        if progress is not None and k and not k % 1024:
            progress(1024)
        if need_reset or restart[k] or not dts[k] > 0:
            x0 = _x0(y[k], mask)
            obs.reset(x0)
            x[k] = x0
            run.resets += 1
            need_reset = False
            continue
        try:
            est = obs.step(y[k], u[k], dts[k])
        except ObserverInputError as exc:
            run.errors += 1
            run.first_error = run.first_error or str(exc)
            need_reset = True
            continue
        if not _plausible(est.x):
            run.diverged += 1
            need_reset = True
            continue
        x[k] = est.x
        scored[k] = True
    run.cpu_s = time.process_time() - t0
    if progress is not None:
        progress(n % 1024 if n > 1024 else n)
    return run


def describe_inputs(rep: Replay) -> str:
    text = f"inputs: {INPUT_TEXT[rep.input_mode]}"
    if rep.input_mode == "servo" or rep.track.n_servo:
        text += (f"; servo thrust curve {rep.track.thrust_expo:g} "
                 f"({rep.track.thrust_expo_source}); rotor layout '{rep.track.frame}' "
                 f"({rep.track.frame_source})")
    if rep.input_mode in ("servo", "target") and rep.ground_samples:
        text += f" (hover input on {rep.ground_samples} samples with thrust < {GROUND_THRUST:.0%} of hover: on the ground)"
    return text

