"""Paper 1 (ireaco2013): HGO and SMO, each closed with backstepping, point-to-point tracking with
a 6 N wind gust along z from t = 10 s (Section V), one row per claim of the paper in its words.

The paper prints neither the trajectory nor the gains nor the vehicle ("[9]"): the vehicle is
configs/vehicles/ireaco2013.toml (OS4 set), the observers and controller start from their
shipped configs (configs/observers/hgo.toml, smo.toml, configs/controllers/backstepping.toml);
the numbers the claims depend on are the readings of configs/experiments/ireaco2013.toml
(``hgo_eps`` set on the HGO, ``alpha_z`` on the z loop's (alpha7, alpha8), ``near_zero_frac``
the band every "zero" of the paper is read with), each with its justification; ``--envelope``
sweeps them. Only angles and positions are measured (mask "pose"), noise-free as the paper's
Simulink runs (one run: ``seeds`` has nothing to average).

The run before the gust (t < tg) is the paper's run "without wind disturbance" (Sec. V.2):
nothing before tg depends on the gust. The closed forms the steady errors follow are in
:mod:`mavobs.experiments.ireaco2013_analysis`; the figures in
:mod:`mavobs.experiments.ireaco2013_plots`.

The gust's sign: configs/experiments/ireaco2013.toml (+6 N up exceeds the 4.77 N weight:
unflyable with rotors; the main runs push down, a row beyond the paper reports the upward case).
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from mavobs.experiments import common
from mavobs.experiments import ireaco2013_analysis as an
from mavobs.experiments import readings as _readings
from mavobs.experiments.claims import Outcome
from mavobs.model.disturbances import Gust
from mavobs.model.params import load_vehicle
from mavobs.model.state import CHANNELS, MASK_POSE, hover_state
from mavobs.simulate import simulate

NAME = "ireaco2013"
OBSERVERS = ("hgo", "smo")


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/ireaco2013.toml (every field documented there; hgo_eps, alpha_z and
    near_zero_frac are its readings)."""

    vehicle: str = "ireaco2013"
    mission: str = "p2p:1,1,2,5"
    duration_s: float = 20.0
    gust_force_n: tuple[float, float, float] = (0.0, 0.0, -6.0)
    upward_check: bool = True
    gust_start_s: float = 10.0
    quick_duration_s: float = 8.0
    quick_gust_start_s: float = 5.0
    physics_dt_s: float = 0.001
    observer_dt_s: float = 0.001
    control_dt_s: float = 0.001
    controller: str = "backstepping"
    observers: tuple[str, ...] = OBSERVERS
    estimate_offset: tuple[float, ...] = (0.1, -0.1, 0.1, 0.2, -0.2, 0.2,
                                          0.05, -0.05, 0.05, 0.1, -0.1, 0.1)
    window_s: float = 2.0
    better_margin: float = 0.01
    hgo_eps: float = 0.05
    alpha_z: float = 10.0
    near_zero_frac: float = 0.05

    def __post_init__(self):
        common.check_timing(self, self.physics_dt_s,
                            {"observer_dt_s": self.observer_dt_s,
                             "control_dt_s": self.control_dt_s},
                            {"duration_s": self.duration_s,
                             "quick_duration_s": self.quick_duration_s})
        if len(self.estimate_offset) != 12:
            raise ValueError(f"estimate_offset: needs 12 values, got {len(self.estimate_offset)}")
        if not self.observers:
            raise ValueError("observers: name at least one (hgo, smo)")
        common.check_names([("observers", o) for o in self.observers],
                           [("controller", self.controller)], allowed_observers=OBSERVERS)
        common.check_ranges(self, {
            "gust_force_n": (-100.0, 100.0, "N"),
            "gust_start_s": (0.0, self.duration_s, "s (within duration_s)"),
            "quick_gust_start_s": (0.0, self.quick_duration_s, "s (within quick_duration_s)"),
            "estimate_offset": (-10.0, 10.0, "(m, m/s, rad, rad/s)"),
            "window_s": (self.observer_dt_s, min(self.gust_start_s, self.quick_gust_start_s),
                         "s (a window before the gust)"),
            "better_margin": (0.0, 1.0, "(fraction)"),
            "hgo_eps": (2e-3, 10.0, "s (the HGO accepts 1e-3..10 s; the eps/2 row needs 2e-3)"),
            "alpha_z": (1e-3, 1000.0, ""),
            "near_zero_frac": (1e-6, 1.0, "(fraction)"),
        })


