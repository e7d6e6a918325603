"""Paper 2 (ekbf_smc): EKBF + sliding-mode control with the GA-tuned Table 2 gains, from rest at
the origin with the angles phi, theta, psi at pi/4, to the position (2, 2, 2) m with level
attitude; aerodynamic drag C = 0.25 in the plant (section "Simulation result").

All 12 states are measured (H = I12) with white noise of the paper's R = diag(1e-4 I7, 1e-3 I5)
(paper order [x, dx, y, dy, z, dz, phi | dphi, theta, dtheta, psi, dpsi]); the filter starts at
the zero state ("estimate_start") with its own P0. The EKBF's model f (eq. 14) and the control
laws (eq. 26-27) have no aerodynamic term: they are built on the vehicle without its drag
(``laws_model_aero = false``), the plant keeps it (eq. 10).

One row per claim of the paper (Sec. 5 and its Figs. 2-7, Table 2): the angles settle in under
2 s (Fig. 2), the position is reached (Fig. 3), the estimation errors are small (Figs. 4-5), the
rotor speeds settle at hover (Fig. 6), the tracking stays good with the aerodynamic forces
(Fig. 7), Table 2 is the GA's optimum of J (eq. 29). The numbers the paper does not print are
the readings of configs/experiments/ekbf_smc.toml (initial rates, settling band, the effort
weight of J). The claims under noise hold on the 95 % interval of their number over
``ci_seeds`` seeds (:func:`_seed_metrics`, run with :func:`mavobs.experiments.envelope.pmap`).
The figures are :mod:`mavobs.experiments.ekbf_smc_plots`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.controllers import load_controller_config
from mavobs.experiments import common, envelope
from mavobs.experiments import ekbf_smc_cost as jcost
from mavobs.experiments import readings as _readings
from mavobs.experiments.claims import Outcome
from mavobs.model import mixing
from mavobs.model.params import load_vehicle
from mavobs.model.state import ATT, MASK_FULL, PHI, PSI, THETA, from_paper, zero_state
from mavobs.simulate import simulate

NAME = "ekbf_smc"
ANGLES = (("roll", PHI), ("pitch", THETA), ("yaw", PSI))


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/ekbf_smc.toml (every field documented there)."""

    vehicle: str = "ekbf_smc"
    target_m: tuple[float, float, float] = (2.0, 2.0, 2.0)
    rotational_start: float = math.pi / 4
    rate_start_rad_s: float = 0.0
    duration_s: float = 10.0
    quick_duration_s: float = 3.0
    physics_dt_s: float = 0.001
    observer_dt_s: float = 0.001
    control_dt_s: float = 0.001
    observer: str = "ekbf"
    controller: str = "smc"
    noise_var_paper_order: tuple[float, ...] = (1e-4,) * 7 + (1e-3,) * 5
    estimate_start: str = "zero"
    laws_model_aero: bool = False
    settle_band: float = 0.05
    settle_limit_s: float = 2.0
    est_from_s: float = 2.0
    ci_seeds: int = 30
    j_duration_s: float = 6.0
    j_dt_s: float = 0.005
    j_perturb: float = 0.1
    j_effort_weight: float = 1e-4

    def __post_init__(self):
        if self.estimate_start not in ("zero", "truth"):
            raise ValueError("estimate_start must be 'zero' or 'truth'")
        if len(self.noise_var_paper_order) != 12:
            raise ValueError("noise_var_paper_order needs 12 values")
        common.check_timing(self, self.physics_dt_s,
                            {"observer_dt_s": self.observer_dt_s,
                             "control_dt_s": self.control_dt_s},
                            {"duration_s": self.duration_s,
                             "quick_duration_s": self.quick_duration_s})
        common.check_names([("observer", self.observer)], [("controller", self.controller)])
        common.check_ranges(self, {
            "target_m": (-100.0, 100.0, "m"),
            "rotational_start": (-math.pi / 2, math.pi / 2, ("rad (tilted past 90 deg the "
                                 "model's Euler angles are singular)")),
            "rate_start_rad_s": (-10.0, 10.0, "rad/s"),
            "noise_var_paper_order": (0.0, 1.0, "(state unit)^2"),
            "settle_band": (1e-6, 1.0, "(fraction of the step)"),
            "settle_limit_s": (0.0, self.duration_s, "s (within duration_s)"),
            "est_from_s": (0.0, min(self.duration_s, self.quick_duration_s), ("s (before the "
                           "end of the shorter run)")),
            "ci_seeds": (1, 1000, "seeds"),
            "j_duration_s": (0.1, 60.0, "s"),
            "j_dt_s": (1e-4, 0.02, "s"),
            "j_perturb": (1e-3, 0.9, "(fraction of each gain)"),
            "j_effort_weight": (0.0, 1e6, ""),
        })
        if self.j_dt_s >= self.j_duration_s:
            raise ValueError("j_dt_s must be below j_duration_s")


