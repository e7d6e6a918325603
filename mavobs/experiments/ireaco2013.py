"""Paper 1 (ireaco2013): HGO and SMO, each closed with backstepping, point-to-point tracking with
a 6 N wind gust along z from t = 10 s (Section V).

The paper prints neither the trajectory nor the observer gains nor the vehicle ("[9]"): the
vehicle is configs/vehicles/ireaco2013.toml (OS4 set), the observers and controller use their
shipped configs (configs/observers/hgo.toml, smo.toml, configs/controllers/backstepping.toml),
and the scenario (mission, start offset of the estimate, tolerances) is
configs/experiments/ireaco2013.toml. Only angles and positions are measured (mask "pose").

Claims (DIGEST.md, paper 1): both observers + backstepping converge; under the gust the tracking
errors vanish except a small steady z error; the SMO's estimation error is smaller than the
HGO's, RMS over the run and after the gust. The estimation error compared is the translational
one, position and velocity (the paper's Figs. 10-11 and 20-21), as the norm per sample of
``x_hat - x`` over [x, y, z, vx, vy, vz] in SI (m and m/s summed as numbers).

What decides that comparison: the model copy inside both observers does not know the gust, an
unknown constant acceleration d = F_z/m (12.3 m/s^2 here). The HGO's velocity estimate then
keeps the steady bias ``a1 eps / a2 * d`` (hgo module docstring); the SMO's, on its sliding
surface, ``lambda1 / lambda2 * d`` (the equivalent injection makes it a linear loop of rate
lambda2/lambda1). With the shipped configs both factors are 0.1, so the two observers tie under
the gust; the paper prints no gains, so its ranking cannot be checked beyond that.

The gust's sign: see configs/experiments/ireaco2013.toml (+6 N up exceeds the 4.77 N weight:
unflyable with rotors; the main runs push down, an extra row reports the upward case).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.experiments import common
from mavobs.experiments.claims import Outcome
from mavobs.model.disturbances import Gust
from mavobs.model.params import load_vehicle
from mavobs.model.state import MASK_POSE, POS, VEL, X, Y, Z, hover_state
from mavobs.simulate import simulate

NAME = "ireaco2013"


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/ireaco2013.toml (every field documented there)."""

    vehicle: str = "ireaco2013"
    mission: str = "p2p:1,1,2,5"
    duration_s: float = 25.0
    gust_force_n: tuple[float, float, float] = (0.0, 0.0, -6.0)
    upward_check: bool = True
    gust_start_s: float = 10.0
    quick_duration_s: float = 8.0
    quick_gust_start_s: float = 5.0
    physics_dt_s: float = 0.001
    observer_dt_s: float = 0.001
    control_dt_s: float = 0.001
    controller: str = "backstepping"
    observers: tuple[str, ...] = ("hgo", "smo")
    estimate_offset: tuple[float, ...] = (0.1, -0.1, 0.1, 0.2, -0.2, 0.2,
                                          0.05, -0.05, 0.05, 0.1, -0.1, 0.1)
    window_s: float = 2.0
    converge_est_tol: float = 0.01
    converge_track_tol_m: float = 0.05
    xy_tol_m: float = 0.02
    z_steady_max_m: float = 0.25
    z_steady_drift_m: float = 0.01
    better_margin: float = 0.01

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
        common.check_names([("observers", o) for o in self.observers], [("controller", self.controller)])
        common.check_ranges(self, {
            "gust_force_n": (-100.0, 100.0, "N"),
            "gust_start_s": (0.0, self.duration_s, "s (within duration_s)"),
            "quick_gust_start_s": (0.0, self.quick_duration_s, "s (within quick_duration_s)"),
            "estimate_offset": (-10.0, 10.0, "(m, m/s, rad, rad/s)"),
            "window_s": (self.observer_dt_s, min(self.gust_start_s, self.quick_gust_start_s),
                         "s (a window before the gust)"),
            "converge_est_tol": (1e-9, 100.0, ""),
            "converge_track_tol_m": (1e-9, 100.0, "m"),
            "xy_tol_m": (1e-9, 100.0, "m"),
            "z_steady_max_m": (1e-9, 100.0, "m"),
            "z_steady_drift_m": (1e-9, 100.0, "m"),
            "better_margin": (0.0, 1.0, "(fraction)"),
        })


def load(path=None) -> Scenario:
    return common.load_scenario(Scenario, NAME, path)