def readings(config=None) -> dict:
    """{name: Reading} declared in the scenario file (``config`` or the shipped one)."""
    return _readings.load(Scenario, NAME, config)[1]


def load(path=None) -> Scenario:
    return _readings.load(Scenario, NAME, path)[0]


# ---- building and running the loops -------------------------------------------------------

def _parts(sc: Scenario, name: str, veh, gains):
    """(observer, controller, trajectory) of observer ``name`` with the readings applied:
    hgo_eps on the HGO, alpha_z on (alpha7, alpha8) unless a gains file is given."""
    obs = common.observer(name, veh, mask=MASK_POSE)
    if name == "hgo":
        obs = common.observer(name, veh, mask=MASK_POSE,
                              cfg=dataclasses.replace(obs.config, eps=sc.hgo_eps))
    ctl = common.controller(sc.controller, veh, gains)
    if gains is None:
        ctl = common.controller(sc.controller, veh, dataclasses.replace(
            ctl.config, alpha_z=(sc.alpha_z, sc.alpha_z)))
    return obs, ctl, common.trajectory(sc.mission)


#: the last few runs of this process, by everything they depend on (the envelope reruns the
#: experiment for each point of near_zero_frac, which changes no run)
_RUNS: OrderedDict = OrderedDict()
_RUNS_MAX = 6


def _sim_key(sc: Scenario, name: str, T: float, tg: float, seed: int):
    d = dataclasses.asdict(sc)
    for k in ("near_zero_frac", "better_margin", "window_s", "upward_check", "observers"):
        d.pop(k)
    if name != "hgo":
        d.pop("hgo_eps")
    return (name, T, tg, seed, tuple(sorted((k, repr(v)) for k, v in d.items())))


def _closed_loop(sc, name, veh, T, tg, seed, gains):
    """(SimResult, observer, controller) of one observer's run (cached when ``gains`` is None:
    the runs are noise-free and deterministic)."""
    key = _sim_key(sc, name, T, tg, seed) if gains is None else None
    if key is not None and key in _RUNS:
        _RUNS.move_to_end(key)
        return _RUNS[key]
    obs, ctl, traj = _parts(sc, name, veh, gains)
    x0 = hover_state()
    x_hat0 = x0 + np.asarray(sc.estimate_offset, dtype=float)
    res = simulate(veh, obs, ctl, traj, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                   observer_dt=sc.observer_dt_s, control_dt=sc.control_dt_s,
                   gusts=[Gust(tuple(sc.gust_force_n), start_s=tg)], seed=seed)
    out = (res, obs, ctl)
    if key is not None:
        _RUNS[key] = out
        while len(_RUNS) > _RUNS_MAX:
            _RUNS.popitem(last=False)
    return out


# ---- the claims ----------------------------------------------------------------------------

