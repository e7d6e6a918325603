"""Paper 2 (ekbf_smc): EKBF + sliding-mode control with the GA-tuned Table 2 gains, from rest at
the origin with every rotational state (phi, dphi, theta, dtheta, psi, dpsi) at pi/4, to the
position (2, 2, 2) m with level attitude; aerodynamic drag C = 0.25 in the plant (section
"Simulation result").

All 12 states are measured (H = I12) with white noise of the paper's R = diag(1e-4 I7, 1e-3 I5)
(paper order [x, dx, y, dy, z, dz, phi | dphi, theta, dtheta, psi, dpsi]); the filter starts at
the zero state ("estimate_start" in configs/experiments/ekbf_smc.toml) with its own P0.

Claims (DIGEST.md, paper 2): roll, pitch and yaw settle (2 % band of the pi/4 step, see
:func:`mavobs.metrics.settling_time`) in under 2 s -- read two ways: the angle back to level
(the paper's "desired angles 0"), and the angle's error to the attitude the SMC commands (the
inner loop, as tests/controllers/test_smc.py reads it); the position reaches the target; the
EKBF estimate is better than the raw measurement (the paper's Figs. 4-5, "good estimation").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.experiments import common
from mavobs.experiments import readings as _readings
from mavobs.experiments.claims import Outcome
from mavobs.model.params import load_vehicle
from mavobs.model.state import (ATT, MASK_FULL, PHI, PSI, THETA, from_paper, zero_state)
from mavobs.simulate import simulate

NAME = "ekbf_smc"


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/ekbf_smc.toml (every field documented there)."""

    vehicle: str = "ekbf_smc"
    target_m: tuple[float, float, float] = (2.0, 2.0, 2.0)
    rotational_start: float = math.pi / 4
    duration_s: float = 10.0
    quick_duration_s: float = 3.0
    physics_dt_s: float = 0.001
    observer_dt_s: float = 0.001
    control_dt_s: float = 0.001
    observer: str = "ekbf"
    controller: str = "smc"
    noise_var_paper_order: tuple[float, ...] = (1e-4,) * 7 + (1e-3,) * 5
    estimate_start: str = "zero"
    settle_band: float = 0.05
    settle_limit_s: float = 2.0
    pos_tol_m: float = 0.05
    est_from_s: float = 2.0
    rate_start_rad_s: float = 0.0
    laws_model_aero: bool = False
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
            "rotational_start": (-math.pi / 2, math.pi / 2, "rad (tilted past 90 deg the "
                                 "model's Euler angles are singular)"),
            "noise_var_paper_order": (0.0, 1.0, "(state unit)^2"),
            "settle_band": (1e-6, 1.0, "(fraction of the step)"),
            "settle_limit_s": (0.0, self.duration_s, "s (within duration_s)"),
            "pos_tol_m": (1e-6, 100.0, "m"),
            "est_from_s": (0.0, min(self.duration_s, self.quick_duration_s), "s (before the "
                           "end of the shorter run)"),
        })


def load(path=None) -> Scenario:
    return _readings.load(Scenario, NAME, path)[0]


def readings(config=None) -> dict:
    """{name: Reading} declared in the scenario file (``[readings.*]``)."""
    return _readings.load(Scenario, NAME, config)[1]


def initial_state(sc: Scenario) -> np.ndarray:
    """x0: at rest at the origin, the six rotational states at ``rotational_start``."""
    xp = np.zeros(12)
    xp[6:12:2] = sc.rotational_start    # paper order: phi, dphi, theta, dtheta, psi, dpsi
    xp[7:12:2] = sc.rate_start_rad_s
    return from_paper(xp, NAME)