def load(path=None) -> Scenario:
    return _readings.load(Scenario, NAME, path)[0]


def readings(config=None) -> dict:
    """{name: Reading} declared in the scenario file (``[readings.*]``)."""
    return _readings.load(Scenario, NAME, config)[1]


def initial_state(sc: Scenario) -> np.ndarray:
    """x0: at rest at the origin, the angles at ``rotational_start``, their rates at
    ``rate_start_rad_s``."""
    xp = np.zeros(12)
    xp[6:12:2] = sc.rotational_start    # paper order: phi, dphi, theta, dtheta, psi, dpsi
    xp[7:12:2] = sc.rate_start_rad_s
    return from_paper(xp, NAME)


def _vehicles(sc: Scenario):
    """(plant vehicle, the vehicle the EKBF and SMC are built on)."""
    veh = load_vehicle(sc.vehicle)
    laws = veh if sc.laws_model_aero else dataclasses.replace(veh, drag_area_m2=0.0)
    return veh, laws


#: the scenario fields only the claims' numbers read (the simulation does not depend on them)
_METRIC_ONLY = ("settle_band", "settle_limit_s", "est_from_s", "ci_seeds", "j_duration_s",
                "j_dt_s", "j_perturb", "j_effort_weight")


def _sim_part(sc: Scenario) -> Scenario:
    """``sc`` with the metric-only fields at their defaults: the key of the runs' cache."""
    return dataclasses.replace(sc, **{f: Scenario.__dataclass_fields__[f].default
                                      for f in _METRIC_ONLY})


def _simulate(sc: Scenario, gains, seed: int, T: float, plant_aero: bool = True):
    """One closed-loop run. The --envelope reruns the experiment at each grid point of the
    readings, and most of them (the band, the J weight) change no run: the runs are cached
    per process on (scenario without its metric-only fields, gains config, seed, T, drag)."""
    return _simulate_cached(_sim_part(sc), gains, seed, T, plant_aero)


@functools.lru_cache(maxsize=4)
def _simulate_cached(sc: Scenario, gains, seed: int, T: float, plant_aero: bool):
    veh, laws = _vehicles(sc)
    plant = veh if plant_aero else dataclasses.replace(veh, drag_area_m2=0.0)
    obs = common.observer(sc.observer, laws, mask=MASK_FULL)
    ctl = common.controller(sc.controller, laws, gains)
    tx, ty, tz = sc.target_m
    traj = common.trajectory(f"hold:{tx},{ty},{tz},0")
    x0 = initial_state(sc)
    x_hat0 = zero_state() if sc.estimate_start == "zero" else x0.copy()
    noise_std = from_paper(np.sqrt(np.asarray(sc.noise_var_paper_order)), NAME)
    return simulate(plant, obs, ctl, traj, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                    observer_dt=sc.observer_dt_s, control_dt=sc.control_dt_s,
                    noise_std=noise_std, seed=seed)


@functools.lru_cache(maxsize=8)
def _costs(sc: Scenario, gains) -> tuple[dict, dict]:
    """(J around the gains on the paper's weights, J on the project's), cached per process
    on the scenario and the gains config (the band's grid points share them)."""
    veh, _ = _vehicles(sc)
    js = jcost.JScenario(target_m=tuple(sc.target_m), start_rot=sc.rotational_start,
                         rate_start=sc.rate_start_rad_s, duration_s=sc.j_duration_s,
                         dt_s=sc.j_dt_s, **jcost.paper_weights(sc.j_effort_weight))
    return jcost.evaluate(veh, gains, js, sc.j_perturb), jcost.project_weights(veh, gains, js)