Q = {
    "hgo-converge": ("Fig. 4, shows the perfect convergence from tracking trajectories, and the "
                     "good estimated for the high gain observer.", "Sec. V.1, Fig. 4"),
    "hgo-gust-xy-vanish": ("Fig. 9, illustrates the tracking errors with presence the wind "
                           "disturbance, we notice that the tracking is effective, and the errors "
                           "which vanish after a finite time with a perfect convergence.",
                           "Sec. V.1, Fig. 9"),
    "hgo-gust-z-constant": ("But the error along z direction is tend to constant value near to "
                            "zero because of the presence of disturbance", "Sec. V.1, Figs. 5, 9"),
    "hgo-gust-z-near-zero": ("the error along z direction is tend to constant value near to zero "
                             "because of the presence of disturbance", "Sec. V.1, Figs. 5, 9"),
    "hgo-angles-zero": ("Figure 6, represents the results of the real Euler's angles and their "
                        "estimated, are tend to zero value after finished of the maneuverer.",
                        "Sec. V.1, Fig. 6"),
    "hgo-gust-obs-error-zero": ("Fig. 10 and 11, represents the observer errors, of the position "
                                "(x,y,z), and the linear velocity ... We notice that the "
                                "observation is good since the error tend to zero",
                                "Sec. V.1, Figs. 10-11"),
    "hgo-smaller-eps": ("We note that although the decrease in the parameter eps reduces the "
                        "error of observation, and there is a convergence in minimum time.",
                        "Sec. IV.1, eq. 28"),
    "smo-no-wind-converge": ("It is concluded from the simulations, made without wind "
                             "disturbance, that the sliding mode observer (SMO) gives "
                             "satisfactory results. ... Fig. 19 see the tracking errors which "
                             "vanish after a finite time with a perfect convergence.",
                             "Sec. V.2, Fig. 19"),
    "no-wind-smo-better": ("The results of estimation errors given in Figs. 20 and 21 of position "
                           "and linear velocity respectively show the efficiency of the observer, "
                           "and notice the sliding mode observer give the beset result compared "
                           "with a high gain observer (HGO).", "Sec. V.2, Figs. 20-21"),
    "smo-gust-robust": ("When wind disturbances are introduced the Figs. 14, 15 and 19 reflect "
                        "the robustness of the close loop observer-controller", "Sec. V.2, "
                        "Figs. 14, 15, 19"),
    "gust-smo-better": ("When wind disturbances are introduced ... the perfect convergence of the "
                        "real and estimate states given by (SMO) compared with (HGO).",
                        "Sec. V.2, Figs. 14-15"),
    "gust-smo-better-attitude": ("Figs. 16, 17 and 18, are present the real and estimate Euler's "
                                 "angles, Linear velocity and the angular velocity results "
                                 "respectively, we notice the beset convergence and the "
                                 "efficiency of the observer (SMO).", "Sec. V.2, Figs. 16, 18"),
    "smo-finite-time-reaching": ("with a choice of lambda1 > |e2| for t < t1 observation error "
                                 "converges to zero after a finite time t1.",
                                 "Sec. IV.3, eq. 32 (step 1)"),
    "smo-step2-finite-time": ("So after t1, the sliding surface is reached and the error e2 "
                              "converges to zero in a finite time t2", "Sec. IV.3, step 2"),
}

WHY_GAINS = "the paper's omission: it prints no gains; "


def _add(out, key, claim, paper, measured, holds, reading, condition, why=""):
    quote, where = Q[key]
    out.add(claim, paper, measured, holds, key=key, quote=quote, where=where, reading=reading,
            condition=condition, why="" if holds else why)


def run(seed: int = 0, quick: bool = False, config=None, gains=None, overrides=None,
        seeds=None, engine=None) -> Outcome:
    """The experiment; ``gains`` a controller config file (e.g. from ``mavobs tune``) replacing
    the shipped one (then the alpha_z reading is not applied: the file's alpha_z is used);
    ``overrides`` {reading: value}; ``seeds`` and ``engine`` are accepted for the common
    interface (the runs are noise-free: one run per observer)."""
    sc, rd = _readings.load(Scenario, NAME, config)
    sc = _readings.apply(sc, rd, overrides)
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    T = sc.quick_duration_s if quick else sc.duration_s
    tg = sc.quick_gust_start_s if quick else sc.gust_start_s
    f = sc.near_zero_frac
    fz = sc.gust_force_n[2]
    d = fz / veh.mass_kg
    cond = (f"noise-free (the paper's Simulink runs), {T:g} s at {1 / sc.observer_dt_s:g} Hz, "
            f"{fz:+g} N z gust from t = {tg:g} s, pose measured, estimate started off the truth"
            + ("; --quick: shortened" if quick else ""))
    out.numbers.update(duration_s=T, gust_start_s=tg, gust_accel_m_s2=d, near_zero_frac=f)
    rv = {n: getattr(sc, n) for n in rd}
    if gains is not None:
        rv.pop("alpha_z", None)
    sums, parts = {}, {}
    for name in sc.observers:
        try:
            res, obs, ctl = _closed_loop(sc, name, veh, T, tg, seed, gains)
        except common.Missing as exc:
            for key in [k for k in Q if k.startswith(name)]:
                out.blocked(key, "", str(exc), key=key)
            continue
        out.runs[name] = res
        if res.diverged:
            out.add(f"{name.upper()} + backstepping run", "completes", f"diverged: {res.reason}",
                    False, key=f"{name}-diverged", why="our deviation: the run diverged")
            continue
        s = an.summary(res, tg, sc.window_s)
        s.update(an.scales(res))
        sums[name], parts[name] = s, (obs, ctl, res)
        for k, v in s.items():
            out.numbers[f"{name}_{k}"] = v
    if "hgo" in sums:
        _hgo_rows(out, sc, sums["hgo"], parts["hgo"], rv, cond, d, tg)
    if "smo" in sums:
        _smo_rows(out, sc, sums["smo"], parts["smo"], rv, cond, d, tg)
    _compare_rows(out, sc, sums, rv, cond, tg, _tie_eps(parts))
    for name in sums:
        _closed_form_rows(out, sc, name, sums[name], parts[name], rv, cond, d)
    if sc.upward_check and sc.observers:
        _upward_row(out, sc, veh, seed, gains, cond)
    return out