def run(seed: int = 0, quick: bool = False, config=None, gains=None) -> Outcome:
    """The experiment; ``gains`` a controller config file (e.g. from ``mavobs tune``)
    replacing the shipped one."""
    sc = load(config)
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    T = sc.quick_duration_s if quick else sc.duration_s
    x0 = initial_state(sc)
    x_hat0 = zero_state() if sc.estimate_start == "zero" else x0.copy()
    noise_std = from_paper(np.sqrt(np.asarray(sc.noise_var_paper_order)), NAME)
    angles = (("roll", PHI), ("pitch", THETA), ("yaw", PSI))
    lim = sc.settle_limit_s
    try:
        obs = common.observer(sc.observer, veh, mask=MASK_FULL)
        ctl = common.controller(sc.controller, veh, gains)
        tx, ty, tz = sc.target_m
        traj = common.trajectory(f"hold:{tx},{ty},{tz},0")
    except common.Missing as exc:
        for a, _ in angles:
            out.blocked(f"{a} settles (2 % band) in < {lim:g} s", f"< {lim:g} s", str(exc))
        out.blocked(f"position reaches {sc.target_m}", "good position tracking", str(exc))
        out.blocked("EKBF estimate better than the measurement", "good estimation", str(exc))
        return out
    res = simulate(veh, obs, ctl, traj, x0, x_hat0, T, physics_dt=sc.physics_dt_s,
                   observer_dt=sc.observer_dt_s, control_dt=sc.control_dt_s,
                   noise_std=noise_std, seed=seed)
    out.runs["ekbf_smc"] = res
    if res.diverged:
        out.add("EKBF + SMC closed loop runs", "stabilises", f"diverged: {res.reason}", False)
        return out
    for a, k in angles:
        ts = metrics.settling_time(res.t, res.x[:, k], 0.0, start=sc.rotational_start,
                                   band=sc.settle_band)
        out.numbers[f"settle_{a}_s"] = ts
        out.add(f"{a} settles ({sc.settle_band:.0%} band of the pi/4 step) in < {lim:g} s",
                f"< {lim:g} s (Fig. 2)", f"{ts:.2f} s", ts < lim)
    # second reading (the controller tests' one): each angle's error to the attitude the SMC
    # commands (the position loop's desired roll/pitch, the reference yaw), same 2 % band of
    # pi/4 -- the inner loop's settling, not the vehicle's return to level
    band = sc.settle_band * abs(sc.rotational_start)
    for j, (a, k) in enumerate(angles):
        err = res.att_target[:, j] - res.x[:, k]
        ts = metrics.settling_time(res.t, err, 0.0, start=sc.rotational_start, band=sc.settle_band)
        out.numbers[f"settle_cmd_{a}_s"] = ts
        out.add(f"(inner loop) {a} error to the commanded attitude within {band:.3f} rad in "
                f"< {lim:g} s", f"< {lim:g} s (Fig. 2, read as attitude tracking)", f"{ts:.2f} s",
                ts < lim)
    perr = float(np.linalg.norm(res.pos_error[-1]))
    ts_pos = [metrics.settling_time(res.t, res.x[:, i], sc.target_m[i], band=sc.settle_band)
              for i in range(3)]
    out.numbers["final_pos_error_m"] = perr
    out.numbers["settle_pos_s"] = ts_pos
    out.add(f"position reaches the target {tuple(sc.target_m)} m, drag C = 0.25 in the plant "
            f"(at t = {T:g} s)",
            f"good tracking (we test |error| < {sc.pos_tol_m:g} m)",
            f"|error| {perr:.3f} m; 2 % settling x, y, z: "
            + ", ".join(f"{v:.2f}" for v in ts_pos) + " s", perr < sc.pos_tol_m)
    late = res.after(sc.est_from_s)
    rms_est = metrics.rms(res.est_error[late])
    rms_meas = metrics.rms(res.y[late] - res.x[late])
    ratio = float(np.max(rms_est / rms_meas))
    out.numbers["est_over_meas_rms_max"] = ratio
    out.numbers["rms_est_att_rad"] = rms_est[ATT].tolist()
    out.add(f"EKBF estimate better than the raw measurement (RMS per state, t >= "
            f"{sc.est_from_s:g} s)", "good estimation (Figs. 4-5): we test RMS est < RMS noise",
            f"worst RMS(est)/RMS(noise) over the 12 states {ratio:.2f}", ratio < 1.0)
    return out


def plot(out: Outcome, out_dir) -> list:
    from mavobs.experiments import plots

    res = out.runs.get("ekbf_smc")
    if res is None:
        return []
    paths = []
    fig, ax = plots.grid(3, 2, f"{NAME}: EKBF + SMC, Table 2 gains (cf. Figs. 2-5)")
    for i, k in enumerate((PHI, THETA, PSI)):
        ax[i, 0].plot(res.t, res.x[:, k], label="real")
        ax[i, 0].plot(res.t, res.x_hat[:, k], ":", label="EKBF")
        ax[i, 0].axhline(0.0, color="k", ls="--", lw=0.8)
        plots.label(ax[i, 0], k)
        ax[i, 1].plot(res.t, res.ref_pos[:, i], "k--", label="desired")
        ax[i, 1].plot(res.t, res.x[:, i], label="real")
        ax[i, 1].plot(res.t, res.x_hat[:, i], ":", label="EKBF")
        plots.label(ax[i, 1], i)
    ax[0, 0].legend(fontsize=7)
    ax[0, 1].legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{NAME}_tracking"))
    fig, ax = plots.grid(2, 2, f"{NAME}: estimation errors and inputs (cf. Figs. 4-6)")
    for k in (PHI, THETA, PSI):
        ax[0, 0].plot(res.t, res.est_error[:, k], label=f"{['phi', 'theta', 'psi'][k - PHI]}")
    for i in range(3):
        ax[0, 1].plot(res.t, res.est_error[:, i], label="xyz"[i])
    # symmetric log: the initial 0.8 rad error hid the steady error (1e-3 rad) on a linear axis
    ax[0, 0].set_yscale("symlog", linthresh=1e-3)
    ax[0, 1].set_yscale("symlog", linthresh=1e-3)
    ax[0, 0].set_ylabel("angle est. error [rad]\n(symlog)")
    ax[0, 1].set_ylabel("position est. error [m]\n(symlog)")
    ax[1, 0].plot(res.t, res.u[:, 0])
    ax[1, 0].set_ylabel("U1 [N]")
    for i in range(1, 4):
        ax[1, 1].plot(res.t, res.u[:, i], label=f"tau_{'xyz'[i - 1]}")
    ax[1, 1].set_ylabel("torques [N m]")
    for a in (ax[0, 0], ax[0, 1], ax[1, 1]):
        a.legend(fontsize=7)
    paths.append(plots.save(fig, out_dir, f"{NAME}_errors_inputs"))
    return paths