def rotor_speeds(res, veh) -> np.ndarray:
    """(N, 4) rad/s: the rotor speeds realising each logged commanded wrench (eq. 5 inverted,
    squared speeds clipped to the rotor limits, as the runner applies them)."""
    w2 = np.linalg.solve(mixing.mixer_matrix(veh), res.u[:, :4].T).T
    return np.sqrt(np.clip(w2, veh.rotor_speed_min_rad_s ** 2, veh.rotor_speed_max_rad_s ** 2))


def _seed_metrics(sc: Scenario, res, veh) -> dict:
    """The numbers of the claims under noise, from one run."""
    b = sc.settle_band
    m: dict = {"diverged": bool(res.diverged), "reason": res.reason}
    if res.diverged:
        return m
    for a, k in ANGLES:
        m[f"settle_{a}_s"] = metrics.settling_time(res.t, res.x[:, k], 0.0,
                                                   start=sc.rotational_start, band=b)
    for j, (a, k) in enumerate(ANGLES[:2]):
        err = res.att_target[:, j] - res.x[:, k]
        m[f"settle_cmd_{a}_s"] = metrics.settling_time(res.t, err, 0.0,
                                                       start=sc.rotational_start, band=b)
    ts_pos = [metrics.settling_time(res.t, res.x[:, i], sc.target_m[i], start=0.0, band=b)
              for i in range(3)]
    m["settle_pos_s"] = ts_pos
    m["settle_pos_max_s"] = max(ts_pos)
    m["final_pos_error_m"] = float(np.linalg.norm(res.pos_error[-1]))
    w = rotor_speeds(res, veh)
    wh = veh.hover_rotor_speed_rad_s
    ts_w = [metrics.settling_time(res.t, w[:, i], wh, start=0.0, band=b) for i in range(4)]
    m["settle_rotor_s"] = ts_w
    m["settle_rotor_max_s"] = max(ts_w)
    m["final_rotor_rad_s"] = w[-min(len(w), 1000):].mean(axis=0).tolist()
    late = res.after(sc.est_from_s)
    rms_est = metrics.rms(res.est_error[late])
    rms_meas = metrics.rms(res.y[late] - res.x[late])
    m["est_over_meas_rms_max"] = float(np.max(rms_est / rms_meas))
    m["rms_est_att_rad"] = rms_est[ATT].tolist()
    return m


def _task(item):
    """One unit of work for :func:`envelope.pmap` (picklable): ("seed", sc, gains, seed, T,
    keep) -> (metrics, SimResult or None); ("noaero", sc, gains, seed, T) -> SimResult;
    ("cost", sc, gains) -> (J around Table 2 on the paper's weights, J on the project's)."""
    kind, sc, gains = item[:3]
    if kind == "cost":
        return _costs(dataclasses.replace(sc, settle_band=Scenario.settle_band,
                                          settle_limit_s=Scenario.settle_limit_s,
                                          est_from_s=Scenario.est_from_s,
                                          ci_seeds=Scenario.ci_seeds), gains)
    seed, T = item[3], item[4]
    if kind == "noaero":
        return _simulate(sc, gains, seed, T, plant_aero=False)
    res = _simulate(sc, gains, seed, T)
    veh, _ = _vehicles(sc)
    return _seed_metrics(sc, res, veh), (res if item[5] else None)


def _noise_stat(values, ok) -> tuple[bool, list | None, str]:
    """(holds, ci95, text) of a number over seeds: ``ok(v)`` of the single value for one seed,
    of the interval's worse end (``ok(hi)``) for more; a non-finite value fails."""
    vals = [float(v) for v in values]
    bad = [v for v in vals if not math.isfinite(v)]
    ci = envelope.ci95(vals) if not bad else None
    if bad:
        return False, None, f"{len(bad)} of {len(vals)} seeds never within the band"
    if ci is None:
        return bool(ok(vals[0])), None, ""
    return bool(ok(ci[1])), ci, f"95 % interval [{ci[0]:.3g}, {ci[1]:.3g}] over {len(vals)} seeds"


