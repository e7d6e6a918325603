"""Paper 3 (iecon2006): the coupled discrete-time controller and observer on the vertical helix
``Xref = 0.2 cos(0.12 k)``, ``Yref = 0.2 sin(0.12 k)``, ``Zref = 0.01 k - 0.1``, ``psi_ref = pi/4``
at Ts = 1/14 s (section IV.B); positions and Euler angles measured, velocities estimated.

The vehicle starts at rest at the origin; the observer starts off (positions [-10, -10, 10] cm,
velocities 0.08 m/s, angles (psi, theta, phi) = (8, 10, 10) deg, rates 0.48 rad/s, the
paper's initial conditions). Controller and observer run at Ts. A second run corrupts the
measurements with zero-mean Gaussian noise of standard deviation 5 % of each measured value
(the paper's "amplitude equivalent to 5 % on the corresponding measures"; our reading).

Two plants (``plants`` in the toml), every claim on each:

- "paper": the Euler-discretised model x(k+1) = x(k) + Ts f(x(k), u(k)) (eq. 5 / 11), the
  system Theorem 1 is stated for and the model the controller and observer are designed on
  (:func:`_run_paper_plant`);
- "continuous": our continuous model, RK4 at Ts / 70, the input held over each sample
  (:func:`mavobs.simulate.simulate`), i.e. what a real vehicle is.

Measured (seed 0, 20 s). Paper's plant: estimation converges in 1.00 s, tracking in 2.14 s;
RMS tracking error 0.06 cm over the second half. Continuous plant: estimation 1.36 s, RMS
2.22 cm (same as with the observer started on the truth): the controller's Euler chain
X(k+1) = X + Ts dX ignores Ts^2/2 ddX, which on a held-input continuous plant leaves a
steady radius/phase error on the helix (0.18 m radius for 0.2, visible in the figure) -- a
property of the paper's Euler design at Ts = 1/14 s, not of the start; our 2 cm tolerance
says NO. Split: the controller fed the truth tracks at 1.19 cm; the observer's Euler
prediction (eq. 10 misses Ts^2/2 ddq per step on the continuous plant) adds the rest. With 5 % noise both plants give 5.4 cm RMS (the noise itself is 8.5 cm RMS, 9.5 cm
std at the top of the helix): the tracking error is 64 % of the noise, above our 5 cm
tolerance, so NO (the paper prints no number for "good performance").

History: the coupled loop used to be thrown about 35 m (RMS 11 m) from the paper's start:
the observer's first step after reset was a pure prediction (the runner never hands it y(0)),
so the 10 deg / 0.48 rad/s initial error drove the controller one sample longer; the first
step now corrects with its own measurement (mavobs/observers/iecon2006.py).

Claims (DIGEST.md, paper 3): the estimation error converges faster than the tracking error
(the observer reacts before the controller: convergence time = when the error norm falls to
``conv_frac`` of its initial value and stays there, :func:`mavobs.metrics.convergence_time`,
on the position errors, metres, for both; on the continuous plant the tracking error's steady
2.2 cm sits at 10 % of its initial 22 cm, so its time, 19 s, is fragile); the helix is tracked;
still tracked with 5 % noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavobs import metrics
from mavobs.experiments import common
from mavobs.experiments import readings as rdg
from mavobs.experiments.claims import Outcome
from mavobs.model import mixing
from mavobs.model.dynamics import f, hover_input
from mavobs.model.params import load_vehicle
from mavobs.model.state import (MASK_POSE, N_STATE, PHI, POS, PSI, THETA, VEL, RATE,
                                zero_state)
from mavobs.simulate import SimResult, reference_fn, simulate

NAME = "iecon2006"


@dataclass(frozen=True)
class Scenario:
    """configs/experiments/iecon2006.toml (every field documented there)."""

    vehicle: str = "iecon2006"
    mission: str = "helix"
    ts_s: float = 1.0 / 14.0
    physics_substeps: int = 70
    duration_s: float = 20.0
    quick_duration_s: float = 6.0
    observer: str = "iecon2006"
    controller: str = "iecon2006"
    est_pos0_m: tuple[float, float, float] = (-0.1, -0.1, 0.1)
    est_vel0_m_s: tuple[float, float, float] = (0.08, 0.08, 0.08)
    est_att0_deg: tuple[float, float, float] = (10.0, 10.0, 8.0)
    est_rate0_rad_s: tuple[float, float, float] = (0.48, 0.48, 0.48)
    noise_rel: float = 0.05
    noise_amplitude_sigmas: float = 1.0
    ci_seeds: int = 30
    conv_frac: float = 0.1
    track_from_frac: float = 0.5
    track_tol_m: float = 0.02
    noisy_track_tol_m: float = 0.05
    matched_start_check: bool = True
    plants: tuple[str, ...] = ("paper", "continuous")

    def __post_init__(self):
        bad = [p for p in self.plants if p not in ("paper", "continuous")]
        if bad or not self.plants:
            raise ValueError(f"plants: choose from 'paper', 'continuous' (got {list(self.plants)})")
        if not 1e-3 <= self.ts_s <= common.SAMPLE_DT_MAX_S:
            raise ValueError(f"ts_s: the sample time must be in 0.001..{common.SAMPLE_DT_MAX_S:g} s, "
                             f"got {self.ts_s:g}")
        if not 1 <= self.physics_substeps <= 10_000:
            raise ValueError(f"physics_substeps: must be in 1..10000, got {self.physics_substeps}")
        common.check_timing(self, self.ts_s / self.physics_substeps, {},
                            {"duration_s": self.duration_s,
                             "quick_duration_s": self.quick_duration_s},
                            physics_key="ts_s / physics_substeps")
        common.check_names([("observer", self.observer)], [("controller", self.controller)])
        common.check_ranges(self, {
            "est_pos0_m": (-100.0, 100.0, "m"),
            "est_vel0_m_s": (-100.0, 100.0, "m/s"),
            "est_att0_deg": (-89.0, 89.0, "deg"),
            "est_rate0_rad_s": (-100.0, 100.0, "rad/s"),
            "noise_rel": (0.0, 1.0, "(fraction of each value)"),
            "conv_frac": (1e-6, 1.0, "(fraction)"),
            "track_from_frac": (0.0, 0.99, "(fraction of the run)"),
            "track_tol_m": (1e-9, 100.0, "m"),
            "noisy_track_tol_m": (1e-9, 100.0, "m"),
        })


def load(path=None) -> Scenario:
    return rdg.load(Scenario, NAME, path)[0]


def readings(config=None) -> dict:
    """{name: Reading} declared in the scenario file ([readings.*])."""
    return rdg.load(Scenario, NAME, config)[1]


def initial_estimate(sc: Scenario) -> np.ndarray:
    x = zero_state()
    x[POS] = sc.est_pos0_m
    x[VEL] = sc.est_vel0_m_s
    x[PHI], x[THETA], x[PSI] = np.radians(sc.est_att0_deg)
    x[RATE] = sc.est_rate0_rad_s
    return x


def _run(sc, veh, T, noise_rel, seed, x_hat0=None, gains=None):
    obs = common.observer(sc.observer, veh, mask=MASK_POSE)
    ctl = common.controller(sc.controller, veh, gains)
    traj = common.trajectory(sc.mission)
    x_hat0 = initial_estimate(sc) if x_hat0 is None else x_hat0
    return simulate(veh, obs, ctl, traj, zero_state(), x_hat0, T,
                    physics_dt=sc.ts_s / sc.physics_substeps, observer_dt=sc.ts_s,
                    control_dt=sc.ts_s, noise_rel=noise_rel, seed=seed)


def _run_paper_plant(sc, veh, T, noise_rel, seed, x_hat0=None, gains=None) -> SimResult:
    """The loop on the paper's plant: the Euler-discretised model (eq. 5/11),
    x(k+1) = x(k) + Ts f(x(k), u(k)), the system Theorem 1 is stated for. Same sequencing as
    :func:`mavobs.simulate.simulate` (measure y(k), observer step with u(k-1), controller on
    x^(k), input held over the sample; noise std ``noise_rel |x|``, seeded)."""
    obs = common.observer(sc.observer, veh, mask=MASK_POSE)
    ctl = common.controller(sc.controller, veh, gains)
    ref_of = reference_fn(common.trajectory(sc.mission))
    Ts = sc.ts_s
    n = int(round(T / Ts)) + 1
    rng = np.random.default_rng(seed)
    m_inv = np.linalg.inv(mixing.mixer_matrix(veh))
    w2 = (veh.rotor_speed_min_rad_s**2, veh.rotor_speed_max_rad_s**2)
    x = zero_state()
    x_hat = (initial_estimate(sc) if x_hat0 is None else np.asarray(x_hat0, float)).copy()
    obs.reset(x_hat.copy())
    ctl.reset()
    u = np.append(hover_input(veh), 0.0)
    rows = {k: [] for k in ("t", "x", "y", "xh", "rp", "rv", "ry", "u", "at")}
    diverged, reason = False, ""
    for k in range(n):
        t = k * Ts
        y = x + rng.standard_normal(N_STATE) * noise_rel * np.abs(x) if noise_rel else x.copy()
        if k > 0:
            x_hat = np.asarray(obs.step(y, u, Ts).x, dtype=float)
        ref = ref_of(t)
        cmd = ctl.update(t, x_hat, ref, Ts)
        u = np.empty(5)
        u[:4] = cmd.wrench
        u[4] = mixing.rotor_residual(np.sqrt(np.clip(m_inv @ u[:4], *w2)))
        for key, v in zip(rows, (t, x.copy(), y, x_hat.copy(), ref.pos_m, ref.vel_m_s,
                                 ref.yaw_rad, u.copy(), np.asarray(cmd.att_target_rad))):
            rows[key].append(v)
        x = x + Ts * f(t, x, u, veh)
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e6:
            diverged, reason = True, f"plant diverged at t={t:.3f}s"
            break
    a = {k: np.array(v, dtype=float) for k, v in rows.items()}
    N = a["t"].size
    return SimResult(a["t"], a["x"], a["y"], a["xh"], a["rp"], a["rv"], a["ry"], a["u"],
                     np.zeros((N, 4)), np.zeros((N, 6)), None, a["at"], diverged, reason)


PLANTS = {
    "paper": ("paper's plant (Euler model, eq. 11)", _run_paper_plant),
    "continuous": ("continuous plant (RK4, Ts/70)", None),
}


def _runner(plant):
    fn = PLANTS[plant][1]
    return _run if fn is None else fn


def _claims(out: Outcome, sc: Scenario, veh, T, seed, gains, plant: str, quick: bool) -> None:
    """The three claims of paper 3 on one plant; runs stored as ``<plant>_clean`` etc."""
    label, run_fn = PLANTS[plant][0], _runner(plant)
    sfx = f" [{label}]"
    c_fast = "estimation error converges faster than the tracking error (position)" + sfx
    c_track = f"helix tracked at Ts = {sc.ts_s:.4g} s" + sfx
    c_noise = f"still tracking with {sc.noise_rel:.0%} measurement noise" + sfx
    try:
        clean = run_fn(sc, veh, T, 0.0, seed, gains=gains)
    except common.Missing as exc:
        for c, p in ((c_fast, "observer reacts before the controller (Fig. 3)"),
                     (c_track, "good tracking (Fig. 3)"), (c_noise, "good performance")):
            out.blocked(c, p, str(exc))
        return
    out.runs[f"{plant}_clean"] = clean
    if clean.diverged:
        out.add(c_track, "good tracking (Fig. 3)", f"diverged: {clean.reason}", False)
        return
    e_est = np.linalg.norm(clean.est_error[:, POS], axis=1)
    e_trk = np.linalg.norm(clean.pos_error, axis=1)
    t_est = metrics.convergence_time(clean.t, e_est, sc.conv_frac * e_est[0])
    t_trk = metrics.convergence_time(clean.t, e_trk, sc.conv_frac * e_trk[0])
    out.numbers[f"{plant}_t_est_s"] = t_est
    out.numbers[f"{plant}_t_track_s"] = t_trk
    out.add(c_fast, f"observer reacts before the controller (Fig. 3); we compare the times to "
            f"{sc.conv_frac:.0%} of the initial error (both must converge)",
            f"estimation {t_est:.2f} s ({t_est / sc.ts_s:.0f} samples), tracking {t_trk:.2f} s "
            f"({t_trk / sc.ts_s:.0f} samples)", math.isfinite(t_trk) and t_est < t_trk)
    late = clean.after(sc.track_from_frac * T)
    rms_c = float(np.sqrt(np.mean(e_trk[late] ** 2)))
    out.numbers[f"{plant}_rms_track_clean_m"] = rms_c
    out.numbers[f"{plant}_max_track_clean_m"] = float(np.max(e_trk))
    out.add(c_track, f"good tracking (Fig. 3); we test RMS over t >= {sc.track_from_frac * T:g} s"
            f" < {sc.track_tol_m:g} m", f"RMS position error {rms_c * 100:.2f} cm (max over "
            f"the run {np.max(e_trk) * 100:.1f} cm)", rms_c < sc.track_tol_m)
    if sc.matched_start_check and not quick and plant == "continuous":
        # not a paper claim: the same loop with the observer started on the truth, to tell the
        # effect of the paper's initial estimation error from the loop's steady behaviour
        m = run_fn(sc, veh, T, 0.0, seed, x_hat0=zero_state(), gains=gains)
        out.runs[f"{plant}_matched"] = m
        e_m = np.linalg.norm(m.pos_error, axis=1)
        rms_m = float(np.sqrt(np.mean(e_m[m.after(sc.track_from_frac * T)] ** 2)))
        out.numbers[f"{plant}_rms_track_matched_m"] = rms_m
        out.numbers[f"{plant}_max_track_matched_m"] = float(np.max(e_m[m.after(sc.track_from_frac * T)]))
        out.add("(extra) helix tracked with the observer started on the truth" + sfx,
                f"not in the paper; same tolerance {sc.track_tol_m:g} m",
                f"RMS position error {rms_m * 100:.2f} cm", (not m.diverged) and rms_m < sc.track_tol_m)
    noisy = run_fn(sc, veh, T, sc.noise_rel, seed, gains=gains)
    out.runs[f"{plant}_noisy"] = noisy
    if noisy.diverged:
        out.add(c_noise, "good performance and robustness", f"diverged: {noisy.reason}", False)
        return
    e_n = np.linalg.norm(noisy.pos_error, axis=1)
    rms_n = float(np.sqrt(np.mean(e_n[noisy.after(sc.track_from_frac * T)] ** 2)))
    rms_meas = float(metrics.rms(np.linalg.norm(noisy.y[:, POS] - noisy.x[:, POS], axis=1)))
    out.numbers[f"{plant}_rms_track_noisy_m"] = rms_n
    out.numbers[f"{plant}_rms_meas_noise_m"] = rms_meas
    out.add(c_noise, f"good performance and robustness; we test RMS < {sc.noisy_track_tol_m:g} m",
            f"RMS position error {rms_n * 100:.2f} cm (measurement noise RMS "
            f"{rms_meas * 100:.2f} cm)", rms_n < sc.noisy_track_tol_m)


def run(seed: int = 0, quick: bool = False, config=None, gains=None) -> Outcome:
    """The experiment on each plant of ``plants`` (the paper's Euler model first, then the
    continuous plant); ``gains`` a controller config file (e.g. from ``mavobs tune``)
    replacing the shipped one."""
    sc = load(config)
    out = Outcome(NAME)
    veh = load_vehicle(sc.vehicle)
    T = sc.quick_duration_s if quick else sc.duration_s
    for plant in sc.plants:
        _claims(out, sc, veh, T, seed, gains, plant, quick)
    return out


def plot(out: Outcome, out_dir) -> list:
    from mavobs.experiments import plots

    paths = []
    for key, res in out.runs.items():
        fig, ax = plots.grid(3, 2, f"{NAME} ({key}): positions and angles, actual, estimate "
                             "and desired (cf. Fig. 3)")
        for i in range(3):
            ax[i, 0].plot(res.t, res.ref_pos[:, i], "k--", label="desired")
            ax[i, 0].plot(res.t, res.x[:, i], label="actual")
            ax[i, 0].plot(res.t, res.x_hat[:, i], ":", label="estimate")
            plots.label(ax[i, 0], i)
        for i, k in enumerate((PSI, THETA, PHI)):
            if k == PSI:
                ax[i, 1].plot(res.t, res.ref_yaw, "k--", label="desired")
            ax[i, 1].plot(res.t, res.x[:, k], label="actual")
            ax[i, 1].plot(res.t, res.x_hat[:, k], ":", label="estimate")
            plots.label(ax[i, 1], k)
        ax[0, 0].legend(fontsize=7)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{key}"))
        fig, ax = plots.grid(3, 2, f"{NAME} ({key}): velocities and their estimates (cf. Fig. 4)")
        for i in range(3):
            ax[i, 0].plot(res.t, res.x[:, 3 + i], label="actual")
            ax[i, 0].plot(res.t, res.x_hat[:, 3 + i], ":", label="estimate")
            plots.label(ax[i, 0], 3 + i)
            ax[i, 1].plot(res.t, res.x[:, 9 + i])
            ax[i, 1].plot(res.t, res.x_hat[:, 9 + i], ":")
            plots.label(ax[i, 1], 9 + i)
        ax[0, 0].legend(fontsize=7)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{key}_velocities"))
    for plant in PLANTS:
        if f"{plant}_clean" not in out.runs:
            continue
        import matplotlib.pyplot as plt

        res = out.runs[f"{plant}_clean"]
        fig = plt.figure(figsize=(6, 5))
        a3 = fig.add_subplot(projection="3d")
        a3.plot(*res.x[:, POS].T, label="actual")
        a3.plot(*res.ref_pos.T, "k--", lw=0.9, label="desired")    # on top: visible where they agree
        a3.set_xlabel("x [m]")
        a3.set_ylabel("y [m]")
        a3.set_zlabel("z [m]")
        a3.legend()
        plots.suptitle(fig, f"{NAME}: helix in 3D, {PLANTS[plant][0]} (cf. Fig. 2)", 6.0)
        paths.append(plots.save(fig, out_dir, f"{NAME}_{plant}_helix3d"))
    return paths