def _steady_z_rows(out, prefix, s, f, rv, cond, why_big):
    zb = f * s["z_step_m"]
    ez, drift = s["z_end"], s["z_drift_end"]
    constant = drift <= f * abs(ez) and abs(ez) > 10 * drift
    _add(out, f"{prefix}-gust-z-constant",
         f"{prefix.upper()}: under the gust the z tracking error tends to a constant, not zero",
         f"constant (we test: peak-to-peak over the last {s['window_s']:g} s <= {f:g} x its mean, "
         "mean above 10 x that spread)",
         f"mean {ez:+.3f} m, peak-to-peak {drift:.1e} m", constant,
         {"near_zero_frac": f}, cond, "our deviation: the z error is still moving at the end")
    _add(out, f"{prefix}-gust-z-near-zero",
         f"{prefix.upper()}: that constant z error is near zero",
         f"near zero (we test: |mean| <= {f:g} x the {s['z_step_m']:g} m z step = {zb:.3g} m)",
         f"{abs(ez):.3f} m", abs(ez) <= zb, rv, cond, why_big(ez, zb))


def _hgo_rows(out, sc, s, part, rv, cond, d, tg):
    obs, ctl, res = part
    f = sc.near_zero_frac
    s["window_s"] = sc.window_s
    pb, vb = f * s["move_m"], f * s["peak_speed_m_s"]
    ok = s["est_pos_before"] <= pb and s["est_vel_before"] <= vb and s["track_before"] <= pb
    _add(out, "hgo-converge", "HGO + backstepping: tracking and estimate converge (before the gust)",
         f"perfect convergence (we test, last {sc.window_s:g} s before the gust: |e_pos|, "
         f"|track| <= {f:g} x {s['move_m']:.3g} m move, |e_vel| <= {f:g} x {s['peak_speed_m_s']:.3g}"
         " m/s peak speed)",
         f"|e_pos| {s['est_pos_before']:.1e} m, |e_vel| {s['est_vel_before']:.1e} m/s, |track| "
         f"{s['track_before']:.1e} m", ok, {"hgo_eps": sc.hgo_eps, "near_zero_frac": f}, cond,
         "the paper's omission: no gains; our HGO at this eps has not converged by the gust")
    xb = f * s["xy_move_m"]
    _add(out, "hgo-gust-xy-vanish", "HGO: under the gust the x, y tracking errors vanish",
         f"vanish (we test: max |x|, |y| error over the last {sc.window_s:g} s <= {f:g} x "
         f"{s['xy_move_m']:g} m = {xb:.3g} m)", f"{s['xy_end']:.1e} m", s["xy_end"] <= xb,
         {"near_zero_frac": f}, cond, "our deviation: a z gust moves x, y in our loop")
    a7, a8 = ctl.config.alpha_z

    def why_big(ez, zb):
        return (WHY_GAINS + f"the closed form |d|(1 + (a7 + a8) a1 eps/a2)/(1 + a7 a8) + eps^2 "
                f"|d|/a2 gives {abs(ez):.2f} m > {zb:.2f} m at (a7, a8) = ({a7:g}, {a8:g}), "
                f"eps = {sc.hgo_eps:g}")
    _steady_z_rows(out, "hgo", s, f, rv, cond, why_big)
    ab = f * s["peak_angle_rad"]
    _add(out, "hgo-angles-zero", "HGO: real and estimated Euler angles tend to zero after the "
         "maneuver", f"tend to zero (we test: max |angle| over the last {sc.window_s:g} s <= {f:g} x "
         f"the {s['peak_angle_rad']:.3g} rad peak angle = {ab:.2g} rad)", f"{s['angle_end']:.1e} rad",
         s["angle_end"] <= ab, {"hgo_eps": sc.hgo_eps, "near_zero_frac": f}, cond,
         "our deviation: the attitude does not settle")
    pe, ve = s["est_pos_end"], s["est_vel_end"]
    _add(out, "hgo-gust-obs-error-zero", "HGO: under the gust the position and velocity "
         "observation errors tend to zero",
         f"tend to zero (we test, last {sc.window_s:g} s: |e_pos| <= {pb:.3g} m, |e_vel| <= "
         f"{vb:.3g} m/s: {f:g} x move, x peak speed)", f"|e_pos| {pe:.3f} m, |e_vel| {ve:.3f} m/s",
         pe <= pb and ve <= vb, {"hgo_eps": sc.hgo_eps, "near_zero_frac": f}, cond,
         "a contradiction in the paper: its error dynamics (eq. 23) leave out the gust it applies; "
         f"not in the model copy, it makes e_vz settle at a1 eps |d|/a2 = {2 * sc.hgo_eps * abs(d):.2f} m/s (closed form), "
         "zero only as eps -> 0, and it is what makes the Fig. 5 z error")
    _smaller_eps_row(out, sc, s, obs, res, rv, cond, tg)