def run(seed: int = 0, quick: bool = False, config=None, gains=None, overrides=None,
        seeds=None, engine=None) -> Outcome:
    """The experiment; ``gains`` a controller config file (e.g. from ``mavobs tune``)
    replacing the shipped one; ``overrides`` {reading: value}; ``seeds`` for the claims under
    noise (default ``ci_seeds``, --quick 3), run on ``engine`` when given."""
    sc0, rd = _readings.load(Scenario, NAME, config)
    sc = _readings.apply(sc0, rd, overrides)
    out = Outcome(NAME)
    T = sc.quick_duration_s if quick else sc.duration_s
    n = int(seeds) if seeds is not None else (3 if quick else sc.ci_seeds)
    try:
        veh, laws = _vehicles(sc)
        common.observer(sc.observer, laws, mask=MASK_FULL)
        common.controller(sc.controller, laws, gains)
        # the gains as a config (hashable: the runs' cache key is its content, not a path)
        gains = load_controller_config(sc.controller, gains)
        tx, ty, tz = sc.target_m
        common.trajectory(f"hold:{tx},{ty},{tz},0")
    except common.Missing as exc:
        for a, _ in ANGLES:
            out.blocked(f"{a} settles in < 2 s", "< 2 s", str(exc), key=f"{a}-settles-2s")
        return out
    items = [("seed", sc, gains, seed + i, T, i == 0) for i in range(n)]
    items += [("noaero", sc, gains, seed, T),
              ("cost", sc, gains if sc.controller == "smc" else None)]
    results = envelope.pmap(_task, items, engine)
    per_seed = [r[0] for r in results[:n]]
    res = results[0][1]
    res_noaero = results[n]
    j_paper, j_project = results[n + 1]
    out.runs["ekbf_smc"] = res
    out.runs["ekbf_smc_noaero"] = res_noaero
    out.runs["scenario"] = sc
    out.numbers["seeds"] = n

    def rv(names):
        return _readings.values(rd, sc, names)

    cond = (f"{T:g} s at 1 kHz, noise R = diag(1e-4 I7, 1e-3 I5), seeds {seed}..{seed + n - 1}"
            + (" (--quick: indicative only)" if quick else ""))
    bad = [m for m in per_seed if m["diverged"]]
    if bad:
        out.add("EKBF + SMC closed loop runs", "stabilises",
                f"diverged in {len(bad)} of {n} seeds: {bad[0]['reason']}", False,
                key="loop-runs", condition=cond,
                why="our deviation: the closed loop diverged on the project's plant")
        _cost_rows(out, sc, rd, j_paper, j_project)
        return out
    m0 = per_seed[0]
    out.numbers.update({k: v for k, v in m0.items() if k not in ("diverged", "reason")})
    lim, band = sc.settle_limit_s, sc.settle_band
    for a, _ in ANGLES:
        vals = [m[f"settle_{a}_s"] for m in per_seed]
        holds, ci, txt = _noise_stat(vals, lambda v: v < lim)
        out.numbers[f"settle_{a}_s_all"] = vals
        out.add(f"{a} angle back to level (within {band:.0%} of the pi/4 step) in < {lim:g} s",
                f"< {lim:g} s; holds if the 95 % interval's upper end is below it",
                f"{vals[0]:.2f} s (seed {seed})" + (f"; {txt}" if txt else ""), holds,
                key=f"{a}-settles-2s",
                quote="It can be seen that the controller succeeded in controlling the roll, "
                      "pitch, and yaw angles of the quadrotor in less than 2s",
                where="Sec. 5, Fig. 2", reading=rv(["rate_start_rad_s", "settle_band"]),
                ci95=ci, condition=cond,
                why="" if holds else _why_settle(a, sc))
    vals = [m["settle_pos_max_s"] for m in per_seed]
    holds, ci, txt = _noise_stat(vals, lambda v: v < T)
    ts = m0["settle_pos_s"]
    out.add(f"position stabilised at {tuple(sc.target_m)} m: x, y, z within {band:.0%} of "
            f"the 2 m step before the run ends ({T:g} s)",
            "stabilised (no time printed); we test the slowest axis settles within the run "
            "(the 95 % interval's upper end)",
            "x, y, z settle at " + ", ".join(f"{v:.2f}" for v in ts) + f" s (seed {seed}); "
            f"final error {m0['final_pos_error_m']:.3f} m" + (f"; slowest axis {txt}" if txt else ""),
            holds, key="position-stabilised",
            quote="Fig.3 shows quadrotor dynamics are stabilized following the given position",
            where="Sec. 5, Fig. 3", reading=rv(["settle_band"]), ci95=ci, condition=cond,
            why="" if holds else "the paper's omission: no duration is printed and alpha_z = "
                "0.60 (Table 2) is the slowest surface; the run ends before z is in the band")
    vals = [m["est_over_meas_rms_max"] for m in per_seed]
    holds, ci, txt = _noise_stat(vals, lambda v: v < 1.0)
    out.add(f"EKBF estimation errors small: RMS(estimate - truth) below the RMS of the "
            f"measurement noise in all 12 states (t >= {sc.est_from_s:g} s)",
            "'good tracking' of the estimates (no number); we test the worst ratio < 1 (the "
            "95 % interval's upper end)",
            f"worst RMS(est)/RMS(noise) {vals[0]:.2f} (seed {seed})"
            + (f"; {txt}" if txt else ""), holds, key="ekbf-estimation",
            quote="Fig.4 and Fig.5, show the estimated errors results, obtained for the attitude "
                  "and position stabilization of the mini aircraft controller based EKF "
                  "observer that ensures a good tracking presents",
            where="Sec. 5, Figs. 4-5", ci95=ci, condition=cond,
            why="" if holds else "our deviation: the EKBF does not filter below its own "
                "measurement noise on the project's plant")
    wh = veh.hover_rotor_speed_rad_s
    vals = [m["settle_rotor_max_s"] for m in per_seed]
    holds, ci, txt = _noise_stat(vals, lambda v: v < T)
    out.add(f"rotor speeds settle at the hover speed sqrt(m g / 4 b) = {wh:.1f} rad/s: all "
            f"four within {band:.0%} of it before the run ends",
            "stable (no number); we test the slowest rotor settles within the run (the 95 % "
            "interval's upper end)",
            "rotors settle at " + ", ".join(f"{v:.2f}" for v in m0["settle_rotor_s"])
            + f" s (seed {seed}); last-second mean "
            + ", ".join(f"{v:.1f}" for v in m0["final_rotor_rad_s"]) + " rad/s"
            + (f"; slowest rotor {txt}" if txt else ""), holds, key="rotor-speeds-hover",
            quote="Fig.6 shows the stability rotor speed response of a quadrotor during "
                  "hovering", where="Sec. 5, Fig. 6", reading=rv(["settle_band"]), ci95=ci,
            condition=cond + "; rotor speeds of the commanded wrench (eq. 5 inverted)",
            why="" if holds else "our deviation: the measurement noise through the EKBF and "
                "the SMC keeps the rotor commands outside the band")
    _aero_row(out, sc, rd, res, res_noaero, veh, T, seed, per_seed)
    _cost_rows(out, sc, rd, j_paper, j_project)
    for a, _ in ANGLES[:2]:
        vals = [m[f"settle_cmd_{a}_s"] for m in per_seed]
        h, ci, txt = _noise_stat(vals, lambda v: v < lim)
        out.beyond(f"(inner loop) {a} error to the attitude the SMC commands within "
                   f"{band:.0%} of pi/4 in < {lim:g} s",
                   f"< {lim:g} s (Fig. 2 read as attitude tracking; yaw's command is the "
                   "constant 0, the yaw row above)",
                   f"{vals[0]:.2f} s" + (f"; {txt}" if txt else ""), h,
                   key=f"inner-loop-{a}", reading=rv(["rate_start_rad_s", "settle_band"]),
                   ci95=ci, condition=cond)
    return out


