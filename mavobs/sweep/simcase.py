"""``kind = "simulate"``: one case is one in-process closed loop of :func:`mavobs.simulate.simulate`
(plant, seeded sensor noise, observer, controller, mission, a gust), scored against its truth.

Every field of :class:`SimCase` may be fixed in the sweep file's ``[base]`` table or swept in
``[grid]`` / ``[random]``; ``observer_gains`` and ``controller_gains`` are tables of fields of
the observer's / controller's config (``observer_gains.eps``), applied over ``observer_config``
/ ``gains``; when those are empty, the shipped config of the observer's / controller's name
(the paper's), or with ``flight_configs = true`` the ``*_flight`` one where there is one, as
``mavobs run`` flies them (smc_flight: Table 2's z row cannot reject a gust; ekbf_flight...).

The vehicle starts at rest at ``start_m`` (world NWU, z up; the loop has no ground), the
estimate at the truth plus ``est_pos_offset_m``; every observer sample measures the state with
Gaussian noise of ``noise_pos_m`` (positions), ``noise_vel_m_s``, ``noise_att_rad`` and
``noise_rate_rad_s`` (standard deviations), drawn from ``seed``: the case's numbers are a
function of its fields alone.

A case whose loop diverges (:func:`mavobs.simulate.simulate`: non-finite or huge state, an
input refused) is a fault, and so is one that loses control without diverging numerically: the
tracking error above :data:`LOST_TRACK_M` for :data:`LOST_HOLD_S` of the run in all (the
bound and hold ``mavobs run`` lands on, ``--max-track-error``); its metrics are still reported.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavobs import config
from mavobs.experiments import common
from mavobs.sweep import casemetrics

#: the longest gust (s): 0 in the file means "to the end of the run"
_FOREVER = math.inf
#: control lost: the tracking error's norm above this (m) for LOST_HOLD_S seconds in all
LOST_TRACK_M = 1.0
LOST_HOLD_S = 2.0


@dataclass(frozen=True)
class SimCase:
    """One closed-loop case (see module docstring); units in the names, NWU world frame."""

    seed: int = 0
    duration_s: float = 10.0
    vehicle: str = "ekbf_smc"
    observer: str = "hgo"
    observer_config: str = ""
    observer_gains: dict = field(default_factory=dict)
    mask: str = ""
    controller: str = "backstepping"
    gains: str = ""
    controller_gains: dict = field(default_factory=dict)
    flight_configs: bool = False
    mission: str = "p2p:1,1,1,3"
    start_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    physics_dt_s: float = 0.001
    observer_dt_s: float = 0.002
    control_dt_s: float = 0.002
    actuator: str = "ideal"
    gust_n: float = 0.0
    gust_start_s: float = 5.0
    gust_duration_s: float = 0.0
    noise_pos_m: float = 0.01
    noise_vel_m_s: float = 0.01
    noise_att_rad: float = 0.002
    noise_rate_rad_s: float = 0.005
    est_pos_offset_m: tuple[float, float, float] = (0.05, -0.05, 0.05)
    settle_tol_m: float = 0.05
    score_from_s: float = 0.0

    def __post_init__(self):
        config.check_seed(self.seed, "seed")
        common.check_timing(self, self.physics_dt_s,
                            {"observer_dt_s": self.observer_dt_s,
                             "control_dt_s": self.control_dt_s},
                            {"duration_s": self.duration_s})
        common.check_names([("observer", self.observer)], [("controller", self.controller)])
        if self.actuator not in ("ideal", "rotors"):
            raise ValueError(f"actuator: choose ideal or rotors, got {self.actuator!r}")
        if self.mask not in ("", "pose", "full"):
            raise ValueError(f"mask: choose pose or full (or leave it out), got {self.mask!r}")
        for key in ("observer_gains", "controller_gains"):
            if not isinstance(getattr(self, key), dict):
                raise ValueError(f"{key}: expected a table of config fields")
        common.check_ranges(self, {
            "start_m": (-100.0, 100.0, "m"),
            "gust_n": (-100.0, 100.0, "N (downward)"),
            "gust_start_s": (0.0, 1e6, "s"),
            "gust_duration_s": (0.0, 1e6, "s (0: to the end)"),
            "noise_pos_m": (0.0, 10.0, "m"),
            "noise_vel_m_s": (0.0, 10.0, "m/s"),
            "noise_att_rad": (0.0, 1.0, "rad"),
            "noise_rate_rad_s": (0.0, 10.0, "rad/s"),
            "est_pos_offset_m": (-10.0, 10.0, "m"),
            "settle_tol_m": (1e-6, 100.0, "m"),
            "score_from_s": (0.0, self.duration_s, "s (within duration_s)"),
        })


def _with_gains(cfg, overrides: dict, where: str):
    """``cfg`` (a frozen config dataclass) with the fields in ``overrides`` replaced, built and
    checked as a config file would be (unknown fields, types, ranges: one line)."""
    if not overrides:
        return cfg
    data = dataclasses.asdict(cfg)
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict):
            data[k] = {**data[k], **v}
        else:
            data[k] = v
    return config.build(type(cfg), data, where=where)


def build(case: SimCase):
    """(vehicle, observer, controller, trajectory) of ``case``; ConfigError on a bad name,
    file or gain (one line)."""
    from mavobs.controllers import load_controller_config, make_controller
    from mavobs.model.params import load_vehicle
    from mavobs.observers import make_observer

    from mavobs.controllers import flight_gains
    from mavobs.observers import flight_config

    veh = load_vehicle(case.vehicle)
    mask = case.mask or None
    ocfg = case.observer_config or (flight_config(case.observer) if case.flight_configs else None)
    gains = case.gains or (flight_gains(case.controller) if case.flight_configs else None)
    obs = make_observer(case.observer, veh, mask=mask, config=ocfg)
    if case.observer_gains:
        cfg = _with_gains(obs.config, case.observer_gains, f"observer_gains ({case.observer})")
        obs = make_observer(case.observer, veh, mask=mask, config=cfg)
    ccfg = load_controller_config(case.controller, gains)
    ccfg = _with_gains(ccfg, case.controller_gains, f"controller_gains ({case.controller})")
    ctl = make_controller(case.controller, veh, ccfg)
    traj = common.trajectory(case.mission) if case.mission else None
    return veh, obs, ctl, traj


def check(case: SimCase) -> None:
    """Everything a run of ``case`` would build, built once (names, files, gains, mission):
    the sweep refuses a bad case before anything is submitted."""
    try:
        build(case)
    except common.Missing as exc:
        raise config.ConfigError(str(exc)) from None


def run(case: SimCase) -> dict:
    """Run ``case``; returns its metrics (:data:`casemetrics.METRICS`), ``n_faults``,
    ``faults`` and ``wall_s``. A diverged loop is a fault with the metrics of the rows so far."""
    from mavobs.model.disturbances import Gust
    from mavobs.model.state import ATT, POS, RATE, VEL, hover_state
    from mavobs.simulate import simulate

    t0 = time.perf_counter()
    veh, obs, ctl, traj = build(case)
    x0 = hover_state(case.start_m)
    x_hat0 = x0.copy()
    x_hat0[POS] += np.asarray(case.est_pos_offset_m)
    noise = np.zeros(12)
    noise[POS], noise[VEL] = case.noise_pos_m, case.noise_vel_m_s
    noise[ATT], noise[RATE] = case.noise_att_rad, case.noise_rate_rad_s
    gusts = []
    if case.gust_n:
        dur = case.gust_duration_s if case.gust_duration_s > 0 else _FOREVER
        gusts.append(Gust((0.0, 0.0, -float(case.gust_n)), start_s=case.gust_start_s,
                          duration_s=dur))
    res = simulate(veh, obs, ctl, traj, x0, x_hat0, case.duration_s,
                   physics_dt=case.physics_dt_s, observer_dt=case.observer_dt_s,
                   control_dt=case.control_dt_s, gusts=gusts, noise_std=noise,
                   seed=case.seed, actuator=case.actuator)
    faults = [f"diverged: {res.reason}"] if res.diverged else []
    lost = lost_track(res.t, res.pos_error)
    if lost:
        faults.append(lost)
    if len(res.t):
        m = casemetrics.from_errors(res.t, -res.pos_error, res.est_error[:, POS],
                                    case.settle_tol_m, case.score_from_s)
    else:
        m = casemetrics.nan_metrics()
    m.update(n_faults=len(faults), faults="; ".join(faults),
             wall_s=time.perf_counter() - t0)
    return m


def lost_track(t, track_err) -> str:
    """The fault text if the tracking error ``track_err`` (N, 3) m at ``t`` (N,) s was above
    LOST_TRACK_M for LOST_HOLD_S seconds in all (sample spacing counted), else ""."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return ""
    norm = np.linalg.norm(np.asarray(track_err, dtype=float), axis=1)
    far = ~(norm <= LOST_TRACK_M)          # NaN counts as far
    dt = np.diff(t, append=t[-1])
    far_s = float(np.sum(dt[far]))
    if far_s < LOST_HOLD_S - 1e-9:
        return ""
    first = float(t[np.argmax(far)])
    return (f"control lost: the tracking error was above {LOST_TRACK_M:g} m for {far_s:.1f} s "
            f"(from t={first:.2f} s, peak {float(np.nanmax(norm)):.1f} m)")


def warm(cases: list[dict]) -> None:
    """Run each of ``cases`` (SimCase fields) for a few steps: the kernels they use are
    compiled, or loaded from numba's cache, in this process (a worker's warm-up)."""
    for fields in cases:
        c = config.build(SimCase, {**fields, "duration_s": 0.1, "gust_n": 0.0,
                                   "score_from_s": 0.0}, where="warm-up")
        run(c)


def noop(case: Any) -> dict:
    """A case that does nothing (the engine's own per-case cost, ``mavobs bench sweep``)."""
    m = casemetrics.nan_metrics()
    m.update(n_faults=0, faults="", wall_s=0.0)
    return m