def _trans_err(res) -> np.ndarray:
    e = res.est_error
    return np.linalg.norm(np.concatenate([e[:, POS], e[:, VEL]], axis=1), axis=1)


def run(seed: int = 0, quick: bool = False, config=None, gains=None) -> Outcome:
    """The experiment; ``gains`` a controller config file (e.g. from ``mavobs tune``)
    replacing the shipped one."""
    sc = load(config)
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    T = sc.quick_duration_s if quick else sc.duration_s
    tg = sc.quick_gust_start_s if quick else sc.gust_start_s
    x0 = hover_state()
    x_hat0 = x0 + np.asarray(sc.estimate_offset, dtype=float)
    out.numbers.update(duration_s=T, gust_start_s=tg)
    rms_run, rms_after = {}, {}
    for name in sc.observers:
        label = name.upper()
        try:
            obs = common.observer(name, veh, mask=MASK_POSE)
            ctl = common.controller(sc.controller, veh, gains)
            traj = common.trajectory(sc.mission)
        except common.Missing as exc:
            out.blocked(f"{label} + backstepping converge", "converge", str(exc))
            out.blocked(f"{label}: under the gust x, y errors vanish, z error constant",
                        "x, y -> 0, z constant", str(exc))
            out.blocked(f"{label}: that steady z error is small", "near zero", str(exc))
            continue
        res = simulate(veh, obs, ctl, traj, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                       observer_dt=sc.observer_dt_s, control_dt=sc.control_dt_s,
                       gusts=[Gust(tuple(sc.gust_force_n), start_s=tg)], seed=seed)
        out.runs[name] = res
        if res.diverged:
            out.add(f"{label} + backstepping converge", "converge",
                    f"run diverged: {res.reason}", False)
            continue
        before = (res.t >= tg - sc.window_s) & (res.t < tg)
        est_b = float(np.max(_trans_err(res)[before]))
        trk_b = float(np.max(np.linalg.norm(res.pos_error[before], axis=1)))
        ok = est_b < sc.converge_est_tol and trk_b < sc.converge_track_tol_m
        out.numbers[f"{name}_est_before_gust"] = est_b
        out.numbers[f"{name}_track_before_gust"] = trk_b
        out.add(f"{label} + backstepping converge (before the gust, last {sc.window_s:g} s)",
                f"converge (we test est < {sc.converge_est_tol:g}, track < "
                f"{sc.converge_track_tol_m:g} m)",
                f"max est err {est_b:.2e}, max track err {trk_b:.2e} m", ok)
        end = res.t >= res.t[-1] - sc.window_s
        e = res.pos_error[end]
        exy = float(np.max(np.abs(e[:, [X, Y]])))
        ez = float(np.mean(e[:, Z]))
        ez_drift = float(np.ptp(e[:, Z]))
        out.numbers[f"{name}_xy_after_gust"] = exy
        out.numbers[f"{name}_z_after_gust"] = ez
        out.numbers[f"{name}_z_drift_after_gust"] = ez_drift
        out.add(f"{label}: under the {sc.gust_force_n[2]:g} N z gust from t = {tg:g} s the x, y "
                f"errors vanish and the z error is constant (last {sc.window_s:g} s)",
                f"x, y -> 0, z constant (we test |x|,|y| < {sc.xy_tol_m:g} m, z drift < "
                f"{sc.z_steady_drift_m:g} m)",
                f"max |x|,|y| err {exy:.2e} m; z err drift {ez_drift:.1e} m",
                exy < sc.xy_tol_m and ez_drift < sc.z_steady_drift_m and ez != 0.0)
        out.add(f"{label}: that steady z error is small", f"near zero (we test |z| <= "
                f"{sc.z_steady_max_m:g} m)", f"z err {ez:+.3f} m", 0 < abs(ez) <= sc.z_steady_max_m)
        out.numbers[f"{name}_vz_bias_after_gust"] = float(np.mean(res.est_error[end, VEL][:, 2]))
        err = _trans_err(res)
        rms_run[name] = float(metrics.rms(err))
        rms_after[name] = float(metrics.rms(err[res.after(tg)]))
    if sc.upward_check and not quick and sc.observers:
        _upward_row(out, sc, veh, x0, x_hat0, T, tg, seed, gains)
    out.numbers["rms_run"] = rms_run
    out.numbers["rms_after_gust"] = rms_after
    for key, vals, what in (("run", rms_run, "over the run"),
                            ("after", rms_after, f"after the gust (t >= {tg:g} s)")):
        claim = f"SMO estimation error smaller than HGO's, RMS {what} (pos + vel)"
        if "smo" in vals and "hgo" in vals:
            rel = (vals["smo"] - vals["hgo"]) / vals["hgo"]
            out.numbers[f"rms_rel_{key}"] = rel
            out.add(claim, f"SMO < HGO (we test: by more than {sc.better_margin:.0%})",
                    f"SMO {vals['smo']:.3e}, HGO {vals['hgo']:.3e} ({rel:+.2%})",
                    rel < -sc.better_margin)
        else:
            missing = [n for n in ("hgo", "smo") if n not in vals]
            out.blocked(claim, "SMO < HGO", f"no completed run of {', '.join(missing)}")
    return out