def _why_settle(axis: str, sc: Scenario) -> str:
    if axis == "yaw":
        return ("the paper's omission: yaw's surface starts at |s0| = alpha pi/4 + dpsi0 and "
                "is reached at K_yaw = 1.89 rad/s^2 (Table 2), no margin left for the band and "
                "initial rates the paper does not print")
    return (f"a contradiction in the paper: its desired angles are 0 (Sec. 5) while x and y "
            f"fly 2 m (Fig. 3), which takes a tilt: the position loop's commanded {axis} holds "
            f"the angle off level past {sc.settle_limit_s:g} s")


def _aero_row(out, sc, rd, res, res0, veh, T, seed, per_seed) -> None:
    """Fig. 7: the path with the plant's aerodynamic drag against the path without, same seed
    (the same noise draws: their difference is the drag's effect)."""
    band = sc.settle_band
    step = float(np.max(np.abs(np.asarray(sc.target_m))))
    n = min(len(res.t), len(res0.t))
    dev = np.abs(res.x[:n, 0:3] - res0.x[:n, 0:3]).max(axis=0)
    speed = float(np.max(np.linalg.norm(res.x[:, 3:6], axis=1)))
    f_peak = 0.5 * veh.air_density_kg_m3 * veh.drag_area_m2 * max(veh.drag_cd) * speed ** 2
    settled = all(math.isfinite(m["settle_pos_max_s"]) for m in per_seed)
    holds = bool(dev.max() < band * step and settled and not res0.diverged)
    out.numbers["aero_path_dev_m"] = dev.tolist()
    out.add(f"tracking unchanged by the aerodynamic forces (eq. 9-10, C = 0.25, not in the "
            f"laws): the path moves less than {band:.0%} of the {step:g} m step and still "
            "settles", "'excellent' (no number); we test |path(aero) - path(no aero)| "
            "< band x step and the position row's settling",
            "largest path change x, y, z " + ", ".join(f"{v * 100:.2f}" for v in dev)
            + f" cm; peak speed {speed:.2f} m/s, peak drag {f_peak:.3f} N", holds,
            key="tracking-under-aero",
            quote="Fig.7 indicates an excellent reference tracking performance even if external "
                  "disturbances originated by aerodynamic forces and moments are considered",
            where="Sec. 5, Fig. 7", reading=_readings.values(rd, sc, ["settle_band"]),
            condition=f"{T:g} s, seed {seed} with and without drag (A = {veh.drag_area_m2:g} "
                      "m^2, ours: the paper prints no area); the rotor rolling moments of eq. 3 "
                      "need C_R and r, which the paper does not print, and are not modelled",
            why="" if holds else "our deviation: the unmodelled drag moves the path beyond the "
                "band on the project's plant")