def _smaller_eps_row(out, sc, s, obs, res, rv, cond, tg):
    """The HGO at eps/2 replayed on the same measurements and inputs (open loop, so the
    trajectory is the same): its steady error under the gust and its convergence time."""
    half = dataclasses.replace(obs.config, eps=sc.hgo_eps / 2)
    h = common.observer("hgo", obs.vehicle, mask=MASK_POSE, cfg=half)
    xh = an.replay(h, res, res.x_hat[0], sc.observer_dt_s)
    e2 = np.linalg.norm((xh - res.x)[:, :6], axis=1)         # [pos, vel] as an.trans_err
    e1 = an.trans_err(res)
    end = res.t >= res.t[-1] - sc.window_s
    band = sc.near_zero_frac * s["move_m"]
    t1, t2 = an.settle_time(res.t, e1, band, tg), an.settle_time(res.t, e2, band, tg)
    ss1, ss2 = float(np.max(e1[end])), float(np.max(e2[end]))
    out.numbers.update(hgo_half_eps_steady=ss2, hgo_steady=ss1, hgo_half_eps_settle_s=t2,
                       hgo_settle_s=t1)
    _add(out, "hgo-smaller-eps", f"HGO: halving eps ({sc.hgo_eps:g} -> {sc.hgo_eps / 2:g} s) "
         "reduces the observation error and converges sooner",
         "smaller error, faster (we test: the steady |[e_pos, e_vel]| under the gust and the time "
         f"to enter the {band:.3g} m band before it both smaller)",
         f"steady {ss1:.3f} -> {ss2:.3f}; settles {t1:.3f} -> {t2:.3f} s", ss2 < ss1 and t2 < t1,
         {"hgo_eps": sc.hgo_eps, "near_zero_frac": sc.near_zero_frac}, cond,
         "a contradiction in the paper: the HGO's peaking (1/eps) delays its entry into the band")