def _upward_row(out, sc, veh, x0, x_hat0, T, tg, seed, gains):
    """The same run with the gust pointing up (+|F_z|): reported, not hidden."""
    name = sc.observers[0]
    fz = abs(sc.gust_force_n[2])
    claim = (f"{name.upper()}: with the gust pointing UP (+{fz:g} N > weight "
             f"{veh.hover_thrust_n:.2f} N) a small steady z error remains")
    try:
        obs = common.observer(name, veh, mask=MASK_POSE)
        ctl = common.controller(sc.controller, veh, gains)
        traj = common.trajectory(sc.mission)
    except common.Missing as exc:
        out.blocked(claim, "small constant z error", str(exc))
        return
    res = simulate(veh, obs, ctl, traj, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                   observer_dt=sc.observer_dt_s, control_dt=sc.control_dt_s,
                   gusts=[Gust((0.0, 0.0, fz), start_s=tg)], seed=seed)
    ez = float(res.pos_error[-1, Z])
    umin = float(np.min(res.u[res.after(tg), 0]))
    out.numbers["upward_z_error_m"] = ez
    out.add(claim, "small constant z error (the paper's model has unbounded thrust)",
            f"z error {ez:+.1f} m at t = {res.t[-1]:g} s, thrust floor {umin:.2f} N: "
            "the rotors cannot pull down", abs(ez) <= sc.z_steady_max_m)


def plot(out: Outcome, out_dir) -> list:
    from mavobs.experiments import plots

    paths = []
    tg = out.numbers.get("gust_start_s", 10.0)
    for name, res in out.runs.items():
        fig, ax = plots.grid(3, 2, f"{NAME}: {name.upper()} + backstepping, "
                             f"6 N z gust at t = {tg:g} s (cf. Figs. 4, 9, 10-11)")
        for i, k in enumerate((X, Y, Z)):
            ax[i, 0].plot(res.t, res.ref_pos[:, i], "k--", label="desired")
            ax[i, 0].plot(res.t, res.x[:, k], label="real")
            ax[i, 0].plot(res.t, res.x_hat[:, k], ":", label="estimated")
            plots.label(ax[i, 0], k)
            ax[i, 1].plot(res.t, res.pos_error[:, i], label="tracking error [m]")
            ax[i, 1].plot(res.t, res.est_error[:, k], label="estimation error [m]")
            ax[i, 1].plot(res.t, res.est_error[:, k + 3], label="velocity est. error [m/s]")
            ax[i, 1].set_ylabel(f"error {('x', 'y', 'z')[i]} [m, m/s]")
        ax[0, 0].legend(fontsize=7)
        ax[0, 1].legend(fontsize=7)
        ax[2, 0].set_xlabel("t [s]")
        ax[2, 1].set_xlabel("t [s]")
        paths.append(plots.save(fig, out_dir, f"{NAME}_{name}"))
    if out.runs:
        fig, ax = plots.grid(1, 1, f"{NAME}: translational estimation error norm", height=3.5)
        for name, res in out.runs.items():
            ax[0, 0].semilogy(res.t[1:], _trans_err(res)[1:] + 1e-12, label=name.upper())
        ax[0, 0].axvline(tg, color="k", lw=0.8, label="gust starts")
        ax[0, 0].set_ylabel("|(e_pos [m], e_vel [m/s])|")
        ax[0, 0].legend()
        ax[0, 0].set_xlabel("t [s]")
        paths.append(plots.save(fig, out_dir, f"{NAME}_est_error"))
    return paths