def _cost_rows(out, sc, rd, jp, jq) -> None:
    holds = jp["J_base"] <= min(jp["best_perturbed"], jp["J_ga"])
    rel = 100.0 * (jp["best_perturbed"] / jp["J_base"] - 1.0)
    cond = (f"J over {sc.j_duration_s:g} s at dt {sc.j_dt_s:g} s on the GA's batched plant "
            "(state feedback, no noise; the SMC there models the drag), same start and target")
    out.add("Table 2 is the GA's optimum of J (eq. 29, R and Q the eq. 18 matrices): no "
            f"+-{sc.j_perturb:.0%} move of one gain and no other GA result lowers J",
            "Table 2 (GA-tuned); we test J(Table 2) <= J of the 24 perturbed sets and of "
            "smc_ga.toml",
            f"J(Table 2) {jp['J_base']:.4g}; {jp['n_lower']} of {jp['n_perturbed']} perturbed "
            f"sets lower it, best {jp['best_perturbed']:.4g} ({jp['best_perturbed_name']}, "
            f"{rel:+.1f} %); smc_ga.toml {jp['J_ga']:.4g}", holds, key="table2-ga-optimum",
            quote="full GA-tuned parameters of the designed controller (alpha_1, ..., alpha_6, "
                  "k_1, ..., k_6) resulted from the computations of section 4.1 have been "
                  "shown in table 2",
            where="Sec. 4.1, eq. (29), Table 2",
            reading=_readings.values(rd, sc, ["rate_start_rad_s", "j_effort_weight"]),
            condition=cond,
            why="" if holds else "the paper's omission: eq. 29's weights (a 12th-order Q "
                "cannot weigh the 4 inputs), the GA's scenario and horizon are not printed; "
                + (f"on our reading a neighbour of Table 2 is {-rel:.1f} % lower"
                   if jp["best_perturbed"] < jp["J_base"] else
                   "on our reading the project's GA result is lower"))
    out.numbers["J"] = jp
    out.numbers["J_project"] = jq
    out.beyond("with the project's own J weights (tune/cost.py), the project's GA result "
               "smc_ga.toml beats Table 2", "issue 16: J 11.5 vs Table 2's 34.4 (rates at pi/4)",
               f"J(Table 2) {jq['J_base']:.4g}, J(smc_ga.toml) {jq['J_ga']:.4g}",
               jq["J_ga"] < jq["J_base"], key="j-project-weights",
               reading=_readings.values(rd, sc, ["rate_start_rad_s"]), condition=cond)


def plot(out: Outcome, out_dir) -> list:
    from mavobs.experiments import ekbf_smc_plots

    return ekbf_smc_plots.plot(out, out_dir)