def _smo_rows(out, sc, s, part, rv, cond, d, tg):
    obs, ctl, res = part
    f = sc.near_zero_frac
    s["window_s"] = sc.window_s
    pb, vb = f * s["move_m"], f * s["peak_speed_m_s"]
    ok = s["est_pos_before"] <= pb and s["est_vel_before"] <= vb and s["track_before"] <= pb
    _add(out, "smo-no-wind-converge", "SMO + backstepping without wind: tracking and estimate "
         "converge", f"satisfactory, errors vanish (we test, last {sc.window_s:g} s before the "
         f"gust: |e_pos|, |track| <= {pb:.3g} m, |e_vel| <= {vb:.3g} m/s)",
         f"|e_pos| {s['est_pos_before']:.1e} m, |e_vel| {s['est_vel_before']:.1e} m/s, |track| "
         f"{s['track_before']:.1e} m", ok, {"near_zero_frac": f}, cond,
         "our deviation: the SMO loop has not converged by the gust")
    zb, xb = f * s["z_step_m"], f * s["xy_move_m"]
    ez, drift = s["z_end"], s["z_drift_end"]
    ok = s["xy_end"] <= xb and drift <= f * abs(ez) and abs(ez) <= zb
    lam1 = np.broadcast_to(np.asarray(obs.config.lambda1, float), (6,))[5]
    lam2 = np.broadcast_to(np.asarray(obs.config.lambda2, float), (6,))[5]
    a7, a8 = ctl.config.alpha_z
    _add(out, "smo-gust-robust", "SMO: under the gust the loop stays robust: x, y errors vanish, "
         "z error constant near zero (as for the HGO)",
         f"robust (we test, last {sc.window_s:g} s: |x|, |y| <= {xb:.3g} m; z constant and |z| <= "
         f"{zb:.3g} m)", f"|x|,|y| {s['xy_end']:.1e} m; z {ez:+.3f} m (spread {drift:.1e})", ok,
         {k: rv[k] for k in ("alpha_z", "near_zero_frac") if k in rv}, cond,
         WHY_GAINS + f"the closed form |d|(1 + (a7 + a8) lambda1/lambda2)/(1 + a7 a8) gives "
         f"{an.z_closed_form(d, a7, a8, lam1 / lam2, 0.0):.2f} m at (a7, a8) = ({a7:g}, {a8:g})")
    lam1v = np.broadcast_to(np.asarray(obs.config.lambda1, float), (6,))
    reach = an.reaching(res, lam1v, sc.observer_dt_s, tg)
    worst = max(reach, key=lambda r: r["t1"] / r["bound"] if r["bound"] > 0 else math.inf)
    names = ("phi", "theta", "psi", "x", "y", "z")
    out.numbers["smo_reaching"] = reach
    _add(out, "smo-finite-time-reaching", "SMO step 1: each measured error (angles, positions) "
         "reaches its sliding surface in a finite time t1 within the bound",
         "finite t1 <= |e_q(0)| / (lambda1 - max|e_dq|) (we test: |e_q| stays within the sign's "
         "chatter band 2 lambda1 dt after t1, each of the 6 channels, before the gust)",
         "t1 " + ", ".join(f"{names[r['channel']]} {r['t1']:.3f}" for r in reach)
         + f" s; tightest {names[worst['channel']]}: bound {worst['bound']:.3f} s",
         all(r["ok"] for r in reach), None, cond,
         "our deviation: a channel leaves its surface again or reaches it past the bound")
    _step2_row(out, sc, res, reach, obs, cond, tg)


def _step2_row(out, sc, res, reach, obs, cond, tg):
    """Step 2 on the position channels: after t1 does e_dq vanish in finite time (its decay
    speeding up as it shrinks) or exponentially at lambda2/lambda1 (equivalent injection)?"""
    lam1 = np.broadcast_to(np.asarray(obs.config.lambda1, float), (6,))
    lam2 = np.broadcast_to(np.asarray(obs.config.lambda2, float), (6,))
    rows = []
    for r in reach[3:]:
        c = r["channel"]
        dq = CHANNELS[c][1]
        floor = 4.0 * lam2[c] * sc.observer_dt_s    # e_dq's own chatter: lambda2 dt per step
        e = res.est_error[:, dq]
        hi = 0.5 * float(np.max(np.abs(e[res.t >= r["t1"]]))) if math.isfinite(r["t1"]) else 0.0
        early, late = an.decay_rates(res.t, e, r["t1"], tg, hi, floor)
        rows.append((c, early, late, lam2[c] / lam1[c]))
    good = [x for x in rows if math.isfinite(x[1]) and math.isfinite(x[2])]
    finite = bool(good) and all(late > 2.0 * early for _, early, late, _ in good)
    txt = "; ".join(f"{('x', 'y', 'z')[c - 3]} {early:.1f} then {late:.1f} 1/s (lambda2/lambda1 "
                    f"{k:g})" for c, early, late, k in rows)
    out.numbers["smo_step2_rates"] = rows
    _add(out, "smo-step2-finite-time", "SMO step 2: after t1 the velocity error vanishes in a "
         "finite time",
         "finite time (we test: log|e_dq| falls more than twice as fast over its second half-range "
         "(down to the chatter floor 4 lambda2 dt) as over its first; exponential decay does not)",
         f"decay rates {txt}", finite, None, cond,
         "a contradiction in the paper: its own step 2 (dV2 = e2(g1 - lambda2 e2/lambda1)) is "
         "linear on the surface, an exponential decay at lambda2/lambda1, not finite time")


def _compare_rows(out, sc, sums, rv, cond, tg, tie):
    m = sc.better_margin
    for key, stat, claim, what in (
            ("no-wind-smo-better", "rms_no_wind", "without wind: SMO's position + velocity "
             "estimation error smaller than HGO's", f"RMS over [0, {tg:g}) s, before the gust"),
            ("gust-smo-better", "rms_run", "with the gust: SMO's position + velocity estimation "
             "error smaller than HGO's", "RMS over the whole run"),
            ("gust-smo-better-attitude", "rms_att_run", "with the gust: SMO's Euler angle + "
             "angular rate estimation error smaller than HGO's", "RMS over the whole run")):
        if "smo" not in sums or "hgo" not in sums:
            missing = [n for n in OBSERVERS if n not in sums]
            out.blocked(claim, "SMO < HGO", f"no completed run of {', '.join(missing)}", key=key)
            continue
        s, h = sums["smo"][stat], sums["hgo"][stat]
        rel = (s - h) / h
        out.numbers[f"rel_{stat}"] = rel
        S, H = sums["smo"], sums["hgo"]
        if stat == "rms_no_wind":
            why = (WHY_GAINS + f"nor the initial estimate: from our offset start the SMO's reaching "
                   f"(e_vel driven at lambda2 until e_q is on its surface) peaks at "
                   f"{S['peak_trans_no_wind']:.2f} vs the HGO's {H['peak_trans_no_wind']:.2f}, and "
                   f"after 1 s its sign chatters at {S['late_trans_no_wind']:.0e} vs "
                   f"{H['late_trans_no_wind']:.0e}")
        elif stat == "rms_att_run":
            why = (WHY_GAINS + f"both RMS are the first second's transient from the start offset "
                   f"(peaks SMO {S['peak_att_run']:.2f}, HGO {H['peak_att_run']:.2f}); after it the "
                   f"SMO chatters at {S['late_att_run']:.0e} vs {H['late_att_run']:.0e}")
        else:
            why = (WHY_GAINS + "the steady biases under the gust are a1 eps |d|/a2 (HGO) vs "
                   f"lambda1 |d|/lambda2 (SMO): the HGO's is the smaller for eps < {tie:.3g} s")
        _add(out, key, claim, f"SMO < HGO (we test: {what}, smaller by more than {m:.0%})",
             f"SMO {s:.3e}, HGO {h:.3e} ({rel:+.1%})", rel < -m,
             {"hgo_eps": sc.hgo_eps}, cond, why)
    if "smo" in sums and "hgo" in sums:
        s, h = sums["smo"]["rms_after"], sums["hgo"]["rms_after"]
        out.beyond("after the gust only: SMO's position + velocity estimation error vs HGO's",
                   "diagnostic (RMS over t >= tg)", f"SMO {s:.3e}, HGO {h:.3e} "
                   f"({(s - h) / h:+.1%})", s < h * (1 - m), key="after-gust-smo-better",
                   reading={"hgo_eps": sc.hgo_eps}, condition=cond)


def _z_gain(v) -> float:
    """The z channel's entry of a per-channel gain (state.CHANNELS order) or the scalar."""
    return float(np.broadcast_to(np.asarray(v, dtype=float), (6,))[5])


def _tie_eps(parts) -> float:
    """The HGO eps at which its steady vz bias a1 eps / a2 equals the SMO's lambda1 / lambda2."""
    if "hgo" not in parts or "smo" not in parts:
        return math.nan
    h, s = parts["hgo"][0].config, parts["smo"][0].config
    return _z_gain(s.lambda1) / _z_gain(s.lambda2) * _z_gain(h.a2) / _z_gain(h.a1)


def _closed_form_rows(out, sc, name, s, part, rv, cond, d):
    """Beyond the paper: the steady vz bias and z error against their closed forms."""
    obs, ctl, _ = part
    a7, a8 = ctl.config.alpha_z
    if name == "hgo":
        c = obs.config
        a1 = float(np.broadcast_to(np.asarray(c.a1, float), (6,))[5])
        a2 = float(np.broadcast_to(np.asarray(c.a2, float), (6,))[5])
        vb, pb = a1 * c.eps / a2, c.eps ** 2 / a2
        form = "a1 eps |d| / a2"
    else:
        c = obs.config
        vb = float(np.broadcast_to(np.asarray(c.lambda1, float), (6,))[5]
                   / np.broadcast_to(np.asarray(c.lambda2, float), (6,))[5])
        pb, form = 0.0, "lambda1 |d| / lambda2"
    pv, pz = vb * abs(d), an.z_closed_form(d, a7, a8, vb, pb)
    mv, mz = abs(s["vz_bias_end"]), abs(s["z_end"])
    out.numbers[f"{name}_vz_bias_pred"] = pv
    out.numbers[f"{name}_z_pred"] = pz
    ok = abs(mv - pv) <= 0.05 * pv and abs(mz - pz) <= 0.05 * pz
    out.beyond(f"{name.upper()}: steady vz bias and z error follow the closed forms",
               f"vz bias {form} = {pv:.3f} m/s; z error {pz:.3f} m (within 5 %)",
               f"vz bias {mv:.3f} m/s, z error {mz:.3f} m", ok, key=f"{name}-closed-form",
               reading=rv, condition=cond)


def _upward_row(out, sc, veh, seed, gains, cond):
    """The gust pointing up (+|F_z|), from hover holding the origin, for 3 s: reported, not
    hidden (beyond the paper: its Simulink thrust had no floor)."""
    name = sc.observers[0]
    fz = abs(sc.gust_force_n[2])
    claim = (f"{name.upper()}: with the gust pointing UP (+{fz:g} N > weight "
             f"{veh.hover_thrust_n:.2f} N) a small steady z error remains")
    try:
        obs, ctl, _ = _parts(sc, name, veh, gains)
    except common.Missing as exc:
        out.blocked(claim, "small constant z error", str(exc), key="upward-gust", beyond=True)
        return
    x0 = hover_state()
    res = simulate(veh, obs, ctl, None, x0, x0.copy(), 3.0, physics_dt=sc.physics_dt_s,
                   observer_dt=sc.observer_dt_s, control_dt=sc.control_dt_s,
                   gusts=[Gust((0.0, 0.0, fz), start_s=0.5)], seed=seed)
    ez = float(res.pos_error[-1, 2])
    umin = float(np.min(res.u[res.after(0.5), 0]))
    out.numbers["upward_z_error_m"] = ez
    zb = sc.near_zero_frac * out.numbers.get(f"{name}_z_step_m", 1.0)
    out.beyond(claim, "small constant z error (the paper's model has unbounded thrust)",
               f"z error {ez:+.2f} m 2.5 s after the gust, thrust floor {umin:.2f} N: the rotors "
               "cannot pull down", abs(ez) <= zb, key="upward-gust", condition=cond)


def plot(out: Outcome, out_dir) -> list:
    from mavobs.experiments import ireaco2013_plots

    return ireaco2013_plots.plot(out, out_dir)
